"""`epg-adapt --algo moved_demo`: behaviour cloning of the one demo, moved to each training episode's door.

One generation (issue #17, docs/results/workspace.md):
1. `episodes` training seeds draw their doors from the target scene (a region, or one jittered offset), and
   the demo of `--dataset` moved with each door (`DemoFollower`) drives one episode there, frame by frame;
   a moved demo that does not open its door is left out (its steps still count), with a warning;
2. the policy regresses its mean action onto every kept moved-demo frame so far (`dagger.regress`:
   squared error, `steps` Adam steps from a fresh optimiser), seeing only the frame and the hand state.

No exploration and no reward: door and handle move rigidly with the door, so the demo shifted by the
door's displacement is a demonstration for a door the demo never saw; what the cloned policy lacked there
was demonstrations, and EPG's 0/1 fitness found none (docs/results/workspace.md, "Before: EPG over the region"). The trainer
knows each training door because it drew it; the policy never gets it.

A resumed run regenerates the earlier generations' moved demos from their seeds (they do not depend on
the policy), so a checkpoint holds no frames.
"""

import sys

import numpy as np
import torch
from tqdm import tqdm

from epg_lerobot.baselines.configuration_moved_demo import MovedDemoConfig
from epg_lerobot.dagger import Labels, labelled_episode, regress
from epg_lerobot.datasets.moved_demo import DemoPath, demo_teacher
from epg_lerobot.envs.task_scenario import Scenario
from epg_lerobot.envs.vector import make_scenario_env
from epg_lerobot.learning.algorithm import Algorithm
from epg_lerobot.learning.context import AdaptContext, GenerationResult
from epg_lerobot.seeds import Purpose


class MovedDemoBC(Algorithm):
    """--algo moved_demo over one run: it keeps the moved demos recorded so far, and the env they run in
    (in this process: the follower reads the episode's door from the env's reset). It logs no episode."""

    def __init__(self, cfg: MovedDemoConfig, demo: DemoPath, scenario: Scenario) -> None:
        self.cfg, self.teacher, self.scenario = cfg, demo_teacher(demo), scenario
        self.frames = Labels()
        self.recorded = 0  # generations whose moved demos are in `frames`

    def setup(self, ctx: AdaptContext) -> None:
        super().setup(ctx)
        self.env = make_scenario_env(self.scenario)

    def record(self, generation: int) -> tuple[int, np.ndarray]:
        """Generation `generation`'s moved demos that opened their door into `frames`: the env steps of all
        of them, and which opened it. (Cloning a demo that failed would teach the failure.)"""
        steps, opened = 0, []
        for seed in self.ctx.training_seeds(generation, Purpose.DAGGER, self.cfg.episodes):
            obs, actions, success = labelled_episode(self.env, seed, None, self.teacher)
            steps += len(actions)
            if success:
                self.frames.add(obs, actions)
            opened.append(success)
        self.recorded += 1
        return steps, np.array(opened, dtype=np.float64)

    def generation(self, generation: int, mu: torch.Tensor) -> GenerationResult:
        while self.recorded < generation:  # resumed: the earlier generations' demos, counted when they ran
            self.record(self.recorded)
        steps, opened = self.record(generation)
        if not opened.all():
            tqdm.write(
                f"warning: generation {generation}: {int((1 - opened).sum())} of {len(opened)} moved demos did not open their door "
                "and are left out (a --door-angle or --handle-offset changes the demo's path, which moving it does not follow)",
                file=sys.stderr,
            )
        info = {"demo_success": float(opened.mean()), "demo_frames": len(self.frames)}
        if not len(self.frames):  # nothing to clone yet: the policy stays
            return GenerationResult(mu, steps, opened, [], info)
        ctx = self.ctx
        ctx.policy.set_flat_params(mu)
        optimizer = torch.optim.Adam(ctx.policy.parameters(), lr=ctx.policy.config.optimizer_lr)
        batches = ctx.generator(generation, Purpose.DAGGER)
        with ctx.training():
            info["regress_loss"] = regress(ctx.loaded, optimizer, self.frames, self.cfg.steps, self.cfg.batch_size, batches)
        return GenerationResult(ctx.policy.get_flat_params(), steps, opened, [], info)

    def close(self) -> None:
        self.env.close()
