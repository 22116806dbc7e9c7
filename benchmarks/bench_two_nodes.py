"""Two machines for real, on one (issue #34): two network namespaces joined by a veth pair, each with its own
address, one `torchrun --nnodes 2 --rdzv-backend c10d` in each, against 1 node x 2 ranks (`--nproc 2`) and
one process, on the same door flags; and a node lost mid-run. Needs root (`ip netns`); the namespaces are
made and removed by the script, and only their own addresses are ever contacted.

    .venv/bin/python benchmarks/bench_two_nodes.py --generations 3               # equivalence and timing
    .venv/bin/python benchmarks/bench_two_nodes.py --generations 3 --lose-node   # and the node-loss case

Equivalence: 2 nodes x 1 rank must give bitwise the rows (wall time aside) and weights of 1 node x 2 ranks; one
process gives the same child up to float rounding (data-parallel gradient sums), as tests/test_distributed.py
checks on one host. Node loss: node B's torchrun and its rank are killed (SIGKILL, as a lost machine) once
node A has a checkpoint; node A must stop with one line naming node B, and `--resume true` on both nodes must
end with the uninterrupted run's rows and weights. Writes outputs/bench/two_nodes.{json,md}.
"""

import argparse
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "outputs" / "bench"
SUBNET = "10.77.0"
PORT = 29400
# the door at 0.05, tiny: dense reward so that PPO, the classifier and distillation all act (tests/test_distributed.py's)
# fmt: off
FLAGS = [
    "--door-offset", "0.05", "--reward", "dense", "--horizon", "30", "--epg.population", "4", "--epg.elites", "2",
    "--epg.episodes_per_individual", "2", "--epg.sigma0", "0.01", "--eval_episodes", "3", "--workers", "0",
    "--epg.crossover.dagger_iterations", "2", "--epg.crossover.distill_steps", "20",
    "--epg.crossover.classifier_steps", "20", "--epg.ppo.epochs", "2", "--epg.ppo.value_epochs", "2",
    "--epg.child", "distill", "--test_episodes", "3", "--epg.fitness_actions", "sample",
    "--epg.optimal_mutation", "true", "--policy.path", str(ROOT / "policies" / "door_bc"),
    "--dataset.root", str(ROOT / "datasets" / "door_demo"), "--train_threads", "1",
]
# fmt: on
# --train_threads 1: a rank's threads default to its node's cores over its local ranks, 2 per rank in a namespace
# against 1 beside another rank on one host; the same threads per rank give the same float sums, bitwise


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


@contextmanager
def two_namespaces(tag: str):
    """Namespaces epgA<tag> (SUBNET.1) and epgB<tag> (SUBNET.2) joined by a veth pair; removed on exit."""
    nodes = [(f"epgA{tag}", f"va{tag}", f"{SUBNET}.1"), (f"epgB{tag}", f"vb{tag}", f"{SUBNET}.2")]
    try:
        for ns, _, _ in nodes:
            ip("netns", "add", ns)
        ip("link", "add", nodes[0][1], "type", "veth", "peer", "name", nodes[1][1])
        for ns, iface, address in nodes:
            ip("link", "set", iface, "netns", ns)
            ip("-n", ns, "addr", "add", f"{address}/24", "dev", iface)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", iface, "up")
        yield nodes
    finally:
        for ns, _, _ in nodes:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)  # takes its end of the veth pair along


def node_command(node: tuple[str, str, str], host: str, run_id: str, flags: list[str]) -> list[str]:
    """One node's torchrun, in its namespace. `is_host` and `--local-addr`: both namespaces share one hostname,
    so torchrun cannot tell which node hosts the rendezvous store, nor which address is whose; GLOO_SOCKET_IFNAME:
    gloo would otherwise advertise the address the hostname resolves to (127.0.x.1)."""
    ns, iface, address = node
    rendezvous = ["--nnodes", "2", "--nproc-per-node", "1", "--rdzv-backend", "c10d", "--rdzv-id", run_id]
    rendezvous += ["--rdzv-endpoint", f"{host}:{PORT}", "--local-addr", address]
    if address == host:
        rendezvous += ["--rdzv-conf", "is_host=1"]
    python = [sys.executable, "-m", "torch.distributed.run", *rendezvous, "-m", "epg_lerobot.cli.adapt", *flags]
    return ["ip", "netns", "exec", ns, "env", f"GLOO_SOCKET_IFNAME={iface}", *python]


