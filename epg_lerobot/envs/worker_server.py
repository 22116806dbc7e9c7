"""Where env workers come from: forked from a server that imported their modules once (issue #33, start-up).

Spawned workers each imported torch, LeRobot, Meta-World and the renderer themselves, after the main process
had imported them, so the first env step came ~3 s after the main process was ready. Python's forkserver
imports those modules once, in its own process; started early (`start_early`, before the main process's own
imports), it does that on the other core meanwhile, and each worker forks from it in ~0.1 s. The server never
renders, so no child inherits a GL context (a child forked from a parent holding one hangs). This module
imports nothing heavy, so the CLIs can call it first.
"""

import multiprocessing
import multiprocessing.context
import multiprocessing.forkserver

WORKER_MODULES = [  # what a worker imports to build its envs and run the policy (a missing one is skipped)
    "epg_lerobot.envs.render",  # first: it sets MUJOCO_GL=egl before MuJoCo loads (unset, the shaders failed to link)
    "epg_lerobot.envs.pool",
    "epg_lerobot.envs.door",
    "epg_lerobot.envs.task_env",
    "epg_lerobot.policies.epg_gaussian.modeling_epg_gaussian",
]


def worker_context() -> multiprocessing.context.BaseContext:
    """The multiprocessing context the env workers start with."""
    multiprocessing.set_forkserver_preload(WORKER_MODULES)
    return multiprocessing.get_context("forkserver")


def start_early() -> None:
    """Start the server now, so that it imports the workers' modules while the caller imports its own."""
    worker_context()
    multiprocessing.forkserver.ensure_running()
