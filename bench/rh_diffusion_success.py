"""Task success after the same wall-clock training budget: rh_diffusion against LeRobot's `diffusion`.

Both policies train on the same recorded FetchPush expert demos through `lerobot train` (the fast data path for
both, so the comparison is the policy, not the data loader), each for as many steps as fit in `--budget` seconds
(calibrated on a short run), then are evaluated by `lerobot eval` on the same 50 seeds. Success rates are reported
with Wilson intervals and compared with the harness (paired by seed: McNemar exact).

    python bench/rh_diffusion_success.py [--budget 150] [--episodes 100] [--eval-episodes 50] [--write-results]
        [--json PATH]

`--steps` instead measures what fewer denoising steps cost: one rh_diffusion trained at its defaults (or
`--checkpoint`), evaluated at each sampler setting of `--samplers` on the same seeds, each against the first
setting (today's default, DDIM-10) paired by seed (McNemar exact, Newcombe's paired interval):

    python bench/rh_diffusion_success.py --steps [--checkpoint DIR] [--episodes 100] [--train-steps 5000]
        [--eval-episodes 100] [--samplers ddim:10,ddim:6,ddim:4,dpmsolver++:4] [--write-results] [--json PATH]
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


def _sampler_flags(spec: str) -> list[str]:
    """``"ddim:6"`` -> the ``lerobot eval`` overrides of that sampler and step count."""
    name, _, steps = spec.partition(":")
    if not steps.isdigit():
        raise ValueError(f"--samplers entries are SAMPLER:STEPS (e.g. ddim:6, dpmsolver++:4); got {spec!r}.")
    return [f"policy.sampler={name}", f"policy.num_inference_steps={steps}"]


def steps_sweep(args) -> None:
    """One checkpoint, several samplers / step counts, the same seeds; each paired against the first setting."""
    import time

    from lerobot_embodied_eval.intervals import proportion_ci
    from lerobot_embodied_eval.two_arm import PairedCounts, mcnemar_exact, paired_difference_ci
    from lerobot_env_embodied import FetchEnv, do_nothing_floor

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    work = Path(tempfile.mkdtemp(prefix="bench_rh_steps_"))
    ckpt = Path(args.checkpoint) if args.checkpoint else None
    if ckpt is None:
        root, _ = record_demos(RecordDemosConfig(env=FetchEnv(task="FetchPush-v4"), episodes=args.episodes,
                                                 repo_id="local/bench_push", root=str(work / "push"), seed=0))  # fmt: skip
        train(
            ["policy=rh_diffusion"],
            root,
            "local/bench_push",
            work / "train",
            args.train_steps,
            threads=args.threads,
        )
        ckpt = work / "train" / "checkpoints" / "last" / "pretrained_model"
    specs = args.samplers.split(",")
    rows = {}
    for spec in specs:
        t0 = time.time()
        rows[spec] = evaluate(ckpt, ENV + _sampler_flags(spec), work / f"eval_{spec.replace(':', '_')}",
                              args.eval_episodes, threads=args.threads)  # fmt: skip
        ci = proportion_ci(sum(rows[spec]), len(rows[spec]))
        print(f"{spec}: {sum(rows[spec])}/{len(rows[spec])} [{ci.low:.2f}, {ci.high:.2f}] "
              f"({time.time() - t0:.0f} s eval, load {os.getloadavg()[0]:.1f})", flush=True)  # fmt: skip
    floor = do_nothing_floor(FetchEnv(task="FetchPush-v4"), range(1000, 1000 + args.eval_episodes))
    base = specs[0]
    lines = [
        "## rh_diffusion: FetchPush success against the number of denoising steps\n",
        f"Command: `python bench/rh_diffusion_success.py --steps --episodes {args.episodes} --train-steps "
        f"{args.train_steps} --eval-episodes {args.eval_episodes} --samplers {args.samplers} --write-results` "
        f"({os.cpu_count()} visible cores, {args.threads} torch thread(s), 1-min load {os.getloadavg()[0]:.1f} at the "
        f"end, {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC). One rh_diffusion trained at its defaults "
        f"(`lerobot train`, {args.train_steps} steps, {args.episodes} scripted demos, seed 0"
        + (f"; checkpoint `{args.checkpoint}`" if args.checkpoint else "")
        + f"), evaluated by `lerobot eval` at each sampler setting on the same seeds 1000..{999 + args.eval_episodes}; "
        f"do-nothing floor {sum(floor)}/{len(floor)}. Paired against {base} by seed.\n",
        f"| sampler:steps | success | 95% Wilson | beyond the floor | minus {base} (95% paired) | McNemar p |",
        "|---|---|---|---|---|---|",
    ]
    doc = {"checkpoint": str(ckpt), "floor": sum(floor), "rows": {}}
    for spec, succ in rows.items():
        ci = proportion_ci(sum(succ), len(succ))
        beyond = sum(1 for s, z in zip(succ, floor, strict=True) if s and not z)
        pc = PairedCounts.from_outcomes(succ, rows[base])
        diff, p = paired_difference_ci(pc), mcnemar_exact(pc).pvalue
        lines.append(f"| {spec} | {sum(succ)}/{len(succ)} | [{ci.low:.2f}, {ci.high:.2f}] | "
                     f"{beyond}/{len(succ) - sum(floor)} | {diff.estimate:+.2f} [{diff.low:+.2f}, {diff.high:+.2f}] | "
                     f"{p:.3g} |")  # fmt: skip
        doc["rows"][spec] = {"successes": sum(succ), "trials": len(succ), "beyond_floor": beyond,
                             "diff": diff.to_dict(), "mcnemar_p": p, "per_seed": [int(x) for x in succ]}  # fmt: skip
    text = "\n".join(lines) + "\n"
    print("\n" + text)
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2))
    if args.write_results:
        write_results_block(
            "rh_diffusion_steps", "python bench/rh_diffusion_success.py --steps --write-results", text
        )


def main() -> None:
    """Calibrate, train both policies for the same wall-clock budget, evaluate, compare (or `--steps`)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--budget", type=float, default=150.0, help="training seconds per policy (after start-up)"
    )
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--write-results", action="store_true")
    ap.add_argument("--json", help="also write the results to this JSON file (for bench/run_all.py)")
    ap.add_argument("--steps", action="store_true", help="success against denoising steps (one checkpoint)")
    ap.add_argument(
        "--checkpoint", help="--steps: evaluate this pretrained_model folder instead of training one"
    )
    ap.add_argument("--train-steps", type=int, default=5000, help="--steps: training steps of the checkpoint")
    ap.add_argument(
        "--samplers", default="ddim:10,ddim:6,ddim:4,dpmsolver++:4", help="--steps: SAMPLER:STEPS list"
    )
    args = ap.parse_args()
    if args.steps:
        steps_sweep(args)
        return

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
