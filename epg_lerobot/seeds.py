"""Every episode seed has one purpose, and the purposes never share a seed.

An episode's seed decides the door's jitter and the hand's start, which decide most of whether the episode
succeeds. So a success rate only measures generalisation if its seeds were never seen while learning, and a
policy picked on validation seeds must be reported on test seeds it was not picked on:

    recording   [0, 10^6)             the scripted demos (epg-record)
    test        [10^7, 5 * 10^8)      epg-eval, and epg-adapt's final test of the policy it returns
    validation  [5 * 10^8, 10^9)      epg-adapt's per-generation evaluation (the learning curve)
    training    [10^9, 2^31)          every episode an algorithm learns or selects from

Training seeds are a hash of (run seed, generation, purpose, index) into their range: any generation count fits.
"""

from dataclasses import dataclass
from enum import IntEnum

import numpy as np


@dataclass(frozen=True)
class SeedRange:
    name: str
    start: int
    stop: int  # exclusive

    def __contains__(self, seed: int) -> bool:
        return self.start <= seed < self.stop


RECORDING = SeedRange("recording", 0, 10**6)
TEST = SeedRange("test", 10**7, 5 * 10**8)
VALIDATION = SeedRange("validation", 5 * 10**8, 10**9)
TRAINING = SeedRange("training", 10**9, 2**31)
SEEDS_PER_SCENARIO = 100_000  # episodes of one (run seed, scenario) in the test and validation ranges
MAX_RUN_SEED = 999  # --seed of every CLI


def check_run_seed(seed: int) -> None:
    if not 0 <= seed <= MAX_RUN_SEED:
        raise ValueError(f"--seed must be in [0, {MAX_RUN_SEED}], got {seed}")


def held_out_seeds(split: SeedRange, run_seed: int, n_scenarios: int, episodes: int) -> list[list[int]]:
    """Seeds of `episodes` episodes for each of `n_scenarios` scenarios, in the test or validation range.

    Scenario s of run seed r starts at split.start + (r * n_scenarios + s) * SEEDS_PER_SCENARIO, so seed 0's
    single-scenario test seeds are 10^7, 10^7 + 1, ... (the seeds of every epg-eval table in docs/results).
    """
    if split not in (TEST, VALIDATION):
        raise ValueError(f"held-out seeds come from the test or validation range, not {split.name}")
    check_run_seed(run_seed)
    if not 1 <= episodes <= SEEDS_PER_SCENARIO:
        raise ValueError(f"episodes per scenario must be in [1, {SEEDS_PER_SCENARIO}], got {episodes}")
    first = split.start + run_seed * n_scenarios * SEEDS_PER_SCENARIO
    if first + n_scenarios * SEEDS_PER_SCENARIO > split.stop:
        raise ValueError(
            f"{n_scenarios} scenarios with --seed {run_seed} run past the {split.name} seed range: use fewer scenarios or a smaller seed"
        )
    return [[first + s * SEEDS_PER_SCENARIO + e for e in range(episodes)] for s in range(n_scenarios)]


def training_seed(run_seed: int, generation: int, *keys: int) -> int:
    """A seed in the training range, the same for the same (run seed, generation, keys) on every machine."""
    check_run_seed(run_seed)
    draw = int(np.random.SeedSequence([run_seed, generation, *keys]).generate_state(1, np.uint64)[0])
    return TRAINING.start + draw % (TRAINING.stop - TRAINING.start)


def generator_seed(*keys: int) -> int:
    """The seed of a torch generator for one stream of draws (run seed, generation, purpose, ...)."""
    return int(np.random.SeedSequence(list(keys)).generate_state(1)[0])


class Purpose(IntEnum):
    """What a generator's or a training seed's draws are for: one stream each, so changing how many draws
    one operator makes leaves every other operator's draws as they were."""

    MUTATION = 0
    ROLLOUT = 1
    PPO = 2
    CROSSOVER = 3
    VALUE = 4
    DAGGER = 5
    CHILD_CHECK = 6
    ACCEPT = 7
    FOCUS = 8
    CONFIRM = 9
    ES_NOISE = 20
    ES_ROLLOUT = 21
