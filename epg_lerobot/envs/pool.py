"""Sub-envs that step only when asked: the rollout collector's env container.

Gymnasium's vector envs step every sub-env every step. A population raced one individual at a time keeps one
sub-env busy, so the others simulate and render for nothing (with two worker processes, on two cores, that
idle worker takes the core the policy needs). An `EnvPool` steps exactly the sub-envs it is given, and
resets a sub-env only when told to, with the episode's seed (no autoreset).

`workers=0` steps every sub-env in this process. Otherwise the sub-envs are spread round-robin over that
many worker processes, which serve two kinds of request:

- `collect`: whole episodes. Each worker holds a copy of the policy (sent once) and runs a batch of jobs
  with the parameters and noise seeds of a `PolicyActor`, so a worker costs one message per batch of
  episodes, not one per step, and the workers and their policies' forward passes run in parallel. (Per-step
  messages cost ~0.7 ms of pipe wake-up each on a 2-core VM, a third of a door step: 2 workers stepping
  for the main process's policy ran only 1.17x in-process.)
- `reset` / `step`: a step sends one message per worker that has busy sub-envs (its actions for all of
  them), for callers that act in the main process (`collect_episodes` with any act function).

Workers fork from a server that never renders (`worker_server`: a child forked from a parent that holds a GL
context hangs) and that imported their modules once. They ignore Ctrl-C, which the main process handles
(checkpoint, log) before closing them.
"""

import dataclasses
import multiprocessing.connection
import pickle
import signal
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NoReturn

import gymnasium as gym
import numpy as np
import torch

from epg_lerobot.envs.rollout import Episode, EpisodeJob, PolicyActor, collect_episodes
from epg_lerobot.envs.worker_server import worker_context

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


def _send(pipe, message) -> None:
    """Plain pickle, which copies a tensor's bytes: multiprocessing's own pickler sends torch tensors as
    shared-memory file handles (torch.multiprocessing's reductions), which crashed the main process here
    (SIGSEGV in sendfds)."""
    pipe.send_bytes(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL))


def _receive(pipe):
    return pickle.loads(pipe.recv_bytes())  # only ever what this pool's own processes sent


