"""DAgger into one image policy (issue #17): the student drives, a teacher labels every state it visits, and
the student regresses its mean action onto all labels gathered so far.

The teacher is whatever acts well where the episode's door stands: Meta-World's scripted expert (the ceiling
of what the student can learn, `experiments/workspace_ceiling.py`), the one demo moved with the door
(`epg_lerobot.datasets.moved_demo`; measured: its labels on the student's own states drag the student down,
BC on its own episodes does not), or a policy adapted to that part of the workspace
(`experiments/workspace_cells.py`). The student sees what it sees in epg-adapt, the frame and the hand state;
which teacher labels an episode may depend on where the trainer put the door, the student never does.

The loss is the squared error of the Gaussian's mean: the teachers' labels are their mean actions, and the
negative log-likelihood of a deterministic label drives the std to its floor, where its 1/std^2 gradients
made a DAgger round collapse (measured: the student went 75% -> 0% on its round's episodes).
"""

import numpy as np
import torch

from epg_lerobot.datasets.record import Act, Teacher
from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.policies.loading import LoadedPolicy, load_policy
from epg_lerobot.seeds import Purpose, generator_seed


def fixed_teacher(act: Act) -> Teacher:
    """A policy as a teacher: the same labeller in every episode."""
    return lambda env, info: act


def policy_act(loaded: LoadedPolicy) -> Act:
    """A policy's mean action on one observation."""
    return lambda obs: loaded.act({k: v[None] for k, v in obs.items()})[0]


def new_student(policy_path, seed: int) -> tuple[LoadedPolicy, torch.optim.Optimizer, torch.Generator]:
    """The policy at `policy_path` as a student: its Adam optimiser (the policy's own lr) and the generator of
    its minibatches, seeded by `seed`. Torch runs on one thread: the env steps in this process."""
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    student = load_policy(policy_path)
    optimizer = torch.optim.Adam(student.policy.parameters(), lr=student.policy.config.optimizer_lr)
    return student, optimizer, torch.Generator().manual_seed(generator_seed(seed, Purpose.DAGGER))


def labelled_episode(env: DoorEnv, seed: int, driver: Act | None, teacher: Teacher) -> tuple[dict[str, np.ndarray], np.ndarray, bool]:
    """One episode driven by `driver` (None: the teacher drives); every visited state labelled by `teacher`.
    Returns the observations, the labels and whether the door opened."""
    obs, info = env.reset(seed=seed)
    teach = teacher(env, info)
    pixels, states, labels, success = [], [], [], False
    for _ in range(env.scenario.horizon):
        label = teach(obs)
        pixels.append(obs["pixels"])
        states.append(obs["agent_pos"])
        labels.append(label)
        obs, _, terminated, truncated, info = env.step(label if driver is None else driver(obs))
        success = info["is_success"]
        if terminated or truncated:
            break
    return {"pixels": np.stack(pixels), "agent_pos": np.stack(states)}, np.stack(labels).astype(np.float32), bool(success)


class Labels:
    """Every labelled state so far (the DAgger aggregate)."""

    def __init__(self) -> None:
        self.obs: dict[str, list[np.ndarray]] = {"pixels": [], "agent_pos": []}
        self.actions: list[np.ndarray] = []

    def add(self, obs: dict[str, np.ndarray], actions: np.ndarray) -> None:
        for key in self.obs:
            self.obs[key].append(obs[key])
        self.actions.append(actions)

    def __len__(self) -> int:
        return sum(len(a) for a in self.actions)

    def arrays(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        return {k: np.concatenate(v) for k, v in self.obs.items()}, np.concatenate(self.actions)


def regress(loaded: LoadedPolicy, optimizer: torch.optim.Optimizer, labels: Labels, steps: int, batch_size: int, generator) -> float:
    """`steps` Adam steps of the student's mean onto the labels (squared error summed over action dims); the
    last minibatch's loss."""
    obs, actions = labels.arrays()
    policy = loaded.policy
    policy.train()
    for _ in range(steps):
        idx = torch.randint(0, len(actions), (batch_size,), generator=generator).numpy()
        mean = policy.distribution(loaded.batch({k: v[idx] for k, v in obs.items()})).mean
        loss = (mean - torch.from_numpy(actions[idx])).pow(2).sum(-1).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    policy.eval()
    return loss.item()
