"""End-to-end training throughput: `lerobot train fast_data=true` against LeRobot's own `lerobot-train`.

Same policy (rh_diffusion defaults), same dataset (recorded state-only FetchPush demos, or with ``--pixels``
FetchReach demos with a 64 px camera stored as images), same batch size and thread count, in one run. Each path is run twice (S1 and S2 steps) as a fresh `lerobot train` process and the
samples/s is (S2 - S1) * batch / (t2 - t1), so process start-up, dataset loading and checkpoint writing cancel out.

    python bench/data.py [--episodes 50] [--batch 64] [--steps 20 120] [--threads 2] [--pixels] [--write-results]
        [--json PATH]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results_block  # the bench folder (not a package)

BIN = Path(sys.executable).parent


def _train(root: Path, out: Path, steps: int, batch: int, fast: bool, threads: int, repo_id: str) -> float:
    cmd = [
        str(BIN / "lerobot"), "train", "policy=rh_diffusion", "policy.device=cpu", f"dataset.repo_id={repo_id}",
        f"dataset.root={root}", f"steps={steps}", f"batch_size={batch}", "num_workers=0", "seed=0",
        f"save_freq={steps}", f"log_freq={max(steps, 1)}", f"output_dir={out}", f"fast_data={'true' if fast else 'false'}",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "HF_HUB_OFFLINE": "1"}
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
    return elapsed


def main() -> None:
    """Record a dataset, time both training paths, print the ratio (and optionally write the data block of bench/RESULTS.md)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--steps", type=int, nargs=2, default=[20, 120])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument(
        "--pixels", action="store_true", help="FetchReach-v4 with a 64 px camera (images) instead"
    )
    ap.add_argument("--write-results", action="store_true")
    ap.add_argument("--json", help="also write the measurements to this JSON file (for bench/run_all.py)")
    args = ap.parse_args()

    from lerobot_env_embodied import FetchEnv

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    work = Path(tempfile.mkdtemp(prefix="bench_data_"))
    if args.pixels:
        env = FetchEnv(
            task="FetchReach-v4", obs_type="pixels_agent_pos", observation_height=64, observation_width=64
        )
        repo_id, data = "local/bench_reach_px", "FetchReach-v4 expert episodes with a 64 px camera (images)"
    else:
        env, repo_id, data = FetchEnv(task="FetchPush-v4"), "local/bench_push", "FetchPush expert episodes"
    root, _ = record_demos(
        RecordDemosConfig(env=env, episodes=args.episodes, repo_id=repo_id, root=str(work / "demos"), seed=0)
    )
    s1, s2 = args.steps
    rows = {}
    for fast in (False, True):
        t1 = _train(root, work / f"o{fast}{s1}", s1, args.batch, fast, args.threads, repo_id)
        t2 = _train(root, work / f"o{fast}{s2}", s2, args.batch, fast, args.threads, repo_id)
        rows[fast] = ((s2 - s1) * args.batch / (t2 - t1), t1, t2)
        print(f"{'fast_data=true ' if fast else 'lerobot-train  '}: {rows[fast][0]:8.1f} samples/s "
              f"({s1} steps {t1:.1f} s, {s2} steps {t2:.1f} s)")  # fmt: skip
    ratio = rows[True][0] / rows[False][0]
    print(f"ratio fast / lerobot-train: {ratio:.1f}x")
    if args.json:
        paths = {False: "lerobot_train", True: "fast_data"}
        doc = {
            "episodes": args.episodes,
            "pixels": args.pixels,
            "batch": args.batch,
            "steps": [s1, s2],
            "threads": args.threads,
            "ratio": ratio,
            **{paths[k]: {"samples_per_s": v[0], "t1": v[1], "t2": v[2]} for k, v in rows.items()},
        }
        Path(args.json).write_text(json.dumps(doc, indent=2))
    if args.write_results:
        load = os.getloadavg()[0]
        text = (
            f"## data (end-to-end training throughput{', camera images' if args.pixels else ''})\n\n"
            f"Command: `python bench/data.py --episodes {args.episodes} --batch {args.batch} --steps {s1} {s2} "
            f"--threads {args.threads}{' --pixels' if args.pixels else ''} --write-results` "
            f"({platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} visible cores, {args.threads} torch threads, 1-min load {load:.1f} at the end, "
            f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC). rh_diffusion defaults, batch {args.batch}, "
            f"{args.episodes} {data}; samples/s = ({s2} - {s1}) x batch / (t{s2} - t{s1}) of two "
            f"fresh `lerobot train` processes per path.\n\n"
            f"| path | samples/s | t({s1} steps) | t({s2} steps) |\n|---|---|---|---|\n"
            f"| `lerobot train fast_data=false` (LeRobot's lerobot-train) | {rows[False][0]:.1f} | "
            f"{rows[False][1]:.1f} s | {rows[False][2]:.1f} s |\n"
            f"| `lerobot train fast_data=true` | {rows[True][0]:.1f} | {rows[True][1]:.1f} s | {rows[True][2]:.1f} s |\n"
            f"\nRatio: **{ratio:.1f}x** (target >= 5x).\n"
        )
        block = "data-pixels" if args.pixels else "data"
        path = write_results_block(block, "python bench/data.py --write-results", text)
        print(f"wrote the {block} block of {path}")


if __name__ == "__main__":
    main()
