"""Evaluation throughput on Ray: episodes/s with ``workers=1`` against ``workers=2``, and Ray's start-up cost.

    python bench/scale.py [--policy DIR] [--task FetchPush-v4] [--episodes 40] [--rounds 2] [--work DIR]
                          [--json PATH] [--write-results]
    python bench/scale.py --render A.json B.json --write-results    # the section from several runs' JSON

Each measurement is one ``lerobot eval backend=... policy.path=DIR env=fetch env.task=TASK eval.n_episodes=N``
process (what a user runs), reading its ``summary.json``: ``run_s`` (the episodes, from the first task handed out
to the last record written) and ``startup_s`` (for Ray: ``ray.init``, the actors' start and every worker loading
the policy; for serial: loading it in the process). Episodes/s = N / run_s. Per round the order is serial,
``workers=1``, ``workers=2``, so a drift in the machine's load hits each alike; the ratios are medians over rounds,
and every backend's records are checked equal seed by seed. Target: ``workers=2`` / ``workers=1`` >= 1.6 (two
simulator workers on a 2-core machine, the driver mostly waiting). The 1-min load average is recorded at each
measurement: the cores may be shared.

Without ``--policy`` it first makes the checkpoint the issue names: 100 expert demos of the task and
``lerobot train policy=rh_diffusion steps=2000`` (a few minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import BIN, subprocess_env, write_results_block  # the bench folder

BENCH = Path(__file__).resolve().parent
RESULTS = BENCH / "RESULTS.md"
SECTION = "scale"
TARGET = 1.6
#: The command the generated block names.
COMMAND = "python bench/scale.py --write-results (or --render A.json B.json --write-results)"
LERO = str(BIN / "lerobot")


def _run(cmd: list[str], log: Path) -> float:
    """Run ``cmd`` (one torch thread per process), its output into ``log``; wall-clock seconds. Raises on failure."""
    t0 = time.perf_counter()
    with open(log, "w") as f:
        code = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=subprocess_env(1)).returncode
    if code != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed with exit code {code}; see {log}")
    return time.perf_counter() - t0


def _spin(n: int) -> int:
    """CPU-bound plain Python: ``n`` multiply-adds."""
    x = 0
    for i in range(n):
        x += i * i
    return x


def host_parallelism(n: int = 20_000_000) -> float:
    """The host's parallel capacity now: throughput of 2 concurrent CPU-bound processes over 1 (2.0: two free
    cores; 1.0: one core's worth of CPU left by other work). A control beside the Ray ratio, not part of it."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")  # no imports to repeat: the processes start at once

    def timed(k: int) -> float:
        procs = [ctx.Process(target=_spin, args=(n,)) for _ in range(k)]
        t0 = time.perf_counter()
        for proc in procs:
            proc.start()
        for proc in procs:
            proc.join()
        return time.perf_counter() - t0

    one = timed(1)
    return 2 * one / timed(2)


def make_checkpoint(task: str, work: Path) -> str:
    """100 expert demos of ``task`` and 2000 steps of rh_diffusion on them; the checkpoint folder."""
    data, out = work / "demos", work / "train"
    if not (out / "checkpoints" / "last" / "pretrained_model").exists():
        _run([LERO, "record-demos", "env=fetch", f"env.task={task}", "episodes=100", "repo_id=local/scale",
              f"root={data}", "seed=0"], work / "record.log")  # fmt: skip
        _run([LERO, "train", "policy=rh_diffusion", "dataset.repo_id=local/scale", f"dataset.root={data}",
              "steps=2000", f"output_dir={out}"], work / "train.log")  # fmt: skip
    return str(out / "checkpoints" / "last" / "pretrained_model")


def measure(name: str, backend: list[str], policy: str, task: str, episodes: int, out: Path) -> dict:
    """One ``lerobot eval`` run on ``backend`` tokens; its summary plus process wall-clock and the load."""
    if out.exists():  # a previous run's folder: lerobot eval would resume it and run nothing
        if not (out / "eval_config.json").is_file():
            raise SystemExit(
                f"{out} exists but is not an earlier measurement (no eval_config.json): pass a new --work."
            )
        shutil.rmtree(out)
    load = os.getloadavg()[0]
    wall = _run([LERO, "eval", *backend, f"policy.path={policy}", "env=fetch", f"env.task={task}",
                 f"eval.n_episodes={episodes}", "seed=1000", f"output_dir={out}"], out.with_suffix(".log"))  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    records = {}
    for line in (out / "episodes.jsonl").read_text().splitlines():
        r = json.loads(line)
        records[r["seed"]] = r
    return {"name": name, "wall_s": wall, "load": load, "summary": summary, "records": records}


