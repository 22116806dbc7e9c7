"""A dataset's sidecar: epg-record's own metadata beside LeRobot's info.json (the renderer, the scene, every
episode's demo seed). Read here, below the policies, since a policy built by stock lerobot-train learns its
renderer from the dataset; written by `datasets.record`."""

import json
import warnings
from pathlib import Path

from epg_lerobot.envs.renderer_id import check_renderer_id
from epg_lerobot.envs.scenario import DOOR_TASK
from epg_lerobot.errors import DatasetError

SIDECAR = "meta/epg_lerobot.json"  # our own metadata next to LeRobot's info.json


def read_sidecar(root: Path) -> dict:
    path = Path(root) / SIDECAR
    if not path.exists():
        raise DatasetError(f"{root} has no {SIDECAR}: it was not recorded by epg-record")
    return json.loads(path.read_text())


def sidecar_if_any(root: Path | None) -> dict | None:
    """The dataset's sidecar, or None where there is no dataset or it has none (LeRobot's own datasets)."""
    path = None if root is None else Path(root) / SIDECAR
    return json.loads(path.read_text()) if path is not None and path.exists() else None


def dataset_task(root: Path) -> str | None:
    """The Meta-World task an epg-record dataset demonstrates (the door's sidecars name none); None without a sidecar."""
    sidecar = sidecar_if_any(root)
    return sidecar["scenario"].get("task", DOOR_TASK) if sidecar is not None else None


def dataset_camera(root: Path) -> str | None:
    """The camera an epg-record dataset's images came from; None without a sidecar."""
    sidecar = sidecar_if_any(root)
    return sidecar["scenario"].get("camera") if sidecar is not None else None


def check_dataset_task(root: Path, task: str) -> None:
    """Refuse a dataset recorded for another task than the run's (its demo would teach the wrong thing)."""
    recorded = dataset_task(root)
    if recorded is not None and recorded != task:
        raise DatasetError(f"{root} holds demos of {recorded}, not {task}: pass --task {recorded} or another --dataset.root")


def default_bc_loss(root: Path | None) -> str:
    """--policy.bc_loss auto's choice for the dataset at `root`, by measurement (docs/results/workspace.md): the
    mean's squared error for moved demos (`epg-record --moved_demo` over the workspace, 3 seeds: 97-99% of doors
    drawn uniformly over each cell, lowest cell 85-90%, where the NLL's grid means were 68-78% with cells at
    0-5%), the paper's NLL for everything else (the one scripted demo the door's and the task table's BC rows
    were measured with)."""
    sidecar = sidecar_if_any(root)
    return "mse" if sidecar is not None and sidecar.get("moved_demo") is not None else "nll"


def dataset_renderer(root: Path) -> str | None:
    """The renderer an epg-record dataset was rendered with; None for a dataset without our metadata."""
    sidecar = sidecar_if_any(root)
    return sidecar.get("renderer") if sidecar is not None else None


def check_dataset_renderer(root: Path, required: bool = True) -> dict:
    """Refuse a dataset rendered with another look; return its sidecar metadata. Without `required`, a
    dataset that lost the sidecar (LeRobot's own tools, e.g. lerobot-edit-dataset, write only their files)
    is taken with a warning, as rendered by this renderer."""
    if not required and not (Path(root) / SIDECAR).exists():
        warnings.warn(
            f"{root} has no {SIDECAR} (written or edited by LeRobot's own tools?): its images cannot be checked "
            f"against this renderer and are taken as rendered by it",
            stacklevel=2,
        )
        return {}
    sidecar = read_sidecar(root)
    check_renderer_id(sidecar.get("renderer"), f"dataset {root}")
    return sidecar
