import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from epg_lerobot.cli.train import TrainConfig, train
from epg_lerobot.configs.dataset import DatasetArgs
from epg_lerobot.datasets.loading import check_policy_matches_dataset, load_all_frames, open_dataset
from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.renderer_id import RENDERER_ID
from epg_lerobot.envs.scenario import DoorScenario
from epg_lerobot.evaluation import evaluate
from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import PolicyFeatureError
from epg_lerobot.policies.loading import PolicyLoadError, load_policy

REPO = "test/door_small"
SHIPPED = Path(__file__).parents[1] / "policies" / "door_bc"


@pytest.fixture(scope="module")
def trained(small_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("bc") / "run"
    cfg = TrainConfig(dataset=DatasetArgs(REPO, str(small_dataset)), output_dir=str(out), steps=150, save_freq=100, log_freq=10)
    train(cfg)
    return out


def dataset_nll(loaded, dataset) -> float:
    frames = load_all_frames(dataset, loaded)
    loaded.policy.eval()  # the images as recorded
    with torch.no_grad():
        return loaded.policy(frames)[0].item()


def test_bc_lowers_the_nll_of_demo_actions(trained, small_dataset):
    from epg_lerobot.bc import build_policy

    dataset = open_dataset(REPO, small_dataset)
    torch.manual_seed(0)
    untrained = build_policy(TrainConfig(dataset=DatasetArgs(REPO, str(small_dataset))), dataset)
    before = dataset_nll(untrained, dataset)
    after = dataset_nll(load_policy(trained), dataset)
    assert after < before - 1.0, (before, after)
    log = [json.loads(line) for line in (trained / "train_log.jsonl").read_text().splitlines()]
    assert log[-1]["step"] == 150 and (trained / "loss.png").stat().st_size > 1000


def test_bc_with_squared_error_regresses_the_mean_and_leaves_the_std(small_dataset, tmp_path):
    from epg_lerobot.configs.policy import EPGGaussianArchitecture

    cfg = TrainConfig(
        dataset=DatasetArgs(REPO, str(small_dataset)), output_dir=str(tmp_path / "mse"), steps=100, log_freq=10, save_freq=100
    )
    cfg.policy = EPGGaussianArchitecture(bc_loss="mse")
    train(cfg)
    log = [json.loads(line) for line in (tmp_path / "mse" / "train_log.jsonl").read_text().splitlines()]
    assert log[-1]["mse"] < log[0]["mse"] / 2, log
    assert abs(log[-1]["std"] - log[0]["std"]) < 1e-3, "the squared error of the mean gives the std no gradient"
    loaded = load_policy(tmp_path / "mse")
    assert loaded.policy.config.bc_loss == "mse"  # saved with the policy: lerobot-train on it trains the same loss


def test_training_forward_shifts_the_images_and_evaluation_does_not(small_dataset):
    """The DrQ shifts live in the policy's training forward, so lerobot-train's batches get them as epg-train's
    do: reproducible for a given generator, absent in eval mode and with shift_augment 0."""
    loaded = load_policy(SHIPPED)
    frames = load_all_frames(open_dataset(REPO, small_dataset), loaded)
    batch = {k: v[:32] for k, v in frames.items()}
    policy = loaded.policy

    def loss(shift: int, training: bool, seed: int = 0) -> float:
        policy.config.shift_augment = shift
        policy.train(training)
        with torch.no_grad():
            return policy(batch, generator=torch.Generator().manual_seed(seed))[0].item()

    recorded = loss(2, training=False)
    assert loss(0, training=True) == recorded
    shifted = loss(2, training=True)
    assert shifted != recorded and loss(2, training=True) == shifted and loss(2, training=True, seed=1) != shifted


def test_bc_loss_auto_chooses_the_squared_error_on_moved_demos_and_the_nll_on_a_scripted_demo(small_dataset, trained, tmp_path):
    """The default --policy.bc_loss auto resolves by the dataset (its sidecar's moved_demo), once, and is saved as
    what it chose, so a reloaded policy and stock lerobot-train (the policy sees the dataset's meta) train the same."""
    from epg_lerobot.cli.record import main as record

    moved = tmp_path / "moved"
    flags = ["--root", str(moved), "--repo-id", "test/moved", "--moved_demo", str(small_dataset), "--door-region", "0:0.02,0:0.02,0"]
    assert record([*flags, "--episodes", "1", "--augment", "0"]) == 0
    out = tmp_path / "bc_moved"
    train(TrainConfig(dataset=DatasetArgs("test/moved", str(moved)), output_dir=str(out), steps=2, save_freq=2, log_freq=1))
    assert json.loads((out / "pretrained_model" / "config.json").read_text())["bc_loss"] == "mse"
    assert "mse" in json.loads((out / "train_log.jsonl").read_text().splitlines()[-1])
    assert json.loads((trained / "pretrained_model" / "config.json").read_text())["bc_loss"] == "nll"  # the scripted demo's
    assert load_policy(SHIPPED).policy.config.bc_loss == "nll"  # a policy saved before the field: the NLL it was trained with


def test_output_layout_is_lerobots(trained):
    model = trained / "pretrained_model"
    for name in ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"):
        assert (model / name).exists(), name
    assert json.loads((model / "config.json").read_text())["type"] == "epg_gaussian"
    assert (trained / "checkpoints" / "last").resolve().name == "000150"
    assert (trained / "checkpoints" / "000100" / "training_state" / "optimizer_state.safetensors").exists()


def test_save_load_gives_identical_actions(trained, tmp_path):
    from epg_lerobot.policies.loading import save_policy

    first = load_policy(trained)
    save_policy(tmp_path / "copy", first)
    second = load_policy(tmp_path / "copy")
    env = DoorEnv(DoorScenario())
    obs, _ = env.reset(seed=3)
    batch = {k: v[None] for k, v in obs.items()}
    np.testing.assert_array_equal(first.act(batch), second.act(batch))
    torch.testing.assert_close(first.policy.distribution(first.batch(batch)).stddev, second.policy.distribution(second.batch(batch)).stddev)


def test_flat_parameters_round_trip(trained):
    policy = load_policy(trained).policy
    flat = policy.get_flat_params()
    assert flat.shape == (policy.num_params,)
    perturbed = flat + 0.01 * torch.randn_like(flat)
    policy.set_flat_params(perturbed)
    torch.testing.assert_close(policy.get_flat_params(), perturbed)
    policy.set_flat_params(flat)
    torch.testing.assert_close(policy.get_flat_params(), flat)
    with pytest.raises(ValueError, match="entries"):
        policy.set_flat_params(flat[:-1])


def test_distribution_api_for_epg(trained):
    loaded = load_policy(trained)
    env = DoorEnv(DoorScenario())
    obs, _ = env.reset(seed=0)
    batch = loaded.batch({k: v[None] for k, v in obs.items()})
    dist = loaded.policy.distribution(batch)
    assert dist.log_prob(dist.mean).sum(-1).shape == (1,) and dist.entropy().shape == (1, 4)
    assert torch.distributions.kl_divergence(dist, dist).sum().item() == pytest.approx(0.0, abs=1e-6)


def test_resume_continues_to_the_same_policy(small_dataset, trained, tmp_path):
    out = tmp_path / "resumed"
    base = dict(dataset=DatasetArgs(REPO, str(small_dataset)), output_dir=str(out), save_freq=100, log_freq=10)
    train(TrainConfig(**base, steps=100))
    with pytest.raises(ValueError, match=r"--batch_size is 32 here but 64"):  # not the run it resumes
        train(TrainConfig(**base, steps=150, batch_size=32, resume=True))
    train(TrainConfig(**base, steps=150, resume=True))  # a longer budget is the same run
    torch.testing.assert_close(load_policy(out).policy.get_flat_params(), load_policy(trained).policy.get_flat_params())


def test_image_size_mismatch_fails_before_training(tmp_path_factory, tmp_path):
    from epg_lerobot.cli.record import DemoScenario, RecordConfig, record

    root = tmp_path_factory.mktemp("d32") / "door32"
    record(RecordConfig(DemoScenario(image_size=32), root=str(root), repo_id=REPO, augment=0))
    out = tmp_path / "never"
    with pytest.raises(PolicyFeatureError, match=r"shape \(3, 48, 48\).*\(3, 32, 32\)"):
        train(TrainConfig(dataset=DatasetArgs(REPO, str(root)), output_dir=str(out), steps=5))
    assert not (out / "checkpoints").exists()


def test_feature_mismatch_with_a_loaded_policy_is_named(trained, small_dataset):
    config = load_policy(trained).policy.config
    features = json.loads((small_dataset / "meta" / "info.json").read_text())["features"]
    wrong_action = {**features, "action": {**features["action"], "shape": [7]}}
    with pytest.raises(PolicyFeatureError, match=r"'action': the policy expects shape \(4,\), the dataset has \(7,\)"):
        check_policy_matches_dataset(config, wrong_action)
    no_state = {k: v for k, v in features.items() if k != "observation.state"}
    with pytest.raises(PolicyFeatureError, match="needs 'observation.state'"):
        check_policy_matches_dataset(config, no_state)


def test_missing_dataset_and_missing_policy_fail_clearly(tmp_path):
    from epg_lerobot.datasets.record import DatasetError

    with pytest.raises(DatasetError, match="record one with"):
        open_dataset(REPO, tmp_path / "nothing")
    with pytest.raises(PolicyLoadError, match="does not exist"):
        load_policy(tmp_path / "nothing")


def test_damaged_or_foreign_policies_get_one_line_errors(trained, tmp_path, capsys):
    import shutil

    from epg_lerobot.cli.eval import main as epg_eval

    cut, act = tmp_path / "cut", tmp_path / "act"
    for copy in (cut, act):
        shutil.copytree(trained / "pretrained_model", copy)
    (cut / "model.safetensors").write_bytes((trained / "pretrained_model" / "model.safetensors").read_bytes()[:1000])
    config = json.loads((act / "config.json").read_text())
    (act / "config.json").write_text(json.dumps({**config, "type": "act"}))
    for policy, message in ((cut, "model.safetensors is damaged or not a safetensors file"), (act, "holds a 'act' policy")):
        assert epg_eval(["--policy.path", str(policy), "--episodes", "1", "--workers", "0", "--output_json", str(tmp_path / "r.json")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "r.json").exists()


def test_epg_eval_is_reproducible_for_a_fixed_seed(trained):
    loaded = load_policy(trained)
    scenarios = [DoorScenario(), DoorScenario(door_offset="0.05")]
    runs = [evaluate(loaded, scenarios, 2, workers=0, seed=5, deterministic=False, progress=False) for _ in range(2)]
    for (res_a, eps_a), (res_b, eps_b) in zip(runs[0:1], runs[1:2], strict=True):
        assert [r.to_dict() for r in res_a] == [r.to_dict() for r in res_b]
        for a, b in zip(eps_a, eps_b, strict=True):
            np.testing.assert_array_equal(a.actions, b.actions)
    seeds = [ep.job.seed for ep in runs[0][1]]
    assert len(set(seeds)) == 4 and min(seeds) >= 10_000_000


def test_epg_eval_reports_are_named_by_what_differs_and_never_overwritten(tmp_path, monkeypatch, capsys):
    import shutil

    from epg_lerobot.cli.eval import main as epg_eval

    monkeypatch.chdir(tmp_path)
    for run in ("a", "b"):  # two runs' policies, both called pretrained_model
        shutil.copytree(Path(__file__).parents[1] / "policies" / "door_bc" / "pretrained_model", tmp_path / run / "pretrained_model")
    quick = ["--episodes", "1", "--horizon", "5", "--workers", "0"]
    for flags in (
        ["--policy.path", "a/pretrained_model"],
        ["--policy.path", "b/pretrained_model"],
        ["--policy.path", "a", "--door_angle", "-0.2"],
    ):
        assert epg_eval([*flags, *quick]) == 0
    names = sorted(p.name for p in (tmp_path / "outputs" / "eval").iterdir())
    assert names == ["a_0,0,0_door_angle-0.2_horizon5_episodes1.json", "a_0,0,0_horizon5_episodes1.json", "b_0,0,0_horizon5_episodes1.json"]
    before = (tmp_path / "outputs" / "eval" / names[1]).read_text()
    assert epg_eval(["--policy.path", "a", *quick]) == 2  # the same report again: refused, the old one kept
    assert "already exists; pass --overwrite true" in capsys.readouterr().err
    assert (tmp_path / "outputs" / "eval" / names[1]).read_text() == before
    assert epg_eval(["--policy.path", "a", *quick, "--overwrite", "true"]) == 0
    assert epg_eval(["--policy.path", "a", *quick, "--door-offset", "-0.05,0,0"]) == 0  # one triple, as in every CLI
    assert epg_eval(["--policy.path", "a", *quick, "--door-offsets", "0;0.05"]) == 0  # a grid
    reports = {p.name: json.loads(p.read_text()) for p in (tmp_path / "outputs" / "eval").iterdir()}
    assert [r["door_offset"] for r in reports["a_-0.05,0,0_horizon5_episodes1.json"]["results"]] == [[-0.05, 0.0, 0.0]]
    assert [r["door_offset"] for r in reports["a_0,0,0_0.05,0.05,0_horizon5_episodes1.json"]["results"]] == [[0, 0, 0], [0.05, 0.05, 0]]


@pytest.mark.slow
def test_a_dataset_edited_by_lerobot_edit_dataset_trains_with_a_warning(small_dataset, tmp_path):
    """LeRobot's own editor writes only LeRobot's files: epg-train takes the result (the images were ours),
    warning that it cannot check the renderer, and trains on the episodes that are left."""
    edited = tmp_path / "edited"
    # fmt: off
    cmd = [
        str(Path(sys.executable).parent / "lerobot-edit-dataset"), "--repo_id", REPO, "--root", str(small_dataset),
        "--new_repo_id", "test/edited", "--new_root", str(edited), "--operation.type", "delete_episodes",
        "--operation.episode_indices", "[1]",
    ]
    # fmt: on
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert not (edited / "meta" / "epg_lerobot.json").exists()
    with pytest.warns(UserWarning, match="cannot be checked against this renderer"):
        dataset = open_dataset("test/edited", edited)
    assert dataset.num_episodes == 2
    with pytest.warns(UserWarning):
        train(
            TrainConfig(dataset=DatasetArgs("test/edited", str(edited)), output_dir=str(tmp_path / "bc"), steps=2, save_freq=2, log_freq=1)
        )
    assert load_policy(tmp_path / "bc").policy.config.renderer == RENDERER_ID


@pytest.mark.slow
@pytest.mark.parametrize("task", [[], ["--env.task=drawer-open-v3"]])
def test_lerobot_eval_runs_the_shipped_policy_in_our_env(tmp_path, task):
    """The door by default, any Meta-World task by --env.task (the door's policy runs there; it is not its task)."""
    cmd = [
        str(Path(sys.executable).parent / "lerobot-eval"),
        f"--policy.path={SHIPPED / 'pretrained_model'}",
        "--env.type=epg_door",
        *task,
        "--eval.n_episodes=2",
        "--eval.batch_size=1",
        f"--output_dir={tmp_path}",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "'pc_success': " in proc.stderr + proc.stdout


@pytest.fixture(scope="module")
def reach_dataset(tmp_path_factory):
    """A task's LeRobotDataset as epg-record writes it: reach-v3's scripted demo + 2 noisy copies."""
    from epg_lerobot.cli.record import main as record

    root = tmp_path_factory.mktemp("data") / "reach_small"
    assert record(["--task", "reach-v3", "--root", str(root), "--repo_id", "test/reach_small", "--augment", "2"]) == 0
    return root


@pytest.mark.slow
@pytest.mark.parametrize("task", ["door-open-v3", "reach-v3"])
def test_lerobot_train_trains_epg_gaussian_via_plugin_discovery(task, small_dataset, reach_dataset, tmp_path):
    """Stock lerobot-train on our dataset (the door's, or a task's), and the policy it writes evaluates and
    adapts with our CLIs in that task."""
    dataset, repo = (small_dataset, REPO) if task == "door-open-v3" else (reach_dataset, "test/reach_small")
    # fmt: off
    cmd = [
        str(Path(sys.executable).parent / "lerobot-train"), "--policy.type=epg_gaussian", f"--dataset.repo_id={repo}",
        f"--dataset.root={dataset}", "--steps=4", "--batch_size=4", f"--output_dir={tmp_path / 'run'}",
        "--save_freq=4", "--num_workers=0", "--wandb.enable=false",
    ]
    # fmt: on
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    trained = tmp_path / "run" / "checkpoints" / "last" / "pretrained_model"
    assert not (trained / "epg_lerobot.json").exists()  # LeRobot's trainer writes only its own files
    loaded = load_policy(trained)  # the renderer check on: the config carries the dataset's renderer
    assert loaded.policy.config.type == "epg_gaussian" and loaded.policy.config.renderer == RENDERER_ID
    from epg_lerobot.cli.adapt import main as adapt  # and the LeRobot-trained policy evaluates and adapts
    from epg_lerobot.cli.eval import main as epg_eval

    report = tmp_path / "eval.json"
    where = ["--task", task, "--policy.path", str(trained), "--horizon", "20", "--workers", "0"]
    assert epg_eval([*where, "--episodes", "1", "--output_json", str(report)]) == 0
    assert json.loads(report.read_text())["results"][0]["scenario"].get("task", "door-open-v3") == task

    # fmt: off
    flags = [
        "--epg.population", "2", "--epg.episodes_per_individual", "1", "--epg.probe_episodes", "0",
        "--eval_episodes", "1", "--test_episodes", "1", "--generations", "1", "--log_mcap", "false",
        "--dataset.root", str(dataset), "--dataset.repo_id", repo, "--object-offset", "0.02",
    ]
    # fmt: on
    assert adapt([*where, "--output_dir", str(tmp_path / "adapted"), *flags]) == 0
    assert json.loads((tmp_path / "adapted" / "test.json").read_text())["scenario"].get("task", "door-open-v3") == task


def test_loading_a_policy_needs_no_renderer_and_a_state_policy_carries_none(tmp_path):
    from epg_lerobot.policies.loading import POLICY_SIDECAR, make_state_policy, save_policy

    probe = "import sys, epg_lerobot.policies.loading; print(sorted(m for m in sys.modules if m.split('.')[0] == 'OpenGL'))"
    assert subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip() == "[]"
    saved = save_policy(tmp_path / "mlp", make_state_policy(obs_dim=8, action_dim=2))
    assert "renderer" not in json.loads((saved / POLICY_SIDECAR).read_text())
    assert load_policy(saved).policy.config.renderer is None  # and it loads with the check on


@pytest.mark.parametrize("kind", ["image", "state"])
def test_a_populations_batched_forward_equals_loading_each_vector_in_turn(kind):
    """rollout's one-forward-per-step path: row r under parameter vector r, as set_flat_params + distribution
    gives it (up to float rounding), and the module's own parameters untouched."""
    from epg_lerobot.policies.loading import make_state_policy

    torch.manual_seed(0)
    if kind == "image":
        loaded = load_policy(Path(__file__).parents[1] / "policies" / "door_bc")
        env = DoorEnv(DoorScenario())
        obs = [env.reset(seed=s)[0] for s in range(4)]
        env.close()
        batch = loaded.batch({k: np.stack([o[k] for o in obs]) for k in obs[0]})
    else:
        loaded = make_state_policy(8, 2)
        batch = loaded.batch({"agent_pos": np.random.default_rng(0).normal(size=(4, 8)).astype(np.float32)})
    policy = loaded.policy
    mu = policy.get_flat_params()
    flats = torch.stack([mu + 0.05 * torch.randn_like(mu) for _ in range(4)])
    with torch.no_grad():
        batched = policy.population_distribution(flats, batch)
        assert torch.equal(policy.get_flat_params(), mu)
        for r in range(4):
            policy.set_flat_params(flats[r])
            one = policy.distribution({k: v[r : r + 1] for k, v in batch.items()})
            torch.testing.assert_close(batched.mean[r : r + 1], one.mean, rtol=1e-5, atol=1e-6)
            torch.testing.assert_close(batched.stddev[r : r + 1], one.stddev, rtol=1e-5, atol=1e-6)
    assert not torch.allclose(batched.mean[0], batched.mean[1])  # the rows do differ: each has its own policy


def lerobots_batch(loaded, observation: dict) -> dict:
    from lerobot.envs.utils import preprocess_observation

    return {k: v for k, v in loaded.preprocessor(preprocess_observation(observation)).items() if isinstance(v, torch.Tensor)}


def test_the_rollout_batch_is_lerobots_preprocessing_bitwise():
    """LoadedPolicy.batch skips LeRobot's pipeline for speed: the image and the state policy's batches must be
    what the pipeline gives, bit for bit, on env frames and on random ones; another normalisation keeps the pipeline."""
    from lerobot.configs import NormalizationMode
    from lerobot.configs.types import FeatureType

    from epg_lerobot.policies.loading import ObservationBatcher, make_state_policy

    image_policy, state_policy = load_policy(SHIPPED), make_state_policy(5, 2)
    assert image_policy._batcher is not None and image_policy._batcher.image is not None
    assert state_policy._batcher is not None and state_policy._batcher.state is None  # identity
    env, rng = DoorEnv(DoorScenario(door_offset=(0.05, 0.05, 0.0))), np.random.default_rng(0)
    frames = [env.reset(seed=7)[0], env.step(np.ones(4, np.float32))[0]]
    observations = [
        {k: np.stack([f[k] for f in frames]) for k in frames[0]},
        {"pixels": rng.integers(0, 256, (3, 48, 48, 3), dtype=np.uint8), "agent_pos": rng.normal(size=(3, 4)).astype(np.float32)},
    ]
    for observation in observations:
        ours, theirs = image_policy.batch(observation), lerobots_batch(image_policy, observation)
        assert ours.keys() == theirs.keys() and all(torch.equal(ours[k], theirs[k]) for k in ours)
    state = {"agent_pos": rng.normal(size=(4, 5)).astype(np.float32)}
    assert torch.equal(state_policy.batch(state)["observation.state"], lerobots_batch(state_policy, state)["observation.state"])
    normaliser = image_policy.preprocessor.steps[-1]
    normaliser.norm_map = {**normaliser.norm_map, FeatureType.STATE: NormalizationMode.MIN_MAX}
    assert ObservationBatcher.of(image_policy.preprocessor) is None
