"""Which LeRobotDataset a CLI reads (--dataset.repo_id, --dataset.root)."""

from dataclasses import dataclass


@dataclass
class DatasetArgs:
    repo_id: str = "epg-lerobot/door_demo"  # the dataset's LeRobot repo id
    root: str = "datasets/door_demo"  # the dataset's folder
