"""No module imports from a layer above it: the folder layout is the architecture.

Errors, the record, the log routing and the core count are the bottom, the clock on them;
the robot description, physics, gaits, the serial link and vision sit on them; the backends
on those; then the config and the episode; the experiment and tracking; the prior runs; the
optimizer; the tools; the app.
"""

from __future__ import annotations

import ast
from pathlib import Path

import allibot

LAYERS = [
    {"errors", "results", "logs", "progress", "cores"},
    {"clock"},  # the emulated robot's clock file: its errors are ConfigErrors
    {"robot", "physics", "gait", "hardware", "vision"},
    {"control"},
    {"backends"},
    {"config", "episode"},
    {"experiment", "tracking"},
    {"priors"},  # earlier runs' records as a prior: read before Ax is imported (the command line's check)
    {"optim"},
    {"evaluate", "report", "calibrate", "emulator", "sync", "sim2real"},
    {"app"},
    {"__main__"},
]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}
PACKAGE = Path(allibot.__file__).parent


def part(module: str) -> str:
    """``allibot.optim.run`` → ``optim``."""
    return module.split(".")[1] if "." in module else "__init__"


def imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("allibot."):
            found.add(part(node.module))
        elif isinstance(node, ast.Import):
            found |= {part(a.name) for a in node.names if a.name.startswith("allibot.")}
    return found


def test_every_part_of_the_package_has_a_layer():
    parts = {p.relative_to(PACKAGE).parts[0].removesuffix(".py") for p in PACKAGE.rglob("*.py")}
    assert parts - {"__init__"} == set(RANK)


def test_no_module_imports_from_a_layer_above_it():
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        own = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
        if own == "__init__":
            continue
        for target in imports(path):
            if target != own and RANK[target] >= RANK[own]:
                upward.append(f"{path.relative_to(PACKAGE)} imports allibot.{target}")
    assert not upward, "\n".join(upward)
