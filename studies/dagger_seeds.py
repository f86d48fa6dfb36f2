"""DAgger against behaviour cloning over several training seeds: mean curves with bootstrap bands, paired tests
across seeds, and every checkpoint evaluated again under a perturbation (action noise, a shove of the block).

    python studies/dagger_seeds.py --task FetchPush-v4 --learner mlp --seeds 0 1 2 3 4 --jobs 2 [--write-results]
    python studies/dagger_seeds.py --from-summary studies/dagger_seeds_fetchpush_mlp.json

A study, not a measurement: ``bench/dagger.py`` is the one-seed DAgger-vs-BC measurement and its options are this
script's too (each run here is its ``run_dagger`` call). ``--write-results`` writes the block
``dagger/<task>/<learner>/<k>-seeds`` of ``bench/RESULTS.md`` and ``studies/dagger_vs_bc_seeds_<learner>.png``; the
committed runs are ``studies/dagger_seeds_fetchpush_<learner>.json``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STUDIES = REPO / "studies"
COMMAND = "python studies/dagger_seeds.py --write-results"


def _bench_dagger():
    """``bench/dagger.py`` (not a package): the one-seed measurement whose runs this study repeats."""
    spec = importlib.util.spec_from_file_location("bench_dagger", REPO / "bench" / "dagger.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


_bench = _bench_dagger()
_config, _run, _command, _learner_desc = _bench._config, _bench._run, _bench._command, _bench._learner_desc


def _write_results(section: str, block: str) -> None:
    _bench._write_results(section, block, COMMAND)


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
    from lerobot_embodied.dagger.collect import evaluate, make_envs

    envs = make_envs(pcfg.env, pcfg.n_envs)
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
    from lerobot_embodied.dagger.collect import eval_floor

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
    png = _plot_seeds(curves, (STUDIES if write else out) / name, args, floors)
    if write:
        png = f"studies/{name}"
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


def main(argv: list[str] | None = None) -> int:
    """Run the study (``--seeds`` with two or more seeds), or re-render a finished one (``--from-summary``)."""
    args = _bench.parser(__doc__).parse_args(argv)
    if args.from_summary:
        summary = json.loads(Path(args.from_summary).read_text())
        return render_seeds(summary, Path(args.from_summary).parent, write=args.write_results)
    if not args.seeds or len(args.seeds) < 2:
        raise SystemExit("the study compares training seeds: give two or more, e.g. --seeds 0 1 2 3 4")
    return run_seeds(args, argv)


if __name__ == "__main__":
    sys.exit(main())