def _serve(pipe, env_fns: list[EnvFn]) -> None:
    """A worker process: its sub-envs (an in-process pool) and, once sent, a copy of the policy."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    pool, loaded = None, None
    try:
        pool = EnvPool(env_fns)
        _send(pipe, ("ok", (pool.single_observation_space, pool.single_action_space)))
        while True:
            command, payload = _receive(pipe)
            if command == "reset":
                answer = [_reset(pool.envs[i], seed, scenario) for i, seed, scenario in payload]
            elif command == "step":
                answer = [_step(pool.envs[i], action) for i, action in payload]
            elif command == "policy":
                torch.set_num_threads(1)  # batch-1 forwards: more threads only steal the other workers' cores
                loaded, answer = payload, None
            elif command == "episodes":
                jobs, actor, keep_observations = payload
                answer = collect_episodes(pool, jobs, actor.bind(loaded), keep_observations)
            else:  # close
                break
            _send(pipe, ("ok", answer))
    except Exception:
        _send(pipe, ("error", traceback.format_exc()))
    finally:
        if pool is not None:
            pool.close()


class EnvPool:
    def __init__(self, env_fns: Sequence[EnvFn], workers: int = 0) -> None:
        if not env_fns:
            raise ValueError("an EnvPool needs at least one sub-env")
        if workers < 0 or workers > len(env_fns):
            raise ValueError(f"workers ({workers}) must be 0 (in-process) up to the number of sub-envs ({len(env_fns)})")
        self.num_envs, self.workers = len(env_fns), workers
        self._pipes, self._processes = [], []
        self._policy = None  # the LoadedPolicy the workers hold a copy of
        self._busy: set[int] = set()  # workers running a batch of episodes
        self.envs = [] if workers else [fn() for fn in env_fns]  # the in-process sub-envs
        if workers:  # the spaces are the first worker's word: no env built here only to read them
            self.single_observation_space, self.single_action_space = self._start_workers(env_fns)
        else:
            self.single_observation_space = self.envs[0].observation_space
            self.single_action_space = self.envs[0].action_space

    def _start_workers(self, env_fns: Sequence[EnvFn]) -> tuple[gym.Space, gym.Space]:
        """Start the workers, each building its sub-envs; the first one's (observation, action) spaces."""
        context = worker_context()
        for w in range(self.workers):
            mine, theirs = context.Pipe()
            process = context.Process(target=_serve, args=(theirs, list(env_fns[w :: self.workers])), daemon=True)
            process.start()
            theirs.close()
            self._pipes.append(mine)
            self._processes.append(process)
        return [self._answer(w) for w in range(self.workers)][0]

    def _tell(self, worker: int, message) -> None:
        try:
            _send(self._pipes[worker], message)
        except OSError:  # BrokenPipeError: it is gone
            self._died(worker)

    def _answer(self, worker: int):
        try:
            status, payload = _receive(self._pipes[worker])
        except (EOFError, OSError):  # it died without a word: killed, out of memory, or a crash in native code
            self._died(worker)
        if status == "error":
            raise RuntimeError(f"env worker {worker} failed:\n{payload}")
        return payload

    def _died(self, worker: int) -> NoReturn:
        self._busy.discard(worker)
        self._processes[worker].join(timeout=5)
        raise RuntimeError(f"env worker {worker} exited without answering (exit code {self._processes[worker].exitcode})") from None

    def _call(self, command: str, env_ids: Sequence[int], args: Sequence[tuple]) -> list:
        """Run `command` on each of `env_ids` (with its argument tuple); results in the order of env_ids."""
        if not self.workers:
            run = {"reset": _reset, "step": _step}[command]
            return [run(self.envs[i], *a) for i, a in zip(env_ids, args, strict=True)]
        messages: dict[int, list] = {}
        for i, a in zip(env_ids, args, strict=True):
            messages.setdefault(i % self.workers, []).append((i // self.workers, *a))
        for w, items in messages.items():
            self._tell(w, (command, items))
        answers = {w: iter(self._answer(w)) for w in messages}
        return [next(answers[i % self.workers]) for i in env_ids]

    def reset(self, env_ids: Sequence[int], seeds: Sequence[int], scenarios: Sequence | None = None) -> list[dict[str, np.ndarray]]:
        """Start an episode on each of `env_ids` with its seed (and, for door envs, its scenario if not None)."""
        return self._call("reset", env_ids, list(zip(seeds, scenarios or [None] * len(env_ids), strict=True)))

    def step(self, env_ids: Sequence[int], actions: np.ndarray) -> list[Transition]:
        """Step exactly `env_ids`, actions[k] on env_ids[k]; the others stay where they are."""
        return self._call("step", env_ids, [(a,) for a in actions])

    def collect(
        self,
        jobs: Sequence[EpisodeJob],
        loaded,
        actor: PolicyActor,
        keep_observations: bool = True,
        on_episode: Callable[[Episode], None] | None = None,
    ) -> list[Episode]:
        """Every job's episode, acted by `loaded`'s policy as `actor` says, in job order.

        In-process, `collect_episodes` on every sub-env. With workers, jobs go out in batches of
        (sub-envs // workers), the next batch to whichever worker answers first; a batch runs as one
        in-process collection on its worker, so which rows share a forward pass depends only on the batch,
        not on timing, and a collection is reproducible whatever the worker count.
        """
        if not self.workers:
            return collect_episodes(self, jobs, actor.bind(loaded), keep_observations, on_episode)
        if self._policy is not loaded:
            for w in range(self.workers):
                self._tell(w, ("policy", loaded))
            for w in range(self.workers):
                self._answer(w)
            self._policy = loaded
        size = self.num_envs // self.workers
        batches = deque(list(range(b, min(b + size, len(jobs)))) for b in range(0, len(jobs), size))
        results: list[Episode | None] = [None] * len(jobs)
        given: dict[int, list[int]] = {}

        def give(worker: int) -> None:
            batch = batches.popleft()
            self._tell(worker, ("episodes", ([jobs[j] for j in batch], actor.subset(batch), keep_observations)))
            given[worker] = batch
            self._busy.add(worker)

        for w in range(min(self.workers, len(batches))):
            give(w)
        while given:
            ready = multiprocessing.connection.wait([self._pipes[w] for w in given])
            for w in [w for w in given if self._pipes[w] in ready]:
                batch = given.pop(w)
                self._busy.discard(w)
                for j, episode in zip(batch, self._answer(w), strict=True):
                    results[j] = dataclasses.replace(episode, job=jobs[j])
                    if on_episode is not None:
                        on_episode(results[j])
                if batches:
                    give(w)
        return results

    def stack(self, observations: Sequence[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        """Observations as one batch, in the observation space's dtypes (what a vector env would give)."""
        spaces = self.single_observation_space.items()
        return {k: np.stack([o[k] for o in observations]).astype(space.dtype, copy=False) for k, space in spaces}

    def close(self) -> None:
        for env in self.envs:
            env.close()
        for w, (pipe, process) in enumerate(zip(self._pipes, self._processes, strict=True)):
            if w in self._busy:  # interrupted mid-batch: its answer would never be read
                process.terminate()
            try:
                _send(pipe, ("close", None))
            except (BrokenPipeError, OSError):
                pass
            process.join(timeout=10)
            if process.is_alive():
                process.terminate()
        self.envs, self._pipes, self._processes, self._busy = [], [], [], set()
