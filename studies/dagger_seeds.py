"""DAgger against behaviour cloning over several training seeds: mean curves with t bands, paired tests across
seeds (Holm over the family of budgets, TOST for equivalence), and every checkpoint evaluated again under a
perturbation (action noise, a shove of the block). Each training seed is an independent replicate: its demos,
collection and evaluation seeds come from its own block of ``lerobot_embodied.seeds`` (shared seeds are refused).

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
_config, _run, _learner_desc = _bench._config, _bench._run, _bench._learner_desc


def _command(argv) -> str:
    """The command line of this study's run (``bench/dagger.py`` refuses several ``--seeds``)."""
    return "python studies/dagger_seeds.py " + " ".join(sys.argv[1:] if argv is None else argv)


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
    cfg = _config(args, out)
    rows = []
    for r in recs:
        rows.append(
            {
                "arm": job["arm"],
                "seed": job["seed"],
                "eval_seeds": [
                    cfg.first_eval_seed,
                    cfg.eval_episodes,
                ],  # first seed, count: this seed's own range
                "demo_seeds": [cfg.episode_seed(0, 0), job.get("episodes") or args.demo_episodes],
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
    with ``--threads`` torch threads. Every training seed draws its own env seeds (:mod:`lerobot_embodied.seeds`; overlaps
    refused by :func:`check_seed_ranges`); its evaluation seeds are shared by both arms, so DAgger and BC of one
    training seed are paired episode by episode. Writes ``summary.json``, ``dagger_vs_bc_seeds_<learner>.png`` and, with
    ``--write-results``, the ``### <task>, <learner>, <k> training seeds`` subsection of ``## dagger``.
    """
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    dagger_eps = [args.demo_episodes + k * args.episodes_per_round for k in range(args.rounds + 1)]
    bc_eps = sorted(set(args.bc_episodes or dagger_eps))
    check_seed_ranges(args, bc_eps)  # refuses shared seeds before any run starts
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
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
    # Seed by seed (its DAgger run first, the longest), so a run stopped early leaves whole training seeds: each
    # finished job's rows go to summary.json at once ("complete": false until the last).
    jobs.sort(key=lambda j: (args.seeds.index(j["seed"]), 0 if j["arm"] == "dagger" else 1))
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    rows: list[dict] = []
    from tqdm import tqdm

    cmd = _command(argv)

    def summary_now(complete: bool) -> dict:
        load, when = os.getloadavg()[0], time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        return {"args": base | {"seeds": args.seeds}, "rows": rows, "seconds": time.perf_counter() - t0,
                "command": cmd, "load": [load0, load], "when": when, "complete": complete}  # fmt: skip

    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=mp.get_context("spawn")) as pool:
        for res in tqdm(pool.map(_seed_job, jobs), total=len(jobs), desc="dagger/bc runs"):
            rows.extend(res["rows"])
            (out / "summary.json").write_text(json.dumps(summary_now(False), indent=2))
    summary = summary_now(True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return render_seeds(summary, out, write=args.write_results)


def study_seed_ranges(args, bc_eps: list[int]) -> dict[str, range]:
    """Every env-seed range of the study by name: per training seed its demos (DAgger's round 0 and BC's budgets
    draw from the same first seeds, paired by design), DAgger's collection rounds and its evaluation (both arms and
    the perturbed evaluation use it, paired by design); ``lerobot_embodied.seeds``."""
    from lerobot_embodied import seeds

    out: dict[str, range] = {}
    for s in args.seeds:
        runs = seeds.dagger_ranges(s, demos=max([args.demo_episodes, *bc_eps]), rounds=args.rounds,
                                   per_round=args.episodes_per_round, eval_episodes=args.eval_episodes)  # fmt: skip
        for name, rng in runs.items():
            if name in out:  # the same training seed twice: its runs would be copies, not replicates
                raise seeds.SeedRangeError(
                    f"seed ranges overlap: {name} {rng.start}.. is drawn twice (--seeds {' '.join(map(str, args.seeds))}"
                    " repeats a training seed): give each training seed once."
                )
            out[name] = rng
    return out


def check_seed_ranges(args, bc_eps: list[int]) -> None:
    """Refuse (SystemExit with the one-line reason) a study whose training seeds would share env seeds."""
    from lerobot_embodied import seeds

    try:
        seeds.check_disjoint(study_seed_ranges(args, bc_eps))
    except seeds.SeedRangeError as e:
        raise SystemExit(f"studies/dagger_seeds.py: {e}") from None


def render_seeds(summary: dict, out: Path, *, write: bool = False) -> int:
    """Plot and print (and with ``write``, store in RESULTS.md) a multi-seed run's ``summary.json``."""
    args = argparse.Namespace(**summary["args"])
    rows = summary["rows"]
    curves = seed_curves(rows)
    floors = {  # the mean over training seeds of each seed's floor on its own evaluation seeds
        "plain": _mean_floor(rows, "floor", "successes"),
        "perturbed": _mean_floor(rows, "perturbed_floor", "perturbed"),
    }
    name = f"dagger_vs_bc_seeds_{args.learner}.png"
    png = _plot_seeds(curves, (STUDIES if write else out) / name, args, floors)
    if write:
        png = f"studies/{name}"
    section = seeds_section(args, curves, rows, summary["command"], summary["load"], summary["when"],
                            summary["seconds"], png, complete=summary.get("complete", True))  # fmt: skip
    print(section)
    if write:
        _write_results(section, f"dagger/{args.task}/{args.learner}/{len(args.seeds)}-seeds")
    return 0


def seed_curves(rows: list[dict], *, level: float = 0.95) -> dict:
    """Mean success against expert episodes per arm and condition, with a t interval over training seeds.

    Returns ``{arm: {condition: [point]}}`` with ``condition`` in ``plain`` / ``perturbed`` and each point
    ``{"episodes", "labels", "mean", "low", "high", "per_seed", "seeds", "floors"}``; ``per_seed`` are success rates
    in seed order, ``floors`` each seed's do-nothing floor on its own evaluation seeds. Bands: Student t over the
    training seeds (``lerobot_embodied_eval.replicates.t_interval``; each seed one replicate; None with one seed).
    """
    import numpy as np
    from lerobot_embodied_eval.replicates import t_interval

    out: dict = {}
    for arm in sorted({r["arm"] for r in rows}):
        out[arm] = {}
        for cond, key, fkey in (
            ("plain", "successes", "floor"),
            ("perturbed", "perturbed", "perturbed_floor"),
        ):
            points = []
            for eps in sorted({r["episodes"] for r in rows if r["arm"] == arm}):
                sel = sorted(
                    (r for r in rows if r["arm"] == arm and r["episodes"] == eps), key=lambda r: r["seed"]
                )
                rates = [float(np.mean(r[key])) for r in sel]
                band = t_interval(rates, level=level) if len(rates) >= 2 else None
                points.append(
                    {
                        "episodes": eps,
                        "labels": int(np.mean([r["labels"] for r in sel])),
                        "mean": float(np.mean(rates)),
                        "low": max(0.0, band.low) if band else None,
                        "high": min(1.0, band.high) if band else None,
                        "per_seed": rates,
                        "seeds": [r["seed"] for r in sel],
                        "floors": [r.get(fkey) for r in sel],
                    }
                )
            out[arm][cond] = points
    return out


#: The equivalence margin of the study's TOST column (a success-rate difference).
MARGIN = 0.10


def paired_tests(rows: list[dict], episodes: int, key: str = "successes") -> dict | None:
    """DAgger vs BC at ``episodes`` expert episodes, paired by training seed (the replicate).

    Returns ``{"n_seeds", "diff" (mean of per-seed differences DAgger - BC), "low", "high" (its 95% t interval),
    "t_p" (paired t-test over training seeds, scipy.stats.ttest_rel, two-sided), "h_low", "h_high" (hierarchical
    bootstrap of the difference: seeds, then evaluation episodes within a seed), "tost" (equivalent within
    +-MARGIN by TOST over seeds)}`` or None when no seed has both. No test pools episodes across seeds: 250 pairs
    from 5 models are not 250 independent pairs. Holm across the study's family: :func:`holm_family`.
    """
    import numpy as np
    from lerobot_embodied_eval.replicates import hierarchical_bootstrap, paired_t, tost_t

    d = {r["seed"]: r for r in rows if r["arm"] == "dagger" and r["episodes"] == episodes}
    b = {r["seed"]: r for r in rows if r["arm"] == "bc" and r["episodes"] == episodes}
    seeds = sorted(set(d) & set(b))
    if not seeds:
        return None
    da = np.array([np.mean(d[s][key]) for s in seeds])
    ba = np.array([np.mean(b[s][key]) for s in seeds])
    out = {"n_seeds": len(seeds), "diff": float(np.mean(da - ba)), "low": None, "high": None, "t_p": 1.0,
           "h_low": None, "h_high": None, "tost": None}  # fmt: skip
    if len(seeds) >= 2:
        t = paired_t(da, ba)
        diffs = [np.asarray(d[s][key], float) - np.asarray(b[s][key], float) for s in seeds]
        h = hierarchical_bootstrap(diffs, n_resamples=2000, seed=0)
        out.update(low=t.low, high=t.high, t_p=float(t.pvalue), h_low=h.low, h_high=h.high,
                   tost=bool(tost_t(da - ba, margin=MARGIN).equivalent))  # fmt: skip
    return out


def holm_family(tests: dict) -> dict:
    """Holm-adjusted p of every paired test in ``tests`` (``{(condition, episodes): paired_tests(...)}``), the
    study's family: every budget of both conditions."""
    from lerobot_embodied_eval.multiple import holm

    keys = [k for k, t in tests.items() if t is not None and t["n_seeds"] >= 2]
    if not keys:
        return {}
    adj, _ = holm([tests[k]["t_p"] for k in keys])
    return dict(zip(keys, (float(a) for a in adj)))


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
                floors[cond],
                color="gray",
                linestyle="--",
                linewidth=1,
                label="do-nothing floor (mean over seeds)",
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
    axes[0].set_ylabel(f"success (mean of {len(args.seeds)} training seeds, 95% t band)")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def _mean_floor(rows: list[dict], fkey: str, key: str) -> float | None:
    per_seed = {r["seed"]: r[fkey] / len(r[key]) for r in rows if r.get(fkey) is not None}
    return sum(per_seed.values()) / len(per_seed) if per_seed else None


def _floors_text(rows: list[dict], fkey: str, n: int) -> str:
    per_seed = {r["seed"]: r[fkey] for r in sorted(rows, key=lambda r: r["seed"]) if r.get(fkey) is not None}
    return ", ".join(f"s{s} {f}/{n}" for s, f in per_seed.items())


def independent_replicates(summary_or_rows) -> bool:
    """Whether a run's training seeds drew disjoint env seeds (rows recording their evaluation seeds, from
    ``lerobot_embodied.seeds``): runs from before it shared demos and evaluation seeds across training seeds."""
    rows = summary_or_rows["rows"] if isinstance(summary_or_rows, dict) else summary_or_rows
    firsts = {r["seed"]: r.get("eval_seeds", [None])[0] for r in rows}
    return None not in firsts.values() and len(set(firsts.values())) == len(firsts)


def seeds_section(args, curves, rows, cmd, loads, when, total_s, png, complete: bool = True) -> str:
    """The RESULTS.md subsection of a multi-seed run (``complete=False``: a run stopped early, its finished jobs)."""
    done = sorted({r["seed"] for r in rows})
    k = len(done)
    n = args.eval_episodes
    independent = independent_replicates(rows)
    seeds_text = (
        "Every training seed s draws its own demos, collection and evaluation seeds (`lerobot_embodied.seeds`: "
        "block [10^7 s, 10^7 (s+1)); evaluation 10^7 s + 10^6 + j, paired across arms and conditions), so the "
        "seeds are independent replicates."
        if independent
        else "NOT independent replicates: this run predates `lerobot_embodied.seeds`; training seed s drew demos "
        "s + j and evaluation seeds 1000000 + s + j, so consecutive seeds shared all but one of each (issue 33); "
        "its intervals mostly measure optimizer spread on nearly the same data."
    )
    tests = {}
    for cond, key in (("nominal", "successes"), ("perturbed", "perturbed")):
        c = "plain" if cond == "nominal" else "perturbed"
        for eps in sorted({p["episodes"] for arm in curves.values() for p in arm.get(c, [])}):
            tests[(cond, eps)] = paired_tests(rows, eps, key)
    adjusted = holm_family(tests)
    lines = [
        f"### {args.task}, {args.learner}, {k} training seeds",
        "",
        *(
            []
            if complete
            else [
                f"**Partial run**: stopped with the jobs of training seeds {done} finished of {args.seeds} (a seed "
                "without both arms has no test).",
                "",
            ]
        ),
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
        f"{n} episodes per point, learner alone; perturbed: action noise std "
        f"{args.action_noise:g} and the block shoved {args.shove * 100:g} cm sideways at step {args.shove_step}. "
        + seeds_text
        + f" Do-nothing floor per training seed (its own evaluation seeds): nominal {_floors_text(rows, 'floor', n)}; "
        f"perturbed {_floors_text(rows, 'perturbed_floor', n)}. Means over training seeds with 95% t intervals "
        "(`lerobot_embodied_eval.replicates`); DAgger - BC: mean of per-seed differences, its t interval and the "
        "hierarchical bootstrap (seeds, then episodes); p: paired t-test over training seeds, and Holm-adjusted over "
        f"the family of all {len(adjusted)} budgets x conditions tested; TOST: equivalent within +-{MARGIN:.2f} "
        "(two one-sided t tests over seeds, alpha 0.05).",
        "",
        "| condition | expert episodes (labels) | DAgger mean [t 95%] | BC mean [t 95%] | DAgger - BC [t 95%] | "
        "[hier. bootstrap] | p | p Holm | TOST +-0.10 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for cond in ("nominal", "perturbed"):
        c = "plain" if cond == "nominal" else "perturbed"
        d = {p["episodes"]: p for p in curves.get("dagger", {}).get(c, [])}
        b = {p["episodes"]: p for p in curves.get("bc", {}).get(c, [])}
        for eps in sorted(set(d) | set(b)):

            def cell(p):
                if p is None:
                    return "-"
                band = f" [{p['low']:.2f}, {p['high']:.2f}]" if p["low"] is not None else ""
                return f"{p['mean']:.2f}{band}"

            t = tests.get((cond, eps))
            labels = (d.get(eps) or b.get(eps))["labels"]
            if t is None or t["low"] is None:
                rest = "- | - | - | - | - |" if t is None else f"{t['diff']:+.2f} | - | - | - | - |"
            else:
                rest = (
                    f"{t['diff']:+.2f} [{t['low']:+.2f}, {t['high']:+.2f}] | [{t['h_low']:+.2f}, {t['h_high']:+.2f}] | "
                    f"{t['t_p']:.3g} | {adjusted[(cond, eps)]:.3g} | {'yes' if t['tost'] else 'no'} |"
                )
            lines.append(f"| {cond} | {eps} ({labels}) | {cell(d.get(eps))} | {cell(b.get(eps))} | {rest}")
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
    sig = [f"{cond} {eps} episodes ({'DAgger' if tests[(cond, eps)]['diff'] > 0 else 'BC'} higher, Holm p = "
           f"{p:.3g})" for (cond, eps), p in adjusted.items() if p <= 0.05]  # fmt: skip
    lines += [
        "",
        "- " + verdict,
        "- Differences significant after Holm (family-wise 0.05): "
        + ("; ".join(sig) if sig else "none")
        + ". A budget without one is not resolved at this number of seeds (its interval says how far it could be)"
        ", not a tie, unless TOST says equivalent.",
        f"- Plot: `{png}`.",
        "",
    ]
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
