"""An adaptation run's checkpoint: where the run stands (`RunState`), written after every generation beside
the previous one, read back on --resume, and shared from rank 0 with every rank, so that a resumed run repeats
exactly what the uninterrupted one did."""

import dataclasses
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file

from epg_lerobot.distributed import Ranks
from epg_lerobot.learning.context import AdaptContext
from epg_lerobot.policies.loading import load_policy, save_policy

CHECKPOINT = "checkpoint"
BEST_PARAMS = "best_params.safetensors"  # in the checkpoint: the best-validated parameters so far
STATE = "state.json"


@dataclass
class RunState:
    """Where a run stands after its last finished generation."""

    generation: int = 0  # generations finished
    env_steps: int = 0  # learning env steps spent
    eval_env_steps: int = 0  # validation env steps spent
    wall_time: float = 0.0  # seconds, across resumes
    rows: int = 0  # rows of metrics.jsonl it accounts for
    region_fraction: float = 1.0  # a curriculum's stage (1: the whole region)
    mastered_fraction: float = 0.0  # the curriculum's last stage validated at --curriculum.widen_at (0: the demo's scene)
    curriculum: bool = False  # whether stages run: --curriculum.start, or engaged by --curriculum.unsolved_start
    validation: dict | None = None  # the last validation
    validation_current: bool = False  # whether it measured the current parameters on the current stage
    best: dict | None = None  # the best validation so far: {"generation": g, <metric>: value}
    after_stages: dict | None = None  # stages that stopped short: the last policy's validation at the target, won or lost
    start_at_target: dict | None = None  # --keep_best with --curriculum.start: the start's validation at the target

    def __post_init__(self) -> None:  # JSON and older checkpoints keep numbers loosely typed
        self.generation, self.env_steps, self.eval_env_steps, self.rows = map(
            int, (self.generation, self.env_steps, self.eval_env_steps, self.rows)
        )
        self.wall_time, self.region_fraction = float(self.wall_time), float(self.region_fraction)
        self.mastered_fraction = float(self.mastered_fraction)
        self.validation_current, self.curriculum = bool(self.validation_current), bool(self.curriculum)

    @property
    def at_target(self) -> bool:
        """Whether the next generation trains and validates at the target scene, not a curriculum's nearer stage."""
        return self.region_fraction >= 1

    @classmethod
    def from_json(cls, data: dict) -> "RunState":
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})


def save_checkpoint(out: Path, ctx: AdaptContext, mu: torch.Tensor, best_mu: torch.Tensor, state: RunState) -> None:
    """Write the new checkpoint beside the old one (its state.json last), then swap by two renames: a crash
    at any point leaves one complete checkpoint (see `has_checkpoint`)."""
    tmp, old, final = out / f"{CHECKPOINT}.tmp", out / f"{CHECKPOINT}.old", out / CHECKPOINT
    for leftover in (tmp, old):
        shutil.rmtree(leftover, ignore_errors=True)
    ctx.policy.set_flat_params(mu)
    save_policy(tmp / "pretrained_model", ctx.loaded)
    save_file(ctx.value_net.state_dict(), tmp / "value_net.safetensors")
    save_file({"params": best_mu}, tmp / BEST_PARAMS)
    (tmp / STATE).write_text(json.dumps(dataclasses.asdict(state)))
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)


def has_checkpoint(out: Path, repair: bool = False) -> bool:
    """Whether `out` holds a complete checkpoint. A kill between the swap's two renames leaves the new one
    complete as checkpoint.tmp (state.json is written last); `repair` moves it into place."""
    final, tmp = out / CHECKPOINT, out / f"{CHECKPOINT}.tmp"
    if (final / STATE).exists():
        return True
    if not (tmp / STATE).exists():
        return False
    if repair:
        shutil.rmtree(final, ignore_errors=True)
        tmp.rename(final)
    return True


def load_checkpoint(out: Path, value_net: torch.nn.Module, renders: bool) -> tuple[torch.Tensor, torch.Tensor, RunState]:
    """The checkpoint's parameters, best-validated parameters and state; the value net is loaded in place."""
    folder = out / CHECKPOINT
    mu = load_policy(folder / "pretrained_model", check_renderer=renders).policy.get_flat_params()
    value_net.load_state_dict(load_file(folder / "value_net.safetensors"))
    return mu, load_file(folder / BEST_PARAMS)["params"], RunState.from_json(json.loads((folder / STATE).read_text()))


def share_start(ranks: Ranks, mu: torch.Tensor, best_mu: torch.Tensor, value_net: torch.nn.Module, state: RunState) -> RunState:
    """Every rank starts from rank 0's parameters and state (rank 0 alone reads a checkpoint)."""
    ranks.broadcast(mu)
    ranks.broadcast(best_mu)
    for tensor in value_net.state_dict().values():
        ranks.broadcast(tensor)
    if ranks.world == 1:
        return state
    return RunState.from_json(broadcast_json(ranks, dataclasses.asdict(state)))


def broadcast_json(ranks: Ranks, value):
    """Rank 0's JSON-able `value` on every rank (as UTF-8 bytes: nothing is unpickled)."""
    data = torch.tensor(list(json.dumps(value).encode()) if ranks.is_main else [], dtype=torch.uint8)
    size = ranks.broadcast(torch.tensor([len(data)], dtype=torch.int64))
    data = ranks.broadcast(data if ranks.is_main else torch.empty(int(size), dtype=torch.uint8))
    return json.loads(bytes(data.tolist()).decode())
