"""DAgger vs behaviour cloning: success (95% Wilson interval) against expert labels spent, same task and expert.

    python bench/dagger.py [--task FetchPush-v4] [--rounds 2] [--demo-episodes 10] [--episodes-per-round 10]
        [--steps 200] [--eval-episodes 20] [--out DIR] [--write-results]

DAgger: ``lerobot_embodied.dagger.loop.run_dagger`` (round 0 = ``demo_episodes`` expert demos + BC, then ``rounds``
mixture rounds of ``episodes_per_round``, each retrained from scratch on the whole aggregate (``--warm-start``:
fine-tuned from round i-1's learner instead), ``steps`` training steps per round, beta from ``--beta``).
BC: the same learner trained from scratch on expert demonstrations only, one run per DAgger label budget
(``demo_episodes + k * episodes_per_round`` episodes) with the training steps DAgger's round-k learner had
(``steps``; ``(k + 1) * steps`` with ``--warm-start``); it is ``run_dagger`` with ``rounds=0``, so recording, training and
evaluation (same seeds) are identical code. Every run uses the same tiny rh_diffusion learner.

``--write-results`` replaces (or adds) the run's generated block of ``bench/RESULTS.md``: ``dagger/<task>``, or
``dagger/<task>/<learner>/<k>-seeds`` for a multi-seed run (``_common.write_results_block``).
imitation's DAgger cannot be installed beside lerobot; ``bench/dagger_imitation.py`` measures it in its own venv.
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


def _config(args, out: Path, *, rounds: int = 0, demo_episodes: int | None = None, steps: int | None = None):
    """The DaggerRunConfig of one run of this bench (``rounds=0``: BC on ``demo_episodes`` demonstrations)."""
    from lerobot_env_embodied import FetchEnv
    from lerobot_policy_dagger import DaggerConfig

    from lerobot_embodied.dagger.loop import DaggerRunConfig

    return DaggerRunConfig(
        env=FetchEnv(task=args.task, expert=args.expert),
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="FetchPush-v4")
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
    args = ap.parse_args(argv)
    if args.seeds and len(args.seeds) > 1:
        return run_seeds(args, argv)
    if args.from_summary:
        summary = json.loads(Path(args.from_summary).read_text())
        if "rows" in summary:  # a multi-seed run
            return render_seeds(summary, Path(args.from_summary).parent, write=args.write_results)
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
        "- imitation's DAgger cannot be installed beside lerobot 0.6.1; `bench/dagger_imitation.py` runs it in its "
        'own venv on the same tasks and expert: see "vs imitation\'s DAgger" below.',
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


def _write_results(section: str, block: str) -> None:
    """Put ``section`` into ``bench/RESULTS.md`` as the generated block ``block`` (the one writer in ``_common``)."""
    sys.path.insert(0, str(REPO / "bench"))
    from _common import write_results_block  # the bench folder (not a package)

    write_results_block(
        block, "python bench/dagger.py --write-results", section, path=REPO / "bench" / "RESULTS.md"
    )


# ---- multi-seed comparison ----------------------------------------------------------------------------------


def _perturbed(args, cfg):
    """``cfg`` with its env under the test-time perturbation of ``args`` (a copy; ``cfg`` is unchanged)."""
    import copy

    from lerobot_env_embodied import PerturbationConfig

    pcfg = copy.copy(cfg)
    pcfg.env = copy.deepcopy(cfg.env)
    pcfg.env.perturb = PerturbationConfig(
        action_noise=args.action_noise, shove=args.shove, shove_step=args.shove_step
    )
    return pcfg


def _perturbed_eval(pcfg, ckpt: str) -> list[bool]:
    """Success of the learner at ``ckpt`` alone on ``pcfg``'s (perturbed) evaluation seeds."""
    from lerobot_embodied.dagger.loop import _make_envs, evaluate

    envs = _make_envs(pcfg.env, pcfg.n_envs)
    try:
        return [bool(x) for x in evaluate(pcfg, Path(ckpt), envs)]
    finally:
        for e in envs:
            e.close()


