import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import pytest  # noqa: E402


def pytest_collection_modifyitems(items):
    """The slow end-to-end tests run last: a broken unit shows in the first minutes of the whole suite."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is not None)  # stable: file order otherwise


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory):
    """A real LeRobotDataset on disk: 1 scripted demo + 2 noisy copies, recorded by epg-record's code path."""
    from epg_lerobot.cli.record import RecordConfig, record

    root = tmp_path_factory.mktemp("data") / "door_small"
    record(RecordConfig(root=str(root), repo_id="test/door_small", augment=2, noise_std=0.2))
    return root
