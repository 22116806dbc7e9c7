"""Sub-envs that step only when asked: the rollout collector's env container.

Gymnasium's vector envs step every sub-env every step. A population raced one individual at a time keeps one
sub-env busy, so the others simulate and render for nothing (with two worker processes, on two cores, that
idle worker takes the core the policy needs). An `EnvPool` steps exactly the sub-envs it is given, and
resets a sub-env only when told to, with the episode's seed (no autoreset).

`workers=0` steps every sub-env in this process. Otherwise the sub-envs are spread round-robin over that
many worker processes, and a step sends one message per worker that has busy sub-envs (its actions for all
of them) and waits for all those workers' answers, so workers step in parallel and several sub-envs per
worker cost one pipe round trip. Workers start with "spawn": a child forked from a parent that holds a GL
context hangs. They ignore Ctrl-C, which the main process handles (checkpoint, log) before closing them.
"""

import multiprocessing
import signal
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

EnvFn = Callable[[], gym.Env]


@dataclass
class Transition:
    observation: dict[str, np.ndarray]
    reward: float
    terminated: bool
    truncated: bool
    success: bool  # info["is_success"] (False where an env has no notion of success)


def _reset(env: gym.Env, seed: int, scenario) -> dict[str, np.ndarray]:
    if scenario is not None:  # a door env's scenario for this episode on
        env.next_scenario = scenario
    return env.reset(seed=seed)[0]


def _step(env: gym.Env, action: np.ndarray) -> Transition:
    observation, reward, terminated, truncated, info = env.step(action)
    return Transition(observation, float(reward), bool(terminated), bool(truncated), bool(info.get("is_success", False)))


def _serve(pipe, env_fns: list[EnvFn]) -> None:
    """A worker process: its sub-envs, driven by (command, [(local index, argument, ...)]) messages."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    envs = []
    try:
        envs = [fn() for fn in env_fns]
        pipe.send(("ok", None))
        while True:
            command, items = pipe.recv()
            if command == "reset":
                pipe.send(("ok", [_reset(envs[i], seed, scenario) for i, seed, scenario in items]))
            elif command == "step":
                pipe.send(("ok", [_step(envs[i], action) for i, action in items]))
            else:  # close
                break
    except Exception:
        pipe.send(("error", traceback.format_exc()))
    finally:
        for env in envs:
            env.close()


class EnvPool:
    def __init__(self, env_fns: Sequence[EnvFn], workers: int = 0) -> None:
        if not env_fns:
            raise ValueError("an EnvPool needs at least one sub-env")
        if workers < 0 or workers > len(env_fns):
            raise ValueError(f"workers ({workers}) must be 0 (in-process) up to the number of sub-envs ({len(env_fns)})")
        self.num_envs, self.workers = len(env_fns), workers
        self.envs = [fn() for fn in env_fns[: 1 if workers else None]]  # in-process sub-envs (with workers: a probe)
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self._pipes, self._processes = [], []
        if workers:
            self.envs.pop().close()
            self._start_workers(env_fns)

    def _start_workers(self, env_fns: Sequence[EnvFn]) -> None:
        context = multiprocessing.get_context("spawn")
        for w in range(self.workers):
            mine, theirs = context.Pipe()
            process = context.Process(target=_serve, args=(theirs, list(env_fns[w :: self.workers])), daemon=True)
            process.start()
            theirs.close()
            self._pipes.append(mine)
            self._processes.append(process)
        for w in range(self.workers):
            self._answer(w)

    def _answer(self, worker: int):
        status, payload = self._pipes[worker].recv()
        if status == "error":
            raise RuntimeError(f"env worker {worker} failed:\n{payload}")
        return payload

    def _call(self, command: str, env_ids: Sequence[int], args: Sequence[tuple]) -> list:
        """Run `command` on each of `env_ids` (with its argument tuple); results in the order of env_ids."""
        if not self.workers:
            run = {"reset": _reset, "step": _step}[command]
            return [run(self.envs[i], *a) for i, a in zip(env_ids, args, strict=True)]
        messages: dict[int, list] = {}
        for i, a in zip(env_ids, args, strict=True):
            messages.setdefault(i % self.workers, []).append((i // self.workers, *a))
        for w, items in messages.items():
            self._pipes[w].send((command, items))
        answers = {w: iter(self._answer(w)) for w in messages}
        return [next(answers[i % self.workers]) for i in env_ids]

    def reset(self, env_ids: Sequence[int], seeds: Sequence[int], scenarios: Sequence | None = None) -> list[dict[str, np.ndarray]]:
        """Start an episode on each of `env_ids` with its seed (and, for door envs, its scenario if not None)."""
        return self._call("reset", env_ids, list(zip(seeds, scenarios or [None] * len(env_ids), strict=True)))

    def step(self, env_ids: Sequence[int], actions: np.ndarray) -> list[Transition]:
        """Step exactly `env_ids`, actions[k] on env_ids[k]; the others stay where they are."""
        return self._call("step", env_ids, [(a,) for a in actions])

    def stack(self, observations: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        """Observations as one batch, in the observation space's dtypes (what a vector env would give)."""
        spaces = self.single_observation_space.items()
        return {k: np.stack([o[k] for o in observations]).astype(space.dtype, copy=False) for k, space in spaces}

    def close(self) -> None:
        for env in self.envs:
            env.close()
        for pipe, process in zip(self._pipes, self._processes, strict=True):
            try:
                pipe.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
            process.join(timeout=10)
            if process.is_alive():
                process.terminate()
        self.envs, self._pipes, self._processes = [], [], []