def _seed_job(job: dict) -> dict:
    """One (arm, seed[, BC budget]) run in its own process: DAgger's rounds, or one BC budget."""
    import logging
    import os

    import torch

    args = argparse.Namespace(**job["args"])
    args.seed = job["seed"]
    torch.set_num_threads(args.threads)
    os.environ["OMP_NUM_THREADS"] = str(args.threads)
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    logging.getLogger().setLevel(logging.WARNING)
    out = Path(job["out"])
    pcfg = _perturbed(args, _config(args, out))  # evaluation fields only: env, seeds, episodes, n_envs
    perturbed: dict[int, list[bool]] = {}

    def on_round(cfg, rec: dict) -> None:
        perturbed[rec["round"]] = _perturbed_eval(pcfg, rec["checkpoint"])

    if job["arm"] == "dagger":
        recs, secs = _run(args, out, rounds=args.rounds, demo_episodes=args.demo_episodes, steps=args.steps,
                          on_round=on_round)  # fmt: skip
    else:
        recs, secs = _run(args, out, rounds=0, demo_episodes=job["episodes"], steps=args.steps,
                          on_round=on_round)  # fmt: skip
    for r in recs:  # rounds finished before a resume: evaluate them now
        if r["round"] not in perturbed:
            perturbed[r["round"]] = _perturbed_eval(pcfg, r["checkpoint"])
    from lerobot_embodied.dagger.loop import eval_floor

    pfloor = sum(eval_floor(pcfg) or [])  # the same evaluation seeds every round: computed once
    rows = []
    for r in recs:
        rows.append(
            {
                "arm": job["arm"],
                "seed": job["seed"],
                "round": r["round"],
                "labels": r["expert_labels_spent_total"],
                "episodes": job.get("episodes")
                or (args.demo_episodes + r["round"] * args.episodes_per_round),
                "successes": r["eval_successes"],
                "floor": r["floor"],
                "perturbed": perturbed[r["round"]],
                "perturbed_floor": pfloor,
                "seconds": r["seconds"],
            }
        )
    return {"rows": rows, "seconds": secs}


def run_seeds(args, argv) -> int:
    """DAgger against BC over ``--seeds`` training seeds, every checkpoint evaluated plain and perturbed.

    Jobs: per seed, one DAgger run (``--rounds`` rounds after ``--demo-episodes`` demos) and one BC run per budget
    in ``--bc-episodes`` (default: DAgger's episode count after every round), ``--jobs`` at a time, each a process
    with ``--threads`` torch threads. Evaluation seeds are ``1_000_000 + seed + j`` for both arms, so DAgger and BC of
    one training seed are paired episode by episode. Writes ``summary.json``, ``dagger_vs_bc_seeds_<learner>.png`` and, with
    ``--write-results``, the ``### <task>, <learner>, <k> training seeds`` subsection of ``## dagger``.
    """
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dagger_eps = [args.demo_episodes + k * args.episodes_per_round for k in range(args.rounds + 1)]
    bc_eps = sorted(set(args.bc_episodes or dagger_eps))
    base = {k: v for k, v in vars(args).items() if k not in ("seeds", "from_summary", "write_results")}
    jobs = [
        {"arm": "dagger", "seed": s, "out": str(out / f"seed{s}" / "dagger"), "args": base}
        for s in args.seeds
    ]
    jobs += (
        []
        if args.skip_bc
        else [
            {"arm": "bc", "seed": s, "episodes": n, "out": str(out / f"seed{s}" / f"bc_{n}"), "args": base}
            for s in args.seeds
            for n in bc_eps
        ]
    )
    jobs.sort(key=lambda j: 0 if j["arm"] == "dagger" else 1)  # the long runs first
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    rows: list[dict] = []
    from tqdm import tqdm

    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=mp.get_context("spawn")) as pool:
        for res in tqdm(pool.map(_seed_job, jobs), total=len(jobs), desc="dagger/bc runs"):
            rows.extend(res["rows"])
    total_s = time.perf_counter() - t0
    cmd, load, when = _command(argv), os.getloadavg()[0], time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    summary = {"args": base | {"seeds": args.seeds}, "rows": rows, "seconds": total_s, "command": cmd,
               "load": [load0, load], "when": when}  # fmt: skip
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return render_seeds(summary, out, write=args.write_results)


def render_seeds(summary: dict, out: Path, *, write: bool = False) -> int:
    """Plot and print (and with ``write``, store in RESULTS.md) a multi-seed run's ``summary.json``."""
    args = argparse.Namespace(**summary["args"])
    rows = summary["rows"]
    curves = seed_curves(rows)
    floors = {
        "plain": next((r["floor"] / len(r["successes"]) for r in rows if r["floor"] is not None), None),
        "perturbed": next((r["perturbed_floor"] / len(r["perturbed"]) for r in rows), None),
    }
    name = f"dagger_vs_bc_seeds_{args.learner}.png"
    png = _plot_seeds(curves, (REPO / "bench" if write else out) / name, args, floors)
    if write:
        png = f"bench/{name}"
    section = seeds_section(args, curves, rows, summary["command"], summary["load"], summary["when"],
                            summary["seconds"], png)  # fmt: skip
    print(section)
    if write:
        _write_results(section, f"dagger/{args.task}/{args.learner}/{len(args.seeds)}-seeds")
    return 0


