"""The Meta-World v3 task names (issue #31), importable without MuJoCo so that a flag can be checked at once:
an unknown name is refused with the closest ones. tests/test_metaworld_tasks.py keeps them equal to
Meta-World's own registry."""

import difflib

# fmt: off
TASKS = (
    "assembly-v3", "basketball-v3", "bin-picking-v3", "box-close-v3", "button-press-topdown-v3",
    "button-press-topdown-wall-v3", "button-press-v3", "button-press-wall-v3", "coffee-button-v3", "coffee-pull-v3",
    "coffee-push-v3", "dial-turn-v3", "disassemble-v3", "door-close-v3", "door-lock-v3", "door-open-v3",
    "door-unlock-v3", "drawer-close-v3", "drawer-open-v3", "faucet-close-v3", "faucet-open-v3", "hammer-v3",
    "hand-insert-v3", "handle-press-side-v3", "handle-press-v3", "handle-pull-side-v3", "handle-pull-v3",
    "lever-pull-v3", "peg-insert-side-v3", "peg-unplug-side-v3", "pick-out-of-hole-v3", "pick-place-v3",
    "pick-place-wall-v3", "plate-slide-back-side-v3", "plate-slide-back-v3", "plate-slide-side-v3", "plate-slide-v3",
    "push-back-v3", "push-v3", "push-wall-v3", "reach-v3", "reach-wall-v3", "shelf-place-v3", "soccer-v3",
    "stick-pull-v3", "stick-push-v3", "sweep-into-v3", "sweep-v3", "window-close-v3", "window-open-v3",
)
MT10 = (
    "reach-v3", "push-v3", "pick-place-v3", "door-open-v3", "drawer-open-v3", "drawer-close-v3",
    "button-press-topdown-v3", "peg-insert-side-v3", "window-open-v3", "window-close-v3",
)
# fmt: on


def task_folders(task: str) -> tuple[str, str, str]:
    """A task's default (dataset folder, dataset repo id, policy folder): the door's are the shipped ones."""
    name = "door" if task == "door-open-v3" else task.removesuffix("-v3")
    return f"datasets/{name}_demo", f"epg-lerobot/{name}_demo", f"policies/{name}_bc"


def check_task(name: str) -> str:
    """`name` if Meta-World has that task, else a ValueError naming the closest names."""
    if name in TASKS:
        return name
    close = difflib.get_close_matches(name, TASKS, n=3, cutoff=0.5) or difflib.get_close_matches(f"{name}-v3", TASKS, n=3, cutoff=0.5)
    hint = f"; the closest: {', '.join(close)}" if close else f"; the {len(TASKS)} tasks are Meta-World v3's (e.g. {TASKS[0]})"
    raise ValueError(f"unknown Meta-World task {name!r}{hint}")
