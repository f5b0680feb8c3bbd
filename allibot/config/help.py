"""``python -m allibot --help``: the help template of conf/config.yaml and the config groups, at once.

Hydra renders the same page, but it lists the groups by deep-copying its whole config
repository (the typed schemas and Hydra's own included) once per group and option kind,
most of a ``--help``'s time (docs/design.md). The groups are read here from where Hydra
reads them: the user's config folder (``allibot_conf``, ``ALLIBOT_CONFIG_DIR``), the
project's ``conf/`` and the ConfigStore's schemas, Hydra's own ``hydra/`` groups left out as
its page leaves them out of ``$APP_CONFIG_GROUPS``.
"""

from __future__ import annotations

import string
from pathlib import Path

from hydra.core.config_store import ConfigStore
from hydra_plugins.allibot_plugins.searchpath import user_config_dir
from omegaconf import OmegaConf

from allibot.config.compose import CONF_DIR
from allibot.config.preflight import CONFIG_FLAGS  # other configs: Hydra's own page
from allibot.config.schema import register_configs

HELP_FLAGS = ("--help", "-h")


def wants_help(argv: list[str]) -> bool:
    return any(arg in HELP_FLAGS for arg in argv)


def _entries(group: str) -> tuple[set[str], set[str]]:
    """The options (config names) and subgroups of ``group`` ("" is the top), over every source."""
    options, subgroups = set(), set()
    for root in (user_config_dir(), CONF_DIR):
        folder = root / group if root is not None else None
        if folder is not None and folder.is_dir():
            options |= {p.stem for p in folder.glob("*.yaml") if p.is_file()}
            subgroups |= {p.name for p in folder.iterdir() if p.is_dir()}
    store = ConfigStore.instance()
    try:
        listed = store.list(group)
    except OSError:  # the store has nothing under this group
        listed = []
    options |= {name.removesuffix(".yaml") for name in listed if name.endswith(".yaml")}
    subgroups |= {name for name in listed if not name.endswith(".yaml")}
    return options, subgroups


def config_groups(parent: str = "") -> dict[str, list[str]]:
    """Every application config group with its options, sorted; nested groups as ``a/b``."""
    groups: dict[str, list[str]] = {}
    for name in sorted(_entries(parent)[1]):
        group = f"{parent}/{name}" if parent else name
        if group == "hydra":
            continue
        options, _ = _entries(group)
        if options:
            groups[group] = sorted(options)
        groups.update(config_groups(group))
    return dict(sorted(groups.items()))


def app_help(argv: list[str], conf_dir: Path = CONF_DIR) -> str | None:
    """The page Hydra's ``--help`` prints for conf/config.yaml's ``hydra.help.template``; None (Hydra
    renders it) when the command line overrides the template or the config's folder or name, or
    the template asks for more than the groups."""
    if any(arg.lstrip("+~").startswith("hydra.help") or arg.split("=")[0] in CONFIG_FLAGS for arg in argv):
        return None
    template = string.Template(OmegaConf.load(conf_dir / "config.yaml").hydra.help.template)
    if set(template.get_identifiers()) - {"APP_CONFIG_GROUPS"}:
        return None
    register_configs()
    listing = "".join(f"{group}: {', '.join(options)}\n" for group, options in config_groups().items())
    return template.substitute(APP_CONFIG_GROUPS=listing)
