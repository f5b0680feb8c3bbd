"""Turn Hydra / OmegaConf composition errors into one line naming the key and what is allowed."""

from __future__ import annotations

import re

_NOT_FOUND = re.compile(
    r"Could not find '([^']+)/([^']+)'.*?Available options in '[^']+':(.*?)(?:Config search path|$)", re.S
)
_NO_KEY = re.compile(r"Could not override '([^']+)'")
_MERGE = re.compile(r"Error merging override ([^=\s]+)=(\S*)")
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
        return f"{m.group(1)}: no such config key (see `python -m allibot --cfg job` for the keys)"
    if m := _APPEND.search(text):
        return f"{m.group(1)}: already set; override it without the '+'"
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    lines = [line for line in lines if not line.startswith(("object_type", "Set the environment"))]
    return "; ".join(lines) or exc.__class__.__name__
