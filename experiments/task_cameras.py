"""The policy camera per task (issue #31), chosen by BC success at nominal, not by eye.

    .venv/bin/python experiments/task_cameras.py --work /work/cameras --tasks pick-place-v3 reach-v3   # resumes
    .venv/bin/python experiments/task_cameras.py --aggregate-only    # the page and the package file from the records

Per task and camera, each step one CLI run with its defaults: `epg-record --task T --camera C` (1 scripted demo +
9 noisy copies), `epg-train` (BC), `epg-eval` of BC at nominal (100 held-out test episodes). The choice: corner4
(the door's, every task's default so far) wherever its BC reaches >= 90%, else the camera with the most successes;
so only tasks whose corner4 BC falls short need the sweep (the 50-task table says which). Records go to
experiments/task_cameras/<task>.json; experiments/task_workspaces.py writes the choice into the package's task
file (epg_lerobot/envs/task_workspaces.json), which the CLIs read as the task's --camera default, and
experiments/metaworld_tasks.py then measures the new camera's frame against MuJoCo's (seconds; a test checks
each task's record names its camera); the page is docs/results/task_cameras.md.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

from common import run_step  # experiments/common.py: a script's folder is on its path

from epg_lerobot.envs.scenario import CAMERAS
from epg_lerobot.envs.task_names import check_task

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "experiments" / "task_cameras"
PAGE = ROOT / "docs" / "results" / "task_cameras.md"
DEFAULT, GOOD_ENOUGH, EPISODES = "corner4", 0.9, 100


def bc_at_nominal(task: str, camera: str, work: Path) -> dict:
    """BC from the task's one demo seen through `camera`: its successes at nominal."""
    where = work / task / camera
    demo, bc, report = where / "demo", where / "bc", where / "eval_bc.json"
    record = ["--task", task, "--camera", camera, "--root", str(demo), "--skip_failed_demos", "true", "--overwrite", "true"]
    run_step("epg-record", demo, *record)
    run_step("epg-train", bc, "--dataset.root", str(demo), "--output_dir", str(bc), "--overwrite", "true")
    # epg-eval shows the task's default camera unless told (and refuses it: the policy knows its own)
    flags = ["--task", task, "--camera", camera, "--policy.path", str(bc), "--object-offsets", "0", "--episodes", str(EPISODES)]
    flags += ["--output_json", str(report)]
    run_step("epg-eval", report, *flags)
    result = json.loads(report.read_text())["results"][0]
    return {k: result[k] for k in ("successes", "episodes", "success_rate", "ci95")}


def choose(rates: dict[str, dict]) -> str:
    """corner4 where it is good enough, else the camera with the most successes (the earlier in CAMERAS on a tie)."""
    if rates[DEFAULT]["success_rate"] >= GOOD_ENOUGH:
        return DEFAULT
    return max(rates, key=lambda c: (rates[c]["successes"], -CAMERAS.index(c)))


def measure(task: str, work: Path) -> dict:
    rates = {DEFAULT: bc_at_nominal(task, DEFAULT, work)}
    if rates[DEFAULT]["success_rate"] < GOOD_ENOUGH:
        rates.update({c: bc_at_nominal(task, c, work) for c in CAMERAS if c != DEFAULT})
    return {"task": task, "bc_at_nominal": rates, "chosen": choose(rates)}


def aggregate() -> None:
    records = [json.loads(p.read_text()) for p in sorted(RECORDS.glob("*.json"))]
    header = " | ".join(CAMERAS)
    lines = [
        "# The policy camera per task, by BC success at nominal (issue #31)",
        "",
        "BC from one scripted demo (+ 9 noisy copies) per camera, 100 held-out test episodes at nominal through that",
        "camera (the policy records it; epg-eval refuses another), 48x48; Wilson 95% intervals. corner4 stays wherever",
        "its BC reaches 90%; the others are swept only where it does not.",
        "Regenerate (resumes): `.venv/bin/python experiments/task_cameras.py --work DIR --tasks ...`.",
        "",
        f"| task | {header} | chosen |",
        f"| --- | {' | '.join('---' for _ in CAMERAS)} | --- |",
    ]
    for r in records:
        cells = []
        for camera in CAMERAS:
            rate = r["bc_at_nominal"].get(camera)
            cells.append(f"{rate['successes']}/{rate['episodes']} [{rate['ci95'][0]:.0%}, {rate['ci95'][1]:.0%}]" if rate else "-")
        lines.append(f"| {r['task']} | {' | '.join(cells)} | {r['chosen']} |")
    PAGE.write_text("\n".join(lines) + "\n")
    print(f"wrote {PAGE}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="*", default=[])
    parser.add_argument("--work", type=Path, default=ROOT / "outputs" / "task_cameras")
    parser.add_argument("--aggregate-only", action="store_true")
    args = parser.parse_args()
    RECORDS.mkdir(parents=True, exist_ok=True)
    for task in [] if args.aggregate_only else [check_task(t) for t in args.tasks]:
        path = RECORDS / f"{task}.json"
        if path.exists():
            continue
        try:
            record = measure(task, args.work)
        except subprocess.CalledProcessError as err:
            print(f"{task}: {err}", flush=True)
            continue
        path.write_text(json.dumps(record, indent=1) + "\n")
        print(f"{task}: {record['chosen']}", flush=True)
        aggregate()
    aggregate()


if __name__ == "__main__":
    sys.exit(main())
