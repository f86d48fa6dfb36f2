"""DAgger vs behaviour cloning: success (95% Wilson interval) against expert labels spent, same task and expert.

    python bench/dagger.py [--task FetchPush-v4] [--rounds 2] [--demo-episodes 10] [--episodes-per-round 10]
        [--steps 200] [--eval-episodes 20] [--out DIR] [--write-results]
    python bench/dagger.py --task stick-push-v3 ...   # Meta-World from state, Meta-World's scripted expert

DAgger: ``lerobot_embodied.dagger.loop.run_dagger`` (round 0 = ``demo_episodes`` expert demos + BC, then ``rounds``
mixture rounds of ``episodes_per_round``, each retrained from scratch on the whole aggregate (``--warm-start``:
fine-tuned from round i-1's learner instead), ``steps`` training steps per round, beta from ``--beta``).
BC: the same learner trained from scratch on expert demonstrations only, one run per DAgger label budget
(``demo_episodes + k * episodes_per_round`` episodes) with the training steps DAgger's round-k learner had
(``steps``; ``(k + 1) * steps`` with ``--warm-start``); it is ``run_dagger`` with ``rounds=0``, so recording, training and
evaluation (same seeds) are identical code. Every run uses the same tiny rh_diffusion learner.

``--write-results`` replaces (or adds) the run's generated block ``dagger/<task>`` of ``bench/RESULTS.md``
(``_common.write_results_block``). The multi-seed comparison (``--seeds 0 1 2 ...``: mean curves, bootstrap bands,
tests across seeds, perturbed evaluation) is a study: ``studies/dagger_seeds.py``.
imitation's DAgger cannot be installed beside lerobot; ``studies/dagger_imitation.py`` measures it in its own venv.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _learner(args):
    if args.learner == "act":
        # LeRobot's own ACT as a small deterministic (use_vae=False) state-based regressor: the classic DAgger
        # learner. No image features, so no vision backbone is built (nothing is downloaded).
        from lerobot.policies.act.configuration_act import ACTConfig

        return ACTConfig(
            chunk_size=args.horizon,
            n_action_steps=args.n_action_steps,
            use_vae=False,
            dim_model=args.act_dim,
            n_heads=4,
            dim_feedforward=4 * args.act_dim,
            n_encoder_layers=2,
            n_decoder_layers=1,
            dropout=0.0,
            optimizer_lr=args.lr,
            device="cpu",
            push_to_hub=False,
        )
    if args.learner == "mlp":
        # The suite's mlp baseline with its defaults (3x256, per-step, To 1): the classic DAgger learner.
        from lerobot_policy_mlp import MlpConfig

        return MlpConfig(device="cpu", push_to_hub=False)
    from lerobot_policy_rh_diffusion import RhDiffusionConfig

    return RhDiffusionConfig(
        horizon=args.horizon,
        n_action_steps=args.n_action_steps,
        n_obs_steps=args.n_obs_steps,
        scheduler_warmup_steps=20,
        num_inference_steps=10,
        device="cpu",
        push_to_hub=False,
    )


def _env(args):
    """The bench's env config: a Fetch task (``FetchPush-v4``) or a Meta-World one (``push-v3``, from state,
    through LeRobot's MetaworldEnv with Meta-World's scripted expert as the oracle)."""
    from lerobot_env_embodied import EmbodiedMetaworldEnv, FetchEnv
    from lerobot_env_embodied.metaworld import metaworld_tasks

    if args.task.removeprefix("metaworld-") in metaworld_tasks():
        if args.expert != "scripted":
            raise SystemExit(
                f"--expert {args.expert}: Meta-World tasks have one expert, pass --expert scripted."
            )
        return EmbodiedMetaworldEnv(task=args.task)
    return FetchEnv(task=args.task, expert=args.expert)


def _config(args, out: Path, *, rounds: int = 0, demo_episodes: int | None = None, steps: int | None = None):
    """The DaggerRunConfig of one run of this bench (``rounds=0``: BC on ``demo_episodes`` demonstrations)."""
    from lerobot_policy_dagger import DaggerConfig

    from lerobot_embodied.dagger.config import DaggerRunConfig

    return DaggerRunConfig(
        env=_env(args),
        policy=DaggerConfig(learner=_learner(args), device="cpu"),
        rounds=rounds,
        demo_episodes=demo_episodes,
        episodes_per_round=args.episodes_per_round,
        beta=args.beta,
        steps_per_round=steps or args.steps,
        batch_size=args.batch_size,
        eval_episodes=args.eval_episodes,
        n_envs=args.n_envs,
        out=str(out),
        repo_id=f"local/{out.name}",
        seed=args.seed,
        warm_start=args.warm_start,
        mixing=getattr(args, "mixing", "per_step"),
        labels=getattr(args, "labels", "window"),
        warm_start_stats=getattr(args, "warm_start_stats", "refit"),
        resume=True,
    )


def _run(
    args, out: Path, *, rounds: int, demo_episodes: int, steps: int, on_round=None
) -> tuple[list[dict], float]:
    from lerobot_embodied.dagger.loop import run_dagger

    cfg = _config(args, out, rounds=rounds, demo_episodes=demo_episodes, steps=steps)
    t = time.perf_counter()

    def report(r: dict) -> None:
        if on_round is not None:
            on_round(cfg, r)
        print(_fmt(out.name, r), flush=True)

    records = run_dagger(cfg, on_round=report)
    return records, time.perf_counter() - t


def _fmt(name: str, r: dict) -> str:
    return (
        f"{name} round {r['round']}: beta={r['beta']:.2f} labels={r['expert_labels_total']} "
        f"success={r['success_rate']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}] "
        f"train {r['seconds']['train']:.0f}s collect {r['seconds']['collect']:.0f}s eval {r['seconds']['eval']:.0f}s"
    )


def _labels_to_reach(records: list[dict], target: float) -> int | None:
    for r in records:
        if r["success_rate"] >= target:
            return r["expert_labels_total"]
    return None


def parser(description: str | None = None) -> argparse.ArgumentParser:
    """The options of this script, shared with the multi-seed study (``studies/dagger_seeds.py``)."""
    ap = argparse.ArgumentParser(
        description=description or __doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--task",
        default="FetchPush-v4",
        help="a Fetch task (FetchPush-v4) or a Meta-World one (push-v3, from state)",
    )
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--demo-episodes", type=int, default=10)
    ap.add_argument("--episodes-per-round", type=int, default=10)
    ap.add_argument("--beta", default="exp:0.5")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--eval-episodes", type=int, default=20)
    ap.add_argument("--n-envs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--warm-start",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="DAgger fine-tunes round i-1's learner (default: retrains from scratch on the aggregate each round)",
    )
    ap.add_argument("--learner", default="rh_diffusion", choices=["rh_diffusion", "mlp", "act"])
    ap.add_argument("--expert", default="scripted", help="the env's expert: scripted or recovering")
    ap.add_argument("--act-dim", type=int, default=128, help="act learner: transformer width")
    ap.add_argument("--lr", type=float, default=3e-4, help="act learner: AdamW learning rate")
    ap.add_argument("--horizon", type=int, default=16, help="learner's prediction horizon H")
    ap.add_argument("--n-action-steps", type=int, default=8, help="learner's executed steps per chunk Ta")
    ap.add_argument("--n-obs-steps", type=int, default=2, help="learner's observation history To")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default="outputs/bench_dagger")
    ap.add_argument("--write-results", action="store_true")
    ap.add_argument("--from-summary", help="re-render a finished run's summary.json (no training)")
    ap.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        help="training seeds: more than one runs the multi-seed comparison (mean curves, bootstrap bands, "
        "tests across seeds, perturbed evaluation); see run_seeds()",
    )
    ap.add_argument(
        "--bc-episodes",
        type=int,
        nargs="+",
        help="multi-seed: BC's demo budgets in episodes (default: DAgger's budget after every round)",
    )
    ap.add_argument("--mixing", default="per_step", choices=["per_step", "per_chunk"])
    ap.add_argument(
        "--labels",
        default="window",
        choices=["window", "expert_plan"],
        help="chunk targets: LeRobot's action window, or the expert's H-step plan (H queries per label)",
    )
    ap.add_argument("--warm-start-stats", default="refit", choices=["refit", "fixed"])
    ap.add_argument(
        "--skip-bc", action="store_true", help="multi-seed: DAgger runs only (ablations of DAgger)"
    )
    ap.add_argument("--jobs", type=int, default=2, help="multi-seed: runs in parallel (one process each)")
    ap.add_argument("--action-noise", type=float, default=0.3, help="perturbed evaluation: action noise std")
    ap.add_argument("--shove", type=float, default=0.05, help="perturbed evaluation: block shove (m)")
    ap.add_argument("--shove-step", type=int, default=10, help="perturbed evaluation: the step of the shove")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.seeds and len(args.seeds) > 1:
        raise SystemExit(
            "several --seeds are the multi-seed study: python studies/dagger_seeds.py --seeds ..."
        )
    if args.from_summary:
        summary = json.loads(Path(args.from_summary).read_text())
        if "rows" in summary:  # a multi-seed run
            raise SystemExit("a multi-seed summary: python studies/dagger_seeds.py --from-summary ...")
        vars(args).update(
            {k: v for k, v in summary["args"].items() if k not in ("from_summary", "write_results")}
        )
        args.warm_start = summary["args"].get(
            "warm_start", True
        )  # summaries from before --warm-start warm-started
        cmd = summary.get("command") or _command(argv)
        section = _section(args, summary["dagger"], summary["bc"], summary["seconds"]["dagger"],
                           summary["seconds"]["bc"], summary["seconds"].get("total", 0.0),
                           str(Path(args.from_summary).parent / "dagger_vs_bc.png"), cmd,
                           summary.get("load", float("nan")), summary.get("when", ""))  # fmt: skip
        print(section)
        if args.write_results:
            _write_results(section, f"dagger/{args.task}")
        return 0

    check_seed_ranges(args)
    import logging

    import torch

    torch.set_num_threads(args.threads)
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    logging.getLogger().setLevel(logging.WARNING)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    dagger, dagger_s = _run(
        args, out / "dagger", rounds=args.rounds, demo_episodes=args.demo_episodes, steps=args.steps
    )
    bc: list[dict] = []
    bc_s = 0.0
    for k in range(args.rounds + 1):
        n = args.demo_episodes + k * args.episodes_per_round
        # BC gets the training steps DAgger's round-k learner had: (k+1) x steps when DAgger warm-starts, else steps.
        bc_steps = (k + 1) * args.steps if args.warm_start else args.steps
        recs, s = _run(args, out / f"bc_{n}", rounds=0, demo_episodes=n, steps=bc_steps)
        bc.append({**recs[0], "round": k})
        bc_s += s
    total_s = time.perf_counter() - t0

    from lerobot_embodied.dagger.plots import plot_learning_curve

    png = plot_learning_curve(
        dagger, out / "dagger_vs_bc.png", title=f"DAgger vs BC on {args.task}", baseline=bc
    )
    import os

    cmd, load, when = _command(argv), os.getloadavg()[0], time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    summary = {
        "args": vars(args),
        "dagger": dagger,
        "bc": bc,
        "seconds": {"dagger": dagger_s, "bc": bc_s, "total": total_s},
        "command": cmd,
        "load": load,
        "when": when,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    section = _section(args, dagger, bc, dagger_s, bc_s, total_s, png, cmd, load, when)
    print(section)
    if args.write_results:
        _write_results(section, f"dagger/{args.task}")
    return 0


def check_seed_ranges(args) -> None:
    """Refuse (SystemExit, one line) a run whose env seeds would overlap before anything runs: DAgger's demos, its
    rounds' collection and its evaluation, each in training seed ``--seed``'s own range (``lerobot_embodied.seeds``;
    BC's budgets draw the same first demos as DAgger's round 0, paired by design)."""
    from lerobot_embodied import seeds

    if args.seeds and len(args.seeds) == 1:
        args.seed = args.seeds[0]
    most = args.demo_episodes + args.rounds * args.episodes_per_round  # BC's largest budget
    try:
        seeds.check_disjoint(seeds.dagger_ranges(args.seed, demos=most, rounds=args.rounds,
                                                 per_round=args.episodes_per_round, eval_episodes=args.eval_episodes))  # fmt: skip
    except seeds.SeedRangeError as e:
        raise SystemExit(f"bench/dagger.py: {e}") from None


def _command(argv) -> str:
    return "python bench/dagger.py " + " ".join(sys.argv[1:] if argv is None else argv)


def _learner_desc(args) -> str:
    if args.learner == "mlp":
        return "mlp (the suite's baseline with its defaults: 3 x 256 ReLU, To 1, H 1, Ta 1, lr 1e-3)"
    if args.learner == "act":
        return (
            f"LeRobot act without the VAE (width {args.act_dim}, 2 encoder + 1 decoder layers, chunk "
            f"{args.horizon}, Ta {args.n_action_steps}, lr {args.lr:g})"
        )
    return (
        f"rh_diffusion (horizon {args.horizon}, Ta {args.n_action_steps}, To {args.n_obs_steps}, DDIM-10, "
        "warm-up 20 steps)"
    )


def _section(args, dagger, bc, dagger_s, bc_s, total_s, png, cmd, load, when) -> str:
    lines = [
        f"### {args.task}",
        "",
        f"Command: `{cmd}` ({args.threads} torch thread, CPU: 2 shared cores, 1-min load average {load:.1f} at the "
        f"end; {when}; {total_s / 60:.1f} min in all). Task "
        f"{args.task}, the suite's scripted expert, state observations; learner {_learner_desc(args)}, batch {args.batch_size}, {args.steps} training steps per round "
        + (
            f"(DAgger warm-starts each round; BC at budget k trains from scratch for (k+1) x {args.steps} steps). "
            if args.warm_start
            else f"(DAgger retrains from scratch on the aggregate each round; BC trains {args.steps} steps too). "
        )
        + f"Evaluation: {args.eval_episodes} episodes on the same seeds for every row, learner alone; 95% Wilson "
        f"intervals. DAgger: {args.demo_episodes} demos, then {args.rounds} rounds x {args.episodes_per_round} "
        f"episodes, beta={args.beta}.",
        "",
        "| expert labels | DAgger round | DAgger success [95% CI] | BC episodes | BC success [95% CI] |",
        "|---|---|---|---|---|",
    ]
    for d, b in zip(dagger, bc):
        lines.append(
            f"| {d['expert_labels_total']} | {d['round']} (beta {d['beta']:.2f}) | "
            f"{d['success_rate']:.2f} [{d['ci_low']:.2f}, {d['ci_high']:.2f}] | {b['episodes']} | "
            f"{b['success_rate']:.2f} [{b['ci_low']:.2f}, {b['ci_high']:.2f}] |"
        )
    per_round = [d["seconds"] for d in dagger]
    lines += [
        "",
        "DAgger wall-clock per round (s): "
        + ", ".join(
            f"r{d['round']} collect {s['collect']:.0f} + train {s['train']:.0f} + eval {s['eval']:.0f}"
            for d, s in zip(dagger, per_round)
        )
        + f"; DAgger total {dagger_s / 60:.1f} min, BC runs total {bc_s / 60:.1f} min.",
    ]
    for target in (0.5, 0.9):
        ld, lb = _labels_to_reach(dagger, target), _labels_to_reach(bc, target)
        lines.append(
            f"- labels to reach success >= {target:.2f}: DAgger {ld if ld is not None else 'not reached'}, "
            f"BC {lb if lb is not None else 'not reached'}."
        )
    overlap = all(d["ci_low"] <= b["ci_high"] and b["ci_low"] <= d["ci_high"] for d, b in zip(dagger, bc))
    lines += [
        "- DAgger round 0 and the first BC row are the same configuration (same demos, steps and seeds); their "
        f"difference ({dagger[0]['success_rate']:.2f} vs {bc[0]['success_rate']:.2f}) is run-to-run noise "
        "(these runs are not bit-reproducible). "
        + (
            "The DAgger and BC intervals overlap in every row: no difference is shown at this budget."
            if overlap
            else "Rows with disjoint intervals: "
            + "; ".join(
                f"{d['expert_labels_total']} labels, {'DAgger' if d['success_rate'] > b['success_rate'] else 'BC'} "
                f"higher (DAgger {d['success_rate']:.2f} vs BC {b['success_rate']:.2f})"
                for d, b in zip(dagger, bc)
                if d["ci_low"] > b["ci_high"] or b["ci_low"] > d["ci_high"]
            )
            + "."
        ),
        "- Mixture rollout success by round (collection, not evaluation): "
        + ", ".join(f"r{d['round']} {d['rollout_success_rate']:.2f}" for d in dagger)
        + ".",
        f"- Plot: `{png}` (not committed). " + target_verdict(dagger, bc),
        "- imitation's DAgger cannot be installed beside lerobot 0.6.1; `studies/dagger_imitation.py` runs it in its "
        "own venv on the same tasks and expert: its rows are in docs/notes/bench-findings.md "
        '("vs imitation\'s DAgger").',
        "",
    ]
    return "\n".join(lines)


def target_verdict(dagger: list[dict], bc: list[dict]) -> str:
    """The issue's target, judged on these rows: DAgger >= 90% with a Wilson lower bound >= 80%, using at most a
    third of the labels BC needs to meet the same criterion (BC not meeting it within its largest budget counts as
    needing more than that budget)."""
    hit = next((d for d in dagger if d["success_rate"] >= 0.9 and d["ci_low"] >= 0.8), None)
    if hit is None:
        best = max(dagger, key=lambda d: d["success_rate"])
        return (
            "Target (>= 90% with a Wilson lower bound >= 80% at a third of BC's labels): not met; DAgger's best is "
            f"{best['success_rate']:.2f} [{best['ci_low']:.2f}, {best['ci_high']:.2f}] at {best['expert_labels_total']} labels."
        )
    n = hit["expert_labels_total"]
    bc_hit = next(
        (b for b in bc if b["success_rate"] >= 0.9 and b["ci_low"] >= 0.8), None
    )  # the same criterion
    if bc_hit is None:
        most = max(b["expert_labels_total"] for b in bc)
        if 3 * n <= most:
            return f"Target met: DAgger {hit['success_rate']:.2f} (LB {hit['ci_low']:.2f}) at {n} labels; BC stays below it up to {most} (>= 3x)."
        return (
            f"DAgger reaches {hit['success_rate']:.2f} (LB {hit['ci_low']:.2f}) at {n} labels and BC does not meet that within "
            f"{most} labels, but {most} < 3 x {n}: the third-of-the-labels part is not shown at this budget."
        )
    ratio = bc_hit["expert_labels_total"] / n
    return (
        f"DAgger reaches {hit['success_rate']:.2f} (LB {hit['ci_low']:.2f}) at {n} labels, BC reaches "
        f"{bc_hit['success_rate']:.2f} (LB {bc_hit['ci_low']:.2f}) at {bc_hit['expert_labels_total']} ({ratio:.1f}x "
        "DAgger's labels): the "
        + ("target is met." if ratio >= 3 else "third-of-the-labels target is not met.")
    )


def _write_results(section: str, block: str, command: str = "python bench/dagger.py --write-results") -> None:
    """Put ``section`` into ``bench/RESULTS.md`` as the generated block ``block`` (the one writer in ``_common``)."""
    sys.path.insert(0, str(REPO / "bench"))
    from _common import write_results_block  # the bench folder (not a package)

    write_results_block(block, command, section, path=REPO / "bench" / "RESULTS.md")


if __name__ == "__main__":
    sys.exit(main())
