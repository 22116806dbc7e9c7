"""DAgger into one image policy (epg_lerobot/dagger.py) on the real door env and the shipped BC policy."""

import dataclasses
from pathlib import Path

import numpy as np
import torch

from epg_lerobot.dagger import Labels, labelled_episode, policy_act, regress
from epg_lerobot.datasets.moved_demo import demo_teacher, load_demo_path
from epg_lerobot.datasets.record import expert_teacher
from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.scenario import NOMINAL_DOOR_POS, DoorScenario
from epg_lerobot.policies.loading import load_policy

ROOT = Path(__file__).parents[1]


def mean_error(loaded, labels: Labels) -> float:
    obs, actions = labels.arrays()
    with torch.no_grad():
        mean = loaded.policy.distribution(loaded.batch(obs)).mean
    return float((mean - torch.from_numpy(actions)).pow(2).sum(-1).mean())


def test_the_teacher_labels_every_state_the_student_visits_and_regression_fits_them():
    env = DoorEnv(DoorScenario(door_offset=(0.1, 0.1, 0.0), horizon=40))
    student = load_policy(ROOT / "policies" / "door_bc")
    try:
        expert_obs, expert_labels, _ = labelled_episode(env, 10**9, None, expert_teacher)  # the expert drives and labels
        student_obs, student_labels, _ = labelled_episode(env, 10**9, policy_act(student), expert_teacher)
        again_obs, _, _ = labelled_episode(env, 10**9, policy_act(student), expert_teacher)
    finally:
        env.close()
    for obs, labels in ((expert_obs, expert_labels), (student_obs, student_labels)):
        assert len(labels) == len(obs["pixels"]) == len(obs["agent_pos"]) == 40  # no success at this door in 40 steps
        assert obs["pixels"].shape[1:] == (48, 48, 3) and labels.shape == (40, 4) and np.abs(labels).max() <= 1
    assert np.array_equal(again_obs["pixels"], student_obs["pixels"])  # an episode is its seed and its driver
    assert not np.array_equal(student_obs["agent_pos"], expert_obs["agent_pos"])  # the student went its own way
    acted = student.act({k: v[:5] for k, v in student_obs.items()})
    assert np.abs(acted - student_labels[:5]).max() > 0.05  # the labels are the expert's, not the student's actions
    labels = Labels()
    labels.add(expert_obs, expert_labels)
    labels.add(student_obs, student_labels)
    assert len(labels) == 80
    before = mean_error(student, labels)
    optimizer = torch.optim.Adam(student.policy.parameters(), lr=1e-3)
    regress(student, optimizer, labels, steps=60, batch_size=32, generator=torch.Generator().manual_seed(0))
    assert mean_error(student, labels) < 0.5 * before
    assert not student.policy.training  # left ready to act


def test_the_demo_moved_with_the_door_opens_it_at_the_far_corner_and_unmoved_does_not():
    demo = load_demo_path(ROOT / "datasets" / "door_demo")
    assert demo.hand.shape == (len(demo.gripper), 3) and np.allclose(demo.object_pos, NOMINAL_DOOR_POS)  # recorded without jitter
    env = DoorEnv(DoorScenario(door_offset=(0.125, 0.098, 0.0)), render=False)  # BC: 0%, the cell-by-cell students: 0%
    try:
        for seed in range(3):
            _, labels, success = labelled_episode(env, seed, None, demo_teacher(demo))
            assert success and np.abs(labels).max() <= 1
            obs, info = env.reset(seed=seed)
            act = demo_teacher(dataclasses.replace(demo, object_pos=info["object_pos"]))(env, info)  # shifted by nothing
            for _ in range(env.scenario.horizon):
                obs, _, terminated, truncated, step_info = env.step(act(obs))
                if terminated or truncated:
                    break
            assert not step_info["is_success"]
    finally:
        env.close()
