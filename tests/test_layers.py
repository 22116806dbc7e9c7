"""The package's layers, as docs/ARCHITECTURE.md draws them: a module imports its own tier and those below,
never one above, and no import circle runs through any tier. Imports inside functions and under
TYPE_CHECKING count too."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "epg_lerobot"

# bottom to top; a name is a module or a package (its modules); the most specific name decides
TIERS = [
    (
        "base",
        "errors seeds progress plots reports run_dir sidecar curriculum configs configs.policy configs.dataset "
        "envs.scenario envs.renderer_id envs.task_names envs.task_scenario epg.configuration_epg learning.configuration_ppo "
        "baselines.configuration_moved_demo baselines.configuration_es baselines.configuration_bc_ppo",
    ),
    ("envs", "envs"),
    ("policies", "policies distributed"),
    ("datasets", "datasets"),
    ("episodes", "learning evaluation dagger tasks runlog viewer"),
    ("algorithms", "epg baselines"),
    ("runners", "adapt algorithms checkpoint bc configs.adapt configs.train"),
    ("cli", "cli"),
]
TIER_OF = {f"epg_lerobot.{name}": level for level, (_, names) in enumerate(TIERS) for name in names.split()}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _all_imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def imports(path: Path) -> set[str]:
    return {name for name in _all_imports(path) if name.startswith("epg_lerobot.")}


MODULES = {module_name(path): imports(path) for path in sorted(PACKAGE.rglob("*.py"))}


def tier(module: str) -> int:
    parts = module.split(".")
    for n in range(len(parts), 1, -1):
        if ".".join(parts[:n]) in TIER_OF:
            return TIER_OF[".".join(parts[:n])]
    raise AssertionError(f"{module} is in no tier of tests/test_layers.py (add it where docs/ARCHITECTURE.md draws it)")


@pytest.mark.parametrize("module", [m for m in MODULES if m != "epg_lerobot"])
def test_no_module_imports_a_layer_above_it(module):
    upward = sorted(name for name in MODULES[module] if tier(name) > tier(module))
    assert not upward, f"{module} ({TIERS[tier(module)][0]}) imports {upward} from above"


def test_every_tier_name_exists():
    for name in TIER_OF:
        assert any(m == name or m.startswith(name + ".") for m in MODULES), f"tests/test_layers.py names {name}, which the package lacks"


def test_no_import_circle():
    graph = {m: {n for n in names if n in MODULES and n != m} for m, names in MODULES.items()}
    state: dict[str, str] = {}

    def visit(module: str, path: list[str]) -> None:
        state[module] = "open"
        for n in sorted(graph[module]):
            assert state.get(n) != "open", f"import circle: {' -> '.join([*path[path.index(n) :], n])}"
            if n not in state:
                visit(n, [*path, n])
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])


@pytest.mark.parametrize("folder", ["benchmarks", "experiments"])
def test_no_script_imports_another_script(folder):
    """What scripts share lives in the package or in their folder's common.py, never in another script."""
    scripts = sorted((PACKAGE.parent / folder).glob("*.py"))
    names = {path.stem for path in scripts} - {"common"}
    for path in scripts:
        tops = {name.split(".")[0] for name in _all_imports(path)}
        assert not tops & names, f"{path.name} imports the script(s) {sorted(tops & names)}: move what they share to {folder}/common.py"