def start_nodes(nodes, run_id: str, flags: list[str], out: Path, logs: Path) -> list[subprocess.Popen]:
    """Both nodes' torchruns, each in its own session (so a node can be killed whole); rank 0 writes `out`."""
    host = nodes[0][2]
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1", "CI": "true"}
    processes = []
    for node in nodes:
        log = (logs / f"{node[0]}.log").open("w")
        command = node_command(node, host, run_id, [*flags, "--output_dir", str(out)])
        processes.append(subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=ROOT, start_new_session=True))
    return processes


def run_nodes(nodes, run_id: str, flags: list[str], out: Path, logs: Path) -> float:
    start = time.perf_counter()
    processes = start_nodes(nodes, run_id, flags, out, logs)
    codes = [p.wait(timeout=900) for p in processes]
    if any(codes):
        raise SystemExit(f"the two-node run {run_id} failed (exit codes {codes}); see {logs}")
    return time.perf_counter() - start


def run_one_host(flags: list[str], out: Path) -> float:
    start = time.perf_counter()
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1", "CI": "true"}
    subprocess.run([sys.executable, "-m", "epg_lerobot.cli.adapt", *flags, "--output_dir", str(out)], check=True, env=env, cwd=ROOT)
    return time.perf_counter() - start


def rows(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def without_time(out: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows(out)]


def weights(out: Path) -> str:
    return hashlib.sha256((out / "pretrained_model" / "model.safetensors").read_bytes()).hexdigest()


def seconds_per_generation(out: Path) -> float:
    """From the rows' wall times: the generations' own time, their validation included (set-up and test left out)."""
    times = [r["wall_time"] for r in rows(out)]
    return (times[-1] - times[0]) / (len(times) - 1)


def max_difference(a: Path, b: Path) -> float:
    from epg_lerobot.policies.loading import load_policy

    return float((load_policy(a).policy.get_flat_params() - load_policy(b).policy.get_flat_params()).abs().max())


def lose_a_node(nodes, flags: list[str], work: Path, generations: int) -> dict:
    """Kill node B's torchrun and rank once node A has a checkpoint; then --resume true on both nodes."""
    out, logs = work / "lost", work / "logs_lost"
    logs.mkdir()
    run_flags = [*flags, "--generations", str(generations)]
    processes = start_nodes(nodes, "lost", run_flags, out, logs)
    deadline = time.time() + 600
    while not (out / "checkpoint" / "state.json").exists():
        if time.time() > deadline or any(p.poll() is not None for p in processes):
            raise SystemExit(f"the run ended or stalled before its first checkpoint; see {logs}")
        time.sleep(0.05)
    lost = subprocess.run(["ip", "netns", "pids", nodes[1][0]], capture_output=True, text=True, check=True).stdout.split()
    for pid in lost:  # every process of node B at once, as when its machine goes: torchrun, its rank, their children
        os.kill(int(pid), signal.SIGKILL)
    killed = time.perf_counter()
    code = processes[0].wait(timeout=600)
    survivor_seconds = time.perf_counter() - killed
    processes[1].wait()
    log = (logs / f"{nodes[0][0]}.log").read_text().splitlines()
    error = next((line for line in reversed(log) if line.startswith("error:")), None)
    stopped_after = json.loads((out / "checkpoint" / "state.json").read_text())["generation"]
    resume_seconds = run_nodes(nodes, "resumed", [*run_flags, "--resume", "true"], out, logs)
    return {
        "survivor_exit_code": code,
        "survivor_stopped_after_s": survivor_seconds,
        "survivor_error": error,
        "checkpoint_generation": stopped_after,
        "resume_s": resume_seconds,
        "out": out,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--generations", type=int, default=3)
    parser.add_argument("--lose-node", action="store_true", help="also lose node B mid-run and resume on both nodes")
    parser.add_argument("--work", type=Path, default=OUT / "two_nodes", help="run folders (replaced)")
    parser.add_argument("--report", type=Path, default=OUT, help="where two_nodes.{json,md} go")
    args = parser.parse_args()
    if os.geteuid() != 0:
        raise SystemExit("error: the namespaces need root (ip netns add)")
    import shutil

    shutil.rmtree(args.work, ignore_errors=True)
    (args.work / "logs").mkdir(parents=True)
    flags = [*FLAGS, "--generations", str(args.generations)]
    result: dict = {"generations": args.generations, "flags": FLAGS}
    with two_namespaces(str(os.getpid() % 10_000)) as nodes:
        result["two_nodes_s"] = run_nodes(nodes, "equal", flags, args.work / "two_nodes", args.work / "logs")
        result["one_host_two_ranks_s"] = run_one_host([*flags, "--nproc", "2"], args.work / "one_host")
        result["one_process_s"] = run_one_host(flags, args.work / "one_process")
        two, host, single = (args.work / name for name in ("two_nodes", "one_host", "one_process"))
        result["rows_equal_to_one_host"] = without_time(two) == without_time(host)
        result["weights_equal_to_one_host"] = weights(two) == weights(host)
        result["max_difference_to_one_process"] = max_difference(two, single)
        result["s_per_generation"] = {
            name: seconds_per_generation(p) for name, p in (("two_nodes", two), ("one_host", host), ("one_process", single))
        }
        if args.lose_node:
            lost = lose_a_node(nodes, FLAGS, args.work, 2 * args.generations)
            whole = args.work / "whole"
            run_one_host([*FLAGS, "--generations", str(2 * args.generations), "--nproc", "2"], whole)
            lost["rows_equal_to_uninterrupted"] = without_time(lost["out"]) == without_time(whole)
            lost["weights_equal_to_uninterrupted"] = weights(lost["out"]) == weights(whole)
            lost["out"] = str(lost["out"])
            result["lost_node"] = lost
    args.report.mkdir(parents=True, exist_ok=True)
    (args.report / "two_nodes.json").write_text(json.dumps(result, indent=2))
    per = result["s_per_generation"]
    lines = [
        f"`bench_two_nodes.py --generations {args.generations}{' --lose-node' if args.lose_node else ''}`, {os.cpu_count()} CPUs",
        "",
        "| setup | s / generation (validation included) | whole run s |",
        "| --- | ---: | ---: |",
        f"| 2 nodes x 1 rank (two namespaces, veth) | {per['two_nodes']:.2f} | {result['two_nodes_s']:.1f} |",
        f"| 1 node x 2 ranks (`--nproc 2`) | {per['one_host']:.2f} | {result['one_host_two_ranks_s']:.1f} |",
        f"| 1 process | {per['one_process']:.2f} | {result['one_process_s']:.1f} |",
        "",
        f"2 nodes vs 1 node x 2 ranks: rows equal {result['rows_equal_to_one_host']}, weights equal {result['weights_equal_to_one_host']}; "
        f"ratio {per['two_nodes'] / per['one_host']:.2f}; largest parameter difference to one process "
        f"{result['max_difference_to_one_process']:.2e}",
    ]
    if "lost_node" in result:
        lost = result["lost_node"]
        lines += [
            "",
            f"node B lost after generation {lost['checkpoint_generation'] - 1}: node A exited {lost['survivor_exit_code']} "
            f"after {lost['survivor_stopped_after_s']:.1f} s with `{lost['survivor_error']}`; `--resume true` on both: rows equal "
            f"{lost['rows_equal_to_uninterrupted']}, weights equal {lost['weights_equal_to_uninterrupted']} to the uninterrupted run",
        ]
    (args.report / "two_nodes.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