def seed_curves(rows: list[dict], *, level: float = 0.95, n_resamples: int = 2000) -> dict:
    """Mean success against expert episodes per arm and condition, with a bootstrap band over training seeds.

    Returns ``{arm: {condition: [point]}}`` with ``condition`` in ``plain`` / ``perturbed`` and each point
    ``{"episodes", "labels", "mean", "low", "high", "per_seed", "seeds"}``; ``per_seed`` are success rates in seed
    order. Bands: ``lerobot_embodied_eval.bootstrap.stratified_bootstrap_ci`` of the mean over seeds (one task),
    percentile method, seed 0 (None where fewer than two seeds).
    """
    import numpy as np
    from lerobot_embodied_eval.bootstrap import stratified_bootstrap_ci

    out: dict = {}
    for arm in sorted({r["arm"] for r in rows}):
        out[arm] = {}
        for cond, key in (("plain", "successes"), ("perturbed", "perturbed")):
            points = []
            for eps in sorted({r["episodes"] for r in rows if r["arm"] == arm}):
                sel = sorted(
                    (r for r in rows if r["arm"] == arm and r["episodes"] == eps), key=lambda r: r["seed"]
                )
                rates = [float(np.mean(r[key])) for r in sel]
                band = (
                    stratified_bootstrap_ci(
                        rates, statistic="mean", level=level, n_resamples=n_resamples, seed=0
                    )
                    if len(rates) >= 2
                    else None
                )
                points.append(
                    {
                        "episodes": eps,
                        "labels": int(np.mean([r["labels"] for r in sel])),
                        "mean": float(np.mean(rates)),
                        "low": band.low if band else None,
                        "high": band.high if band else None,
                        "per_seed": rates,
                        "seeds": [r["seed"] for r in sel],
                    }
                )
            out[arm][cond] = points
    return out


def paired_tests(rows: list[dict], episodes: int, key: str = "successes") -> dict | None:
    """DAgger vs BC at ``episodes`` expert episodes, paired by training seed (and by evaluation seed within one).

    Returns ``{"n_seeds", "diff" (mean of per-seed differences DAgger - BC), "t_p" (paired t-test over training
    seeds, scipy.stats.ttest_rel, two-sided), "mcnemar_p" (exact McNemar over every (training seed, evaluation
    episode) pair, pooled), "b", "c" (discordant pairs: DAgger only / BC only)}`` or None when no seed has both.
    """
    import numpy as np
    from lerobot_embodied_eval.two_arm import PairedCounts, mcnemar_exact
    from scipy import stats

    d = {r["seed"]: r for r in rows if r["arm"] == "dagger" and r["episodes"] == episodes}
    b = {r["seed"]: r for r in rows if r["arm"] == "bc" and r["episodes"] == episodes}
    seeds = sorted(set(d) & set(b))
    if not seeds:
        return None
    da = np.array([np.mean(d[s][key]) for s in seeds])
    ba = np.array([np.mean(b[s][key]) for s in seeds])
    pairs = [(x, y) for s in seeds for x, y in zip(d[s][key], b[s][key])]
    n11 = sum(1 for x, y in pairs if x and y)
    n10 = sum(1 for x, y in pairs if x and not y)
    n01 = sum(1 for x, y in pairs if y and not x)
    n00 = len(pairs) - n11 - n10 - n01
    mc = mcnemar_exact(PairedCounts(both=n11, a_only=n10, b_only=n01, neither=n00))
    t_p = float(stats.ttest_rel(da, ba).pvalue) if len(seeds) >= 2 and np.any(da != ba) else 1.0
    return {"n_seeds": len(seeds), "diff": float(np.mean(da - ba)), "t_p": t_p, "mcnemar_p": float(mc.pvalue),
            "b": n10, "c": n01}  # fmt: skip


def episodes_to_reach(points: list[dict], target: float = 0.9, lower: float = 0.8) -> int | None:
    """The fewest expert episodes whose mean success is >= ``target`` with the band's lower end >= ``lower``."""
    for p in points:
        if p["mean"] >= target and p["low"] is not None and p["low"] >= lower:
            return p["episodes"]
    return None


