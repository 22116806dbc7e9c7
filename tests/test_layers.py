"""The package's layers import downwards only: envs -> policies/datasets -> rollout/evaluation -> algorithms
(epg, baselines) -> runners (adapt.py, bc.py, and the CLI configs that gather the algorithms' knobs) -> CLIs
(cli/); runlog and viewer sit beside. Imports inside functions count too."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "epg_lerobot"
ALGORITHMS = ("epg_lerobot.epg", "epg_lerobot.baselines")
RUNNERS = ("epg_lerobot.adapt", "epg_lerobot.bc", "epg_lerobot.configs.adapt", "epg_lerobot.configs.train")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return {name for name in names if name.startswith("epg_lerobot")}


MODULES = {module_name(path): imports(path) for path in sorted(PACKAGE.rglob("*.py"))}


def under(name: str, *prefixes: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def forbidden_for(module: str) -> tuple[str, ...]:
    if under(module, "epg_lerobot.cli"):
        return ()
    if module in RUNNERS:
        return ("epg_lerobot.cli",)
    if under(module, *ALGORITHMS):
        return ("epg_lerobot.cli", *RUNNERS)
    return ("epg_lerobot.cli", *RUNNERS, *ALGORITHMS)  # envs, policies, datasets, rollout, runlog, ...


@pytest.mark.parametrize("module", list(MODULES))
def test_no_module_imports_a_layer_above_it(module):
    upward = sorted(name for name in MODULES[module] if under(name, *forbidden_for(module)))
    assert not upward, f"{module} imports {upward}"