def run(args: argparse.Namespace) -> dict:
    """Every measurement, the ratios and the equality check (the JSON document)."""
    work = Path(args.work or tempfile.mkdtemp(prefix="bench_scale_"))
    work.mkdir(parents=True, exist_ok=True)
    policy = args.policy or make_checkpoint(args.task, work)
    sides = {"serial": ["backend=serial"], "workers=1": ["backend=ray", "workers=1"],
             "workers=2": ["backend=ray", "workers=2"]}  # fmt: skip
    runs: dict[str, list[dict]] = {k: [] for k in sides}
    control: list[float] = []  # host_parallelism() after each round
    for r in range(args.rounds):
        for name, tokens in sides.items():
            m = measure(
                name, tokens, policy, args.task, args.episodes, work / f"round{r}_{name.replace('=', '')}"
            )
            s = m["summary"]
            print(f"round {r} {name:<9}: {s['episodes_per_s']:.3f} episodes/s ({s['run_s']:.1f} s for "
                  f"{args.episodes}), start-up {s['startup_s']:.1f} s, process {m['wall_s']:.1f} s, "
                  f"1-min load {m['load']:.2f}", flush=True)  # fmt: skip
            runs[name].append(m)
        control.append(host_parallelism())
        print(f"round {r} control  : 2 CPU-bound processes ran {control[-1]:.2f}x one process's throughput "
              "(2.0 = two free cores)", flush=True)  # fmt: skip
    reference = runs["serial"][0]["records"]
    same = all(m["records"] == reference for ms in runs.values() for m in ms)

    def med(name: str, key: str) -> float:
        return statistics.median(m["summary"][key] for m in runs[name])

    speedups = [b["summary"]["episodes_per_s"] / a["summary"]["episodes_per_s"]
                for a, b in zip(runs["workers=1"], runs["workers=2"])]  # fmt: skip
    from lerobot_embodied.rollouts.ray_backend import WORKER_NICENESS

    doc = {
        "worker_niceness": WORKER_NICENESS,  # of the local Ray's workers (Ray's own default: 15)
        "policy": policy,
        "task": args.task,
        "episodes": args.episodes,
        "rounds": args.rounds,
        "success": f"{runs['serial'][0]['summary']['n_success']}/{args.episodes}",
        "same_records": same,
        "episodes_per_s": {k: med(k, "episodes_per_s") for k in sides},
        "startup_s": {k: med(k, "startup_s") for k in sides},
        "process_s": {k: statistics.median(m["wall_s"] for m in runs[k]) for k in sides},
        "loads": {k: [round(m["load"], 2) for m in runs[k]] for k in sides},
        "speedup_2_over_1": statistics.median(speedups),
        "speedups": speedups,
        "ray1_over_serial": med("workers=1", "episodes_per_s") / med("serial", "episodes_per_s"),
        "host_parallelism": control,
    }
    eps = doc["episodes_per_s"]
    doc["rows"] = [  # run_all's generic table: ratio = ours / reference, > 1 better
        {"measure": f"{args.task} eval episodes/s, Ray workers=2 vs workers=1 (target >= {TARGET})",
         "ours": round(eps["workers=2"], 3), "reference": round(eps["workers=1"], 3),
         "ratio": doc["speedup_2_over_1"], "note": f"one CPU per worker; start-up {doc['startup_s']['workers=2']:.1f} s"},
        {"measure": f"{args.task} eval episodes/s, Ray workers=1 vs serial (Ray's per-episode overhead)",
         "ours": round(eps["workers=1"], 3), "reference": round(eps["serial"], 3),
         "ratio": doc["ray1_over_serial"], "note": f"serial start-up {doc['startup_s']['serial']:.1f} s"},
    ]  # fmt: skip
    return doc


