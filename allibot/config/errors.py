"""Turn Hydra / OmegaConf composition errors into one line naming the key and what is allowed."""

from __future__ import annotations

import re

_NOT_FOUND = re.compile(
    r"Could not find '([^']+)/([^']+)'.*?Available options in '[^']+':(.*?)(?:Config search path|$)", re.S
)
_NO_KEY = re.compile(r"Could not override '([^']+)'")
_MERGE = re.compile(r"Error merging override ([^=\s]+)=(\S*)")
_MISSING_KEY = re.compile(r"Key '([^']+)' (?:is )?not in")
_FULL_KEY = re.compile(r"full_key: (\S+)")
_APPEND = re.compile(r"Could not append to config. An item is already at '([^']+)'")
# An option outside its Enum (allibot/config/schema.py), from an override or a config file.
_OPTION = re.compile(r"Invalid value '([^']*)', expected one of \[([^\]]*)\]\s*full_key: ([\w.]+)")


def one_line(exc: BaseException) -> str:
    text = str(exc)
    if m := _OPTION.search(f"{text}\n{exc.__cause__ or ''}"):
        value, options, key = m.groups()
        return f"{key}: '{value}' is unknown; allowed: {options}"
    if m := _NOT_FOUND.search(text):
        group, value, options = m.groups()
        allowed = [o.strip() for o in options.split() if o.strip() and not o.strip().startswith("base_")]
        return f"{group}: '{value}' is not an option; allowed: {', '.join(allowed)}"
    if m := _MERGE.search(text):
        key, value = m.groups()
        cause = str(exc.__cause__ or "").splitlines()
        why = cause[0].strip() if cause else "wrong type"
        return f"{key}: '{value}' is not allowed ({why})"
    if m := _NO_KEY.search(text):
        return _not_overridden(m.group(1), exc.__cause__)
    if m := _APPEND.search(text):
        return f"{m.group(1)}: already set; override it without the '+'"
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    lines = [line for line in lines if not line.startswith(("object_type", "Set the environment"))]
    return "; ".join(lines) or exc.__class__.__name__


def _not_overridden(key: str, cause: BaseException | None) -> str:
    """``Could not override 'key'``: a key that is not there is named with the section it is not
    in; any other cause is given as OmegaConf put it (its first line)."""
    why = str(cause or "")
    first = next((line.strip() for line in why.splitlines() if line.strip()), "")
    missing = _MISSING_KEY.match(first)
    if not missing:
        return f"{key}: could not override it ({first or 'no reason given'})"
    name = missing.group(1)
    full = m.group(1) if (m := _FULL_KEY.search(why)) else key
    section = full[: -len(name) - 1] if full.endswith(f".{name}") else full.rpartition(".")[0]
    if not section:
        return f"{full}: no such config key (see `python -m allibot --cfg job` for the keys)"
    return f"{section}: '{name}' is not one of its keys (see `python -m allibot --cfg job` for the keys)"
