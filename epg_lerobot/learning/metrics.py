"""One row of an adaptation run's metrics (metrics.jsonl and the run log's /metrics), as one typed schema:
the runner's bookkeeping and validation, then what the generation reports (`GenerationResult`'s fitness and
info) flattened beside them."""

from dataclasses import dataclass, field

import numpy as np

RUNNER_KEYS = ("generation", "env_steps", "eval_env_steps", "success_rate", "eval_return", "wall_time")  # every row has these
FITNESS_KEYS = ("fitness_min", "fitness_mean", "fitness_max")  # every row of a generation has these too


@dataclass
class MetricsRow:
    generation: int  # -1: the starting policy, before any generation
    env_steps: int  # learning env steps so far
    eval_env_steps: int  # validation env steps so far
    success_rate: float  # the validation's (door) or 0 (Gym)
    eval_return: float  # the validation's mean return
    wall_time: float  # seconds since the run started, across resumes
    fitness: np.ndarray | None = None  # the generation's population fitness (None: the start)
    info: dict = field(default_factory=dict)  # what the generation and the runner say of it (None values left out)

    def to_json(self) -> dict:
        row = {key: getattr(self, key) for key in RUNNER_KEYS}
        if self.fitness is not None:
            row.update(zip(FITNESS_KEYS, (float(self.fitness.min()), float(self.fitness.mean()), float(self.fitness.max())), strict=True))
        row.update({k: v for k, v in self.info.items() if v is not None})
        return row
