"""Validation for less (issue #33): would fewer validation episodes change what a run decides?

    for s in 0 1 2 3 4; do .venv/bin/epg-adapt --door-offset 0.05 --seed $s --log_episodes eval --output_dir outputs/val/seed$s; done
    .venv/bin/python benchmarks/validation_for_less.py outputs/val/seed*

Validation seeds are consecutive, so a run's first n validation episodes are the ones `--eval_episodes n` would
play. From each run's logged validation episodes (run.mcap) this replays `--keep_best` (the best success at the
target so far, ties: the later; a generation that kept its parent reuses its validation) on the first n of them,
and says which policy each n would have returned (named by the generation that first validated it), the first
generation validated at >= 90%, and the validation env steps spent up to it. The training walk does not read
validation at a single offset, so everything else is the same run. Writes outputs/bench/validation_for_less.json.
"""

import argparse
import json
from pathlib import Path

from common import OUT  # benchmarks/common.py: a script's folder is on its path

from epg_lerobot.runlog import read_run_log

EPISODES = (5, 10, 15, 20)


def validations(run: Path) -> tuple[list[tuple[int, int]], dict[int, list[tuple[int, bool, int]]]]:
    """((generation, learning steps after it) in row order, -1 first; each validated generation's (seed, success,
    length) by seed)."""
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    played: dict[int, list[tuple[int, bool, int]]] = {}
    for episode in read_run_log(run / "run.mcap").episodes:
        if episode.info["kind"] == "validation":
            info = episode.info
            played.setdefault(info["generation"], []).append((info["seed"], info["success"], info["length"]))
    return [(r["generation"], r["env_steps"]) for r in rows], {g: sorted(eps) for g, eps in played.items()}


def replay(generations: list[tuple[int, int]], played: dict, n: int) -> dict:
    """What a run validating on its first n episodes would have decided and spent."""
    policy, rate, steps = None, None, 0
    best = first_90 = None
    for g, learning_steps in generations:
        if g in played:  # a new policy, validated; otherwise the parent's validation is reused
            policy, episodes = g, played[g][:n]
            rate, steps = sum(s for _, s, _ in episodes) / len(episodes), steps + sum(length for *_, length in episodes)
        if best is None or rate >= best[1]:
            best = (policy, rate)
        if first_90 is None and rate >= 0.9:
            first_90 = {"generation": g, "learning_steps": learning_steps, "validation_steps": steps}
    return {"kept_policy": best[0], "kept_validation": best[1], "first_90": first_90}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="epg-adapt output dirs run with --log_episodes eval")
    args = parser.parse_args()
    report = {}
    for run in args.runs:
        generations, played = validations(run)
        report[run.name] = {n: replay(generations, played, n) for n in EPISODES}
        full = report[run.name][max(EPISODES)]
        print(f"{run.name}: returns the policy of generation {full['kept_policy']} with {max(EPISODES)} validation episodes")
        for n in EPISODES:
            r, same = report[run.name][n], report[run.name][n]["kept_policy"] == full["kept_policy"]
            at = r["first_90"] or {}
            print(
                f"  {n:>2} episodes: returns {r['kept_policy']} ({'the same' if same else 'ANOTHER'}); first >= 90% at generation "
                f"{at.get('generation')}, {at.get('learning_steps')} learning + {at.get('validation_steps')} validation steps"
            )
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "validation_for_less.json").write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