def _plot_seeds(curves: dict, path: Path, args, floors: dict | None = None) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, cond, title in zip(axes, ("plain", "perturbed"), ("nominal", "perturbed")):
        for arm, color in (("dagger", "tab:blue"), ("bc", "tab:orange")):
            pts = curves.get(arm, {}).get(cond, [])
            if not pts:
                continue
            x = [p["labels"] for p in pts]
            ax.plot(
                x, [p["mean"] for p in pts], "o-", color=color, label=arm.upper() if arm == "bc" else "DAgger"
            )
            if all(p["low"] is not None for p in pts):
                ax.fill_between(x, [p["low"] for p in pts], [p["high"] for p in pts], color=color, alpha=0.2)
        if floors and floors.get(cond) is not None:
            ax.axhline(
                floors[cond], color="gray", linestyle="--", linewidth=1, label="do-nothing floor (seed 0)"
            )
        ax.set_title(
            f"{args.task}, {title}"
            + (
                f" (noise {args.action_noise:g}, shove {args.shove * 100:g} cm)"
                if cond == "perturbed"
                else ""
            )
        )
        ax.set_xlabel("expert labels")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"success (mean of {len(args.seeds)} training seeds, 95% bootstrap band)")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def seeds_section(args, curves, rows, cmd, loads, when, total_s, png) -> str:
    """The RESULTS.md subsection of a multi-seed run."""
    k = len(args.seeds)
    floor = next((r["floor"] for r in rows if r["floor"] is not None), None)
    pfloor = next((r["perturbed_floor"] for r in rows), None)
    lines = [
        f"### {args.task}, {args.learner}, {k} training seeds",
        "",
        f"Command: `{cmd}` ({args.jobs} runs at a time, {args.threads} torch thread each; 2 shared cores; 1-min load "
        f"{loads[0]:.1f} at the start, {loads[1]:.1f} at the end; {when}; {total_s / 60:.1f} min in all). Learner "
        f"{_learner_desc(args)}, expert `{args.expert}`, {args.steps} training steps per round "
        + (
            f"fine-tuned from round i-1 (warm start, normalization `{getattr(args, 'warm_start_stats', 'refit')}`)"
            if args.warm_start
            else "from scratch on the aggregate"
        )
        + f" (BC: {args.steps} steps on demonstrations only), batch {args.batch_size}. DAgger: "
        f"{args.demo_episodes} demos, then {args.rounds} rounds x {args.episodes_per_round} episodes, "
        f"beta={args.beta}, mixing {args.mixing}, labels {getattr(args, 'labels', 'window')}. Evaluation: "
        f"{args.eval_episodes} episodes per point on seeds "
        f"1000000 + seed + j (paired across arms), learner alone; perturbed: action noise std "
        f"{args.action_noise:g} and the block shoved {args.shove * 100:g} cm sideways at step {args.shove_step}. "
        f"Do-nothing floor: {floor}/{args.eval_episodes} nominal, {pfloor}/{args.eval_episodes} perturbed "
        "(training seed 0's evaluation seeds). Means over training seeds with a 95% bootstrap band "
        "(`lerobot_embodied_eval.bootstrap`); p: paired t-test over training seeds / exact McNemar pooled over "
        "(seed, episode) pairs.",
        "",
        "| condition | expert episodes (labels) | DAgger mean [band] | BC mean [band] | DAgger - BC | t-test p | "
        "McNemar p |",
        "|---|---|---|---|---|---|---|",
    ]
    for cond, key in (("nominal", "successes"), ("perturbed", "perturbed")):
        c = "plain" if cond == "nominal" else "perturbed"
        d = {p["episodes"]: p for p in curves.get("dagger", {}).get(c, [])}
        b = {p["episodes"]: p for p in curves.get("bc", {}).get(c, [])}
        for eps in sorted(set(d) | set(b)):

            def cell(p):
                if p is None:
                    return "-"
                band = f" [{p['low']:.2f}, {p['high']:.2f}]" if p["low"] is not None else ""
                return f"{p['mean']:.2f}{band}"

            t = paired_tests(rows, eps, key)
            labels = (d.get(eps) or b.get(eps))["labels"]
            lines.append(
                f"| {cond} | {eps} ({labels}) | {cell(d.get(eps))} | {cell(b.get(eps))} | "
                + (f"{t['diff']:+.2f} | {t['t_p']:.3g} | {t['mcnemar_p']:.3g} |" if t else "- | - | - |")
            )
    ld = episodes_to_reach(curves.get("dagger", {}).get("plain", []))
    lb = episodes_to_reach(curves.get("bc", {}).get("plain", []))
    most_bc = max((p["episodes"] for p in curves.get("bc", {}).get("plain", [])), default=0)
    if ld is None:
        verdict = "DAgger does not reach mean >= 0.90 with the band's lower end >= 0.80 within its budget."
    elif lb is None:
        verdict = (
            f"DAgger reaches mean >= 0.90 (band lower end >= 0.80) at {ld} episodes; BC does not within {most_bc}"
            + (f" (>= {most_bc / ld:.1f}x)." if most_bc >= ld else ".")
        )
    else:
        verdict = (
            f"Episodes to mean >= 0.90 with the band's lower end >= 0.80: DAgger {ld}, BC {lb} "
            f"(BC / DAgger = {lb / ld:.2f}; target <= 1/2 of BC's labels: {'met' if 2 * ld <= lb else 'not met'})."
        )
    lines += ["", "- " + verdict, f"- Plot: `{png}`.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
