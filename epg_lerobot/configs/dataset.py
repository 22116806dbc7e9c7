"""Which LeRobotDataset a CLI reads (--dataset.repo_id, --dataset.root); by default the task's own."""

import dataclasses
from dataclasses import dataclass

from epg_lerobot.envs.task_names import task_folders


@dataclass
class DatasetArgs:
    repo_id: str | None = None  # the dataset's LeRobot repo id (none: the task's, epg-lerobot/door_demo for the door)
    root: str | None = None  # the dataset's folder (none: the task's, datasets/door_demo for the door)

    def for_task(self, task: str) -> "DatasetArgs":
        """These args with the task's default folder and repo id where none was given."""
        root, repo_id, _ = task_folders(task)
        return dataclasses.replace(self, root=self.root or root, repo_id=self.repo_id or repo_id)
