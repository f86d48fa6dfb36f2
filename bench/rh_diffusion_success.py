"""Task success after the same wall-clock training budget: rh_diffusion against LeRobot's `diffusion`.

Both policies train on the same recorded FetchPush expert demos through `lerobot train` (the fast data path for
both, so the comparison is the policy, not the data loader), each for as many steps as fit in `--budget` seconds
(calibrated on a short run), then are evaluated by `lerobot eval` on the same 50 seeds. Success rates are reported
with Wilson intervals and compared with the harness (paired by seed: McNemar exact).

    python bench/rh_diffusion_success.py [--budget 150] [--episodes 100] [--eval-episodes 50] [--write-results]
        [--json PATH]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DIFFUSION_SMALL, evaluate, train, write_results_block  # the bench folder (not a package)

POLICIES = {"rh_diffusion": ["policy=rh_diffusion"], "diffusion down_dims=[64,128,256]": DIFFUSION_SMALL}
ENV = ["env=fetch", "env.task=FetchPush-v4"]


def _step_seconds(log: str) -> float:
    """Seconds per training step from the last logged `updt_s` + `data_s` (LeRobot's MetricsTracker)."""
    import re

    upd = re.findall(r"updt_s:([0-9.]+)", log)
    data = re.findall(r"data_s:([0-9.]+)", log)
    if not upd:
        raise RuntimeError("no training log line with updt_s found")
    return float(upd[-1]) + float(data[-1])


def main() -> None:
    """Calibrate, train both policies for the same wall-clock budget, evaluate, compare."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--budget", type=float, default=150.0, help="training seconds per policy (after start-up)"
    )
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--write-results", action="store_true")
    ap.add_argument("--json", help="also write the results to this JSON file (for bench/run_all.py)")
    args = ap.parse_args()

    from lerobot_embodied_eval.intervals import proportion_ci
    from lerobot_embodied_eval.two_arm import PairedCounts, mcnemar_exact
    from lerobot_env_embodied import FetchEnv, do_nothing_floor

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    work = Path(tempfile.mkdtemp(prefix="bench_rh_success_"))
    root, _ = record_demos(RecordDemosConfig(env=FetchEnv(task="FetchPush-v4"), episodes=args.episodes,
                                             repo_id="local/bench_push", root=str(work / "push"), seed=0))  # fmt: skip
    rows = {}
    for name, flags in POLICIES.items():
        # Calibrate: LeRobot's own per-step timing (update + data) averaged over steps 41..80 of a short run.
        run = train(
            flags, root, "local/bench_push", work / f"{name}_c", 80, threads=args.threads, log_freq=40
        )
        step_s = _step_seconds(run.log)
        steps = max(int(args.budget / step_s), 1)
        out = work / f"{name}_train"
        train(flags, root, "local/bench_push", out, steps, threads=args.threads)
        successes = evaluate(out / "checkpoints" / "last" / "pretrained_model", ENV, work / f"{name}_eval",
                             args.eval_episodes, threads=args.threads)  # fmt: skip
        rows[name] = (steps, step_s, successes)
        ci = proportion_ci(sum(successes), len(successes))
        print(f"{name}: {steps} steps ({step_s * 1000:.0f} ms/step), success {sum(successes)}/{len(successes)} "
              f"[{ci.low:.2f}, {ci.high:.2f}]", flush=True)  # fmt: skip
    # The do-nothing floor of the evaluation seeds (FetchPush seeds whose block starts in the goal) and the
    # successes beyond it, so 5/50 can be told from a policy that never moves.
    floor = do_nothing_floor(FetchEnv(task="FetchPush-v4"), range(1000, 1000 + args.eval_episodes))
    n_floor = sum(floor)
    beyond = {name: sum(1 for s, z in zip(sc, floor) if s and not z) for name, (_, _, sc) in rows.items()}
    print(f"do-nothing floor {n_floor}/{len(floor)} of the evaluation seeds; beyond it: "
          + ", ".join(f"{name} {k}/{len(floor) - n_floor}" for name, k in beyond.items()))  # fmt: skip
    a, b = rows.values()
    pc = PairedCounts.from_outcomes(a[2], b[2])
    p = f"{mcnemar_exact(pc).pvalue:.3g}"
    print(f"paired by seed: McNemar exact p = {p}")
    if args.json:
        doc = {"budget_s": args.budget, "episodes": args.episodes, "eval_episodes": args.eval_episodes,
               "threads": args.threads, "mcnemar_p": mcnemar_exact(pc).pvalue, "floor": n_floor,
               "policies": {name: {"steps": st, "step_s": ss, "successes": sum(sc), "trials": len(sc),
                                   "beyond_floor": beyond[name]}
                            for name, (st, ss, sc) in rows.items()}}  # fmt: skip
        Path(args.json).write_text(json.dumps(doc, indent=2))
    if args.write_results:
        lines = [
            "## rh_diffusion vs diffusion: FetchPush success at the same wall-clock budget\n",
            f"Command: `python bench/rh_diffusion_success.py --budget {args.budget:.0f} --episodes {args.episodes} "
            f"--eval-episodes {args.eval_episodes} --threads {args.threads} --write-results` "
            f"({os.cpu_count()} visible cores, {args.threads} torch threads, 1-min load {os.getloadavg()[0]:.1f} at "
            f"the end, {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC). Both trained with `lerobot train` "
            f"(fast data path), batch 64, {args.budget:.0f} s of training each (steps = budget / the per-step update + data time that LeRobot's tracker logs in an 80-step calibration run), "
            f"evaluated with `lerobot eval` on seeds 1000..{999 + args.eval_episodes}.\n",
            "| policy | steps | ms/step | success | 95% Wilson | do-nothing floor | beyond the floor |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, (steps, step_s, succ) in rows.items():
            ci = proportion_ci(sum(succ), len(succ))
            lines.append(f"| {name} | {steps} | {step_s * 1000:.0f} | {sum(succ)}/{len(succ)} | "
                         f"[{ci.low:.2f}, {ci.high:.2f}] | {n_floor}/{len(succ)} | "
                         f"{beyond[name]}/{len(succ) - n_floor} |")  # fmt: skip
        lines.append(f"\nPaired by seed, McNemar exact p = {p}.\n")
        command = "python bench/rh_diffusion_success.py --write-results"
        write_results_block("rh_diffusion_success", command, "\n".join(lines))


if __name__ == "__main__":
    main()
