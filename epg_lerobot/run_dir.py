"""A run's output folder: made fresh (an existing run replaced only with --overwrite), resumed only as the
same run, and held by one run at a time. Shared by epg-adapt's runner and epg-train's behaviour cloning."""

import fcntl
import json
import os
import shutil
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from epg_lerobot.configs import flag_name

LOCK_FILE = ".lock"  # in an output dir while a run writes there


@contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Ctrl-C while a record is being written takes effect once it is written: a cut between the files of one
    record (a dataset's data, info.json and stats.json; a metrics row and its run-log chunk) leaves outputs
    that disagree, and one inside the MCAP writer leaves it unable to close the log."""
    received = []
    previous = signal.signal(signal.SIGINT, lambda *_: received.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if received:
        raise KeyboardInterrupt


def clear_output_dir(out: Path, overwrite: bool, markers: tuple[str, ...], kind: str, check_only: bool = False) -> None:
    """Make room for a fresh run in `out`: an existing non-empty folder goes only with --overwrite, and
    only if it holds one of `markers` (what a `kind` run writes); anything else is never deleted.
    `check_only` raises the same errors and deletes nothing. The run's own lock stays."""
    contents = [p for p in out.iterdir() if p.name != LOCK_FILE] if out.is_dir() else []
    if not contents:
        return
    if not overwrite:
        raise FileExistsError(f"{out} already exists; pass --overwrite true, --resume true or another --output_dir")
    if not any((out / marker).exists() for marker in markers):
        raise FileExistsError(f"refusing to --overwrite {out}: it does not look like {kind}")
    if not check_only:
        for path in contents:
            shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else path.unlink()


@contextmanager
def output_dir_lock(out: Path, kind: str) -> Iterator[None]:
    """Hold `out` for one run: a second run into it stops at once instead of mixing its files with the
    first's. An flock, so it goes with the process, also on kill -9. A run refused before it wrote
    anything leaves no folder behind."""
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise FileExistsError(
            f"{out} is in use by another {kind} (pid {holder}); wait for it to end, or pass another --output_dir"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, str(os.getpid()).encode())
    try:
        yield
    finally:
        if [p.name for p in out.iterdir()] == [LOCK_FILE]:  # nothing written: leave no trace
            (out / LOCK_FILE).unlink()
            if created:
                out.rmdir()
        os.close(fd)


def check_resumed_config(saved_path: Path, current: dict, may_change: set[str]) -> None:
    """A resumed run continues the same experiment: any flag that would change it is refused, by name; only
    those in `may_change` (budget, logging, how many processes run it) may differ from `saved_path`."""
    if not saved_path.exists():
        raise FileNotFoundError(f"--resume: {saved_path} is missing, so the run's flags cannot be checked; start a new --output_dir")
    saved, now = _flat(json.loads(saved_path.read_text())), _flat(json.loads(json.dumps(current)))
    for key in sorted(saved.keys() | now.keys()):
        if key.split(".")[0] not in may_change and saved.get(key) != now.get(key):
            allowed = ", ".join(f"--{name}" for name in sorted(may_change) if name in now)
            raise ValueError(
                f"--resume: --{flag_name(key)} is {now.get(key)!r} here but {saved.get(key)!r} "
                f"in the run being resumed ({saved_path.parent}); "
                f"a resume may change only {allowed}; start a new --output_dir for a different run"
            )


def _flat(config: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in config.items():
        out.update(_flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
    return out