def _run_text(doc: dict) -> list[str]:
    """One run's paragraph, table and ratios (``doc``: a ``--json`` document)."""
    eps, st, ps = doc["episodes_per_s"], doc["startup_s"], doc["process_s"]
    verdict = "meets" if doc["speedup_2_over_1"] >= TARGET else "misses"
    per = "; ".join(f"{k} {', '.join(f'{x:.2f}' for x in v)}" for k, v in doc["loads"].items())
    lines = [
        f"Command: `{doc['command']}`; {doc['date']}; {doc.get('cpus', os.cpu_count())} visible cores (shared with "
        f"other work), one torch thread per process; 1-min load {doc['load'][0]:.2f} at the start and "
        f"{doc['load'][1]:.2f} at the end (per measurement: {per}). {doc['episodes']} {doc['task']} episodes "
        f"(seeds 1000..{999 + doc['episodes']}) per measurement, {doc['rounds']} round(s); success "
        f"{doc['success']}; Ray workers at niceness {doc.get('worker_niceness', 'unrecorded')}; per-episode records "
        f"{'identical seed by seed in every run' if doc['same_records'] else 'NOT identical (a bug)'}.",
        "",
        "| backend | episodes/s | start-up s | process s |",
        "|---|---|---|---|",
    ]
    lines += [f"| {k} | {eps[k]:.3f} | {st[k]:.1f} | {ps[k]:.1f} |" for k in eps]
    lines += [
        "",
        f"workers=2 over workers=1: **{doc['speedup_2_over_1']:.2f}x** (per round: "
        f"{', '.join(f'{x:.2f}' for x in doc['speedups'])}); {verdict} the {TARGET}x target. workers=1 over serial: "
        f"{doc['ray1_over_serial']:.2f}x (the episode loop is the same: below 1 is Ray's cost per episode, or load that hit one measurement more than the other). Ray "
        f"start-up with 2 workers: {st['workers=2']:.1f} s against {st['serial']:.1f} s to load the policy serially."
        + (f" Control, after each round: 2 CPU-bound plain-Python processes ran "
           f"{', '.join(f'{x:.2f}' for x in doc['host_parallelism'])}x one process's throughput (2.0 = two free "
           "cores)." if doc.get("host_parallelism") else " (No control of the host's parallel capacity in this run.)"),
        "",
    ]  # fmt: skip
    return lines


def render(docs: list[dict]) -> str:
    """The RESULTS.md section: every run in ``docs`` (``--json`` documents), oldest first."""
    lines = [
        "## Scaling out: evaluation episodes/s on Ray workers",
        "",
        "Each cell is the median over rounds of one `lerobot eval backend=...` process (rounds run serial, "
        "workers=1, workers=2 in turn) on a 2000-step rh_diffusion. Episodes/s: the episodes alone; start-up: "
        "ray.init, the actors and every worker loading the policy (serial: loading it in the process); process: the "
        "whole command, imports included. A run's ratio is the median of its rounds' ratios; the per-round ratios "
        "and the 1-min load at each measurement say how much other work on the shared cores moved it.",
        "",
    ]
    for doc in docs:
        lines += _run_text(doc)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print the ratios; ``--json`` / ``--write-results`` as asked. Exit 1 on unequal records."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", help="a pretrained_model folder (default: record demos and train one)")
    p.add_argument("--task", default="FetchPush-v4")
    p.add_argument("--episodes", type=int, default=40, help="episodes per measurement")
    p.add_argument("--rounds", type=int, default=2, help="rounds of serial, workers=1, workers=2")
    p.add_argument("--work", help="working folder (default: a new temporary one)")
    p.add_argument("--json", help="also write the measurements to this JSON file (for bench/run_all.py)")
    p.add_argument("--write-results", action="store_true", help=f"write the {SECTION} section of {RESULTS}")
    p.add_argument("--render", nargs="+", metavar="JSON",
                   help="run nothing: rebuild the section from these --json files (with --write-results)")  # fmt: skip
    args = p.parse_args(argv)
    if args.render:
        docs = [json.loads(Path(f).read_text()) for f in args.render]
        same = all(d["same_records"] for d in docs)
    else:
        load0 = os.getloadavg()[0]
        doc = run(args)
        load1 = os.getloadavg()[0]
        eps, st = doc["episodes_per_s"], doc["startup_s"]
        print(f"episodes/s: serial {eps['serial']:.3f}, workers=1 {eps['workers=1']:.3f}, workers=2 "
              f"{eps['workers=2']:.3f}; workers=2 / workers=1 = {doc['speedup_2_over_1']:.2f}x (target {TARGET}); "
              f"start-up s: serial {st['serial']:.1f}, workers=1 {st['workers=1']:.1f}, workers=2 "
              f"{st['workers=2']:.1f}; records identical: {doc['same_records']}; 1-min load {load0:.2f} -> "
              f"{load1:.2f}")  # fmt: skip
        command = "python bench/scale.py " + " ".join(argv if argv is not None else sys.argv[1:])
        doc.update(command=command.strip(), date=dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
                   load=[load0, load1], cpus=os.cpu_count())  # fmt: skip
        if args.json:
            Path(args.json).write_text(json.dumps(doc, indent=1))
        docs, same = [doc], doc["same_records"]
    if args.write_results:
        write_results_block(SECTION, COMMAND, render(docs), path=RESULTS)
        print(f"wrote the {SECTION} section of {RESULTS}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
