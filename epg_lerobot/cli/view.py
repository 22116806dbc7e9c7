"""epg-view: replay a run log in a viser 3D viewer in the browser.

epg-view outputs/adapt/epg_door0.05_seed0/run.mcap            # http://127.0.0.1:8080
epg-view RUN.mcap --port 8090 --host 0.0.0.0                      # other machines may connect: explicit only
"""

import errno
import socket
from dataclasses import dataclass

from epg_lerobot.cli import run_cli


@dataclass
class ViewConfig:
    log: str = ""  # the run log (run.mcap) to replay
    host: str = "127.0.0.1"  # address to serve on (local only by default)
    port: int = 8080  # taken already: the next free port is used
    duration_s: float | None = None  # stop after this long (default: until Ctrl-C)


PORTS_TRIED = 20


def free_port(host: str, preferred: int) -> int:
    """`preferred`, or the next free port after it (up to PORTS_TRIED); a host that cannot be bound at all
    is a clear error."""
    error = None
    for port in range(preferred, preferred + PORTS_TRIED):
        with socket.socket() as s:
            try:
                s.bind((host, port))
                return port
            except OSError as err:
                error = err
                if err.errno not in (errno.EADDRINUSE, errno.EACCES):
                    break
    raise ValueError(f"--host {host} --port {preferred}: cannot serve there ({error}); pass another --host or --port")


def view(cfg: ViewConfig) -> None:
    if not cfg.log:
        raise ValueError("give the run log to replay: epg-view RUN.mcap")
    from epg_lerobot.runlog import read_run_log
    from epg_lerobot.viewer.replay import ReplayViewer

    log = read_run_log(cfg.log)
    if log.truncated:
        print(f"note: {cfg.log} was cut short; replaying its {len(log.episodes)} complete episodes")
    viewer = ReplayViewer(log, cfg.host, free_port(cfg.host, cfg.port))
    print(f"epg-view: {len(log.episodes)} episodes of {cfg.log} at {viewer.url}  (Ctrl-C to stop)", flush=True)
    try:
        viewer.run(duration_s=cfg.duration_s)
    finally:
        viewer.stop()


def main(argv: list[str] | None = None) -> int:
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    if args and not args[0].startswith("--"):
        args = ["--log", args[0], *args[1:]]  # the log as a positional argument
    return run_cli(ViewConfig, view, args, on_interrupt="viewer stopped")


if __name__ == "__main__":
    raise SystemExit(main())
