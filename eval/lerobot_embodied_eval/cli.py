"""``lerobot stats ...``: intervals, comparisons, planning, simulation and reports from the command line.

The front door calls :func:`main` with everything after the word ``stats``::

    lerobot stats ci 42 50 --method wilson [--level 0.95] [--alternative two-sided] [--json]
    lerobot stats compare 42 50 36 50 [--paired A_ONLY B_ONLY] [--level 0.95] [--json]
    lerobot stats plan --p1 0.84 --p2 0.72 [--alpha 0.05] [--power 0.8] [--discordant Q] [--trials N]
                       [--plot n_vs_p.png] [--json]
    lerobot stats simulate --p1 0.84 --p2 0.72 [--sims 20000] [--seed 0] [--discordant Q] [--json]
    lerobot stats report FILE... [--out DIR] [--level 0.95] [--method wilson] [--independent] [--json]

Errors (bad numbers, missing files) print one line to stderr and return 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings

from . import intervals, outdir, planning, report, sequential, two_arm


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse exits; raise so main() can return the code
        raise _UsageError(f"{self.prog}: {message}")


class _UsageError(Exception):
    pass


def _json_default(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    if hasattr(o, "item"):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def _dump(obj: dict) -> None:
    print(json.dumps(obj, indent=2, default=_json_default, allow_nan=True))


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="lerobot stats", description="Honest statistics for robot policy evaluations.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    ci = sub.add_parser("ci", help="confidence interval for one success rate")
    ci.add_argument("successes", type=float, help="number of successful trials k")
    ci.add_argument("trials", type=float, help="number of trials n")
    ci.add_argument(
        "--method", default="wilson", help=f"one of {', '.join(intervals.METHODS)} (default wilson)"
    )
    ci.add_argument("--level", type=float, default=0.95, help="confidence level in (0, 1) (default 0.95)")
    ci.add_argument("--alternative", default="two-sided", choices=["two-sided", "greater", "less"],
                    help="'greater': lower bound only; 'less': upper bound only")  # fmt: skip
    ci.add_argument("--json", action="store_true", help="print one JSON object")

    cmp = sub.add_parser("compare", help="compare two success rates (A vs B)")
    for name in ("successes_a", "trials_a", "successes_b", "trials_b"):
        cmp.add_argument(name, type=float)
    cmp.add_argument("--paired", nargs=2, type=float, metavar=("A_ONLY", "B_ONLY"),
                     help="same seeds for both arms: pairs where only A succeeded, only B succeeded")  # fmt: skip
    cmp.add_argument("--method", default="wilson", help="per-arm interval method (default wilson)")
    cmp.add_argument("--level", type=float, default=0.95)
    cmp.add_argument("--json", action="store_true")

    pl = sub.add_parser("plan", help="trials per arm for a target power; what n trials can detect")
    pl.add_argument("--p1", type=float, required=True, help="expected success rate of arm A")
    pl.add_argument("--p2", type=float, required=True, help="expected success rate of arm B")
    pl.add_argument("--alpha", type=float, default=0.05, help="two-sided level (default 0.05)")
    pl.add_argument("--power", type=float, default=0.8, help="target power (default 0.8)")
    pl.add_argument("--discordant", type=float, default=None,
                    help="paired design: P(the arms disagree on a seed); default assumes independence")  # fmt: skip
    pl.add_argument("--trials", type=int, default=None, help="also report the smallest detectable difference")
    pl.add_argument("--spending", default="obrien_fleming", choices=list(sequential.SPENDING_FUNCTIONS))
    pl.add_argument("--plot", default=None, help="write a PNG of trials per arm against p2")
    pl.add_argument("--json", action="store_true")

    sim = sub.add_parser("simulate", help="simulate the sequential test's Type-I error, power and savings")
    sim.add_argument("--p1", type=float, required=True)
    sim.add_argument("--p2", type=float, required=True)
    sim.add_argument("--alpha", type=float, default=0.05)
    sim.add_argument("--power", type=float, default=0.8)
    sim.add_argument("--discordant", type=float, default=None)
    sim.add_argument("--sims", type=int, default=20000, help="simulated trials per scenario")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--budget", type=int, default=None,
                     help="pair budget per simulated trial (default: 3x the fixed-n design)")  # fmt: skip
    sim.add_argument("--json", action="store_true")

    rep = sub.add_parser("report", help="analyse eval_info.json / CSV / JSONL trial logs")
    rep.add_argument("files", nargs="+", help="PATH or NAME=PATH (.json eval_info, .csv, .jsonl)")
    rep.add_argument("--out", default=None, help="write report.md, report.json and PNGs here")
    rep.add_argument("--level", type=float, default=0.95)
    rep.add_argument("--method", default="wilson")
    rep.add_argument("--independent", action="store_true", help="never pair trials across policies")
    rep.add_argument("--json", action="store_true")
    return p


def _fmt_ci(ci: intervals.Interval) -> str:
    return f"{ci.successes}/{ci.trials} = {ci.estimate:.3f}  [{ci.low:.3f}, {ci.high:.3f}]"


def _cmd_ci(a) -> int:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", intervals.UnreliableIntervalWarning)
        ci = intervals.proportion_ci(
            a.successes, a.trials, method=a.method, level=a.level, alternative=a.alternative
        )
    warn = [str(w.message) for w in caught if issubclass(w.category, intervals.UnreliableIntervalWarning)]
    if a.json:
        out = ci.to_dict()
        if warn:
            out["warning"] = warn[0]
        _dump(out)
    else:
        print(f"{_fmt_ci(ci)}  ({ci.level:.0%} {ci.method}, {ci.alternative})")
        for w in warn:
            print(f"warning: {w}", file=sys.stderr)
    return 0


def _cmd_compare(a) -> int:
    if a.paired is not None:
        ka, na, kb, nb = (two_arm._validate.count(n, v) for n, v in
                          zip(("successes_a", "trials_a", "successes_b", "trials_b"),
                              (a.successes_a, a.trials_a, a.successes_b, a.trials_b)))  # fmt: skip
        a_only, b_only = (two_arm._validate.count(n, v) for n, v in zip(("A_ONLY", "B_ONLY"), a.paired))
        both = ka - a_only
        if na != nb or both < 0 or kb - b_only != both or na - both - a_only - b_only < 0:
            raise ValueError(
                f"--paired {a_only} {b_only} does not fit {ka}/{na} vs {kb}/{nb}: a paired design needs equal "
                "trials, and successes_a - A_ONLY must equal successes_b - B_ONLY (the pairs where both succeed)."
            )
        table = two_arm.PairedCounts(both, a_only, b_only, na - both - a_only - b_only)
        res = two_arm.compare_paired(table, level=a.level, method=a.method)
    else:
        res = two_arm.compare_independent(
            a.successes_a, a.trials_a, a.successes_b, a.trials_b, level=a.level, method=a.method
        )
    out = res.to_dict()
    if a.json:
        _dump(out)
        return 0
    d = res.difference
    print(f"A: {_fmt_ci(res.a)}")
    print(f"B: {_fmt_ci(res.b)}")
    print(f"A - B: {d.estimate:+.3f}  [{d.low:+.3f}, {d.high:+.3f}]  ({d.level:.0%} {d.method})")
    for t in res.tests.values():
        print(f"  {t.method:<16} p = {t.pvalue:.4g}")
    if res.skipped:
        print(f"  ({res.skipped})")
    return 0


def _cmd_plan(a) -> int:
    if a.trials is not None and a.trials < 1:
        raise ValueError(f"`--trials` must be a whole number >= 1 (trials per arm). Got {a.trials}.")
    out: dict = {
        "p1": a.p1,
        "p2": a.p2,
        "alpha": a.alpha,
        "power": a.power,
        "n_per_arm": planning.n_per_arm_independent(a.p1, a.p2, alpha=a.alpha, power=a.power),
        "n_per_arm_continuity": planning.n_per_arm_independent(
            a.p1, a.p2, alpha=a.alpha, power=a.power, continuity=True
        ),
    }
    q = a.discordant if a.discordant is not None else a.p1 * (1 - a.p2) + a.p2 * (1 - a.p1)
    out["p_discordant"] = q
    out["n_pairs_paired"] = planning.n_pairs_paired(a.p1, a.p2, p_discordant=q, alpha=a.alpha, power=a.power)
    plan = planning.plan_sequential(
        a.p1, a.p2, alpha=a.alpha, power=a.power, p_discordant=a.discordant, spending=a.spending
    )
    out["sequential"] = plan.to_dict()
    out["n_per_arm_sequential_expected"] = math.ceil(plan.expected_pairs_h1)
    if a.trials is not None:
        for direction in ("increase", "decrease"):
            try:
                mdd = planning.minimal_detectable_difference(
                    a.trials, a.p1, alpha=a.alpha, power=a.power, direction=direction
                )
            except ValueError:
                mdd = None
            out[f"minimal_detectable_{direction}"] = mdd
        out["trials"] = a.trials
    if a.plot:
        out["plot"] = planning.plot_sample_size(
            a.p1,
            a.plot,
            alpha=a.alpha,
            power=a.power,
            p_discordant_ratio=None if a.discordant is None else 0.5,
        )
    if a.json:
        _dump(out)
        return 0
    s = out["sequential"]
    print(f"p1={a.p1:g} vs p2={a.p2:g}, two-sided alpha={a.alpha:g}, power={a.power:g}:")
    print(f"  independent arms (z-test):      {out['n_per_arm']} trials per arm "
          f"({out['n_per_arm_continuity']} with continuity correction)")  # fmt: skip
    print(f"  paired seeds (McNemar, q={q:.3f}): {out['n_pairs_paired']} pairs")
    print(f"  sequential (this package):      expected {s['expected_pairs_h1']:.1f} per arm if p1 vs p2 holds, "
          f"{s['expected_pairs_h0']:.1f} if equal; fixed-n exact test needs {s['fixed_pairs']:.1f} "
          f"(savings {s['savings_h1']:.0%} / {s['savings_h0']:.0%})")  # fmt: skip
    if a.trials is not None:
        up, down = out["minimal_detectable_increase"], out["minimal_detectable_decrease"]
        fmt = lambda x, sign: "none reaches the power" if x is None else f"{sign}{x:.3f}"  # noqa: E731
        print(f"  with {a.trials} trials per arm, smallest detectable change from p1={a.p1:g}: "
              f"increase {fmt(up, '+')}, decrease {fmt(down, '-')}")  # fmt: skip
    if a.plot:
        print(f"  plot: {out['plot']}")
    return 0


def _cmd_simulate(a) -> int:
    if a.budget is not None and a.budget < 1:
        raise ValueError(
            f"`--budget` must be a whole number >= 1 (pairs per simulated trial; leave it out for 3x the fixed-n "
            f"design). Got {a.budget}."
        )
    plan = planning.plan_sequential(a.p1, a.p2, alpha=a.alpha, power=a.power, p_discordant=a.discordant)
    budget = a.budget if a.budget is not None else max(10, math.ceil(3 * plan.fixed_pairs))
    pbar = (a.p1 + a.p2) / 2.0
    import numpy as np

    rng = np.random.default_rng(a.seed)
    h0 = sequential.simulate(plan.design, pbar, pbar, max_pairs=budget, n_sims=a.sims, rng=rng,
                             p_discordant=a.discordant)  # fmt: skip
    h1 = sequential.simulate(plan.design, a.p1, a.p2, max_pairs=budget, n_sims=a.sims, rng=rng,
                             p_discordant=a.discordant)  # fmt: skip
    # The efficacy boundaries do not depend on futility (non-binding): the same design with futility stops
    # ignored shows the level the boundaries alone hold, which the exact computation says is <= alpha.
    no_fut = sequential.SequentialDesign.create(
        plan.design.max_discordant, alpha=a.alpha, power=a.power, theta1=plan.design.theta1, futility=False
    )
    h0_nf = sequential.simulate(no_fut, pbar, pbar, max_pairs=budget, n_sims=a.sims, rng=rng,
                                p_discordant=a.discordant)  # fmt: skip
    out = {
        "design": plan.to_dict(),
        "budget_pairs": budget,
        "seed": a.seed,
        "h0": h0.to_dict(),
        "h1": h1.to_dict(),
        "type1_error": h0.reject,
        "type1_error_se": h0.reject_se,
        "type1_error_ignoring_futility": h0_nf.reject,
        "exact_type1_ignoring_futility": float(plan.design.alpha_spent[-1]),
        "power": h1.reject,
        "fixed_pairs": plan.fixed_pairs,
        "n_per_arm_fixed_z": planning.n_per_arm_independent(a.p1, a.p2, alpha=a.alpha, power=a.power),
        "savings_h1": 1.0 - h1.mean_pairs / plan.fixed_pairs,
        "savings_h0": 1.0 - h0.mean_pairs / plan.fixed_pairs,
    }
    if a.json:
        _dump(out)
        return 0
    print(f"Sequential design for p1={a.p1:g} vs p2={a.p2:g}: M={plan.design.max_discordant} discordant pairs, "
          f"exact level {plan.design.alpha_spent[-1]:.4f}, power {plan.design.achieved_power:.3f}")  # fmt: skip
    print(f"  H0 (both {pbar:g}), {a.sims} sims, seed {a.seed}: Type-I error {h0.reject:.4f} "
          f"(MC s.e. {h0.reject_se:.4f}), mean pairs {h0.mean_pairs:.1f}; ignoring futility stops "
          f"{h0_nf.reject:.4f} (exact {plan.design.alpha_spent[-1]:.4f})")  # fmt: skip
    print(f"  H1: power {h1.reject:.4f}, mean pairs {h1.mean_pairs:.1f}")
    print(f"  fixed-n exact test: {plan.fixed_pairs:.1f} pairs (z-test formula {out['n_per_arm_fixed_z']}); "
          f"savings {out['savings_h1']:.1%} under H1, {out['savings_h0']:.1%} under H0")  # fmt: skip
    return 0


def _cmd_report(a) -> int:
    if a.out:  # before any work: never into a folder of the user's (see outdir)
        outdir.check_writable(a.out, "stats report", hint="--out NEW_DIR")
    trials = [t for f in a.files for t in report.load_any(f)]
    if not trials:
        raise ValueError(
            f"{', '.join(a.files)}: no trials found; a report needs at least one episode per policy."
        )
    for t in trials:
        if t.success.size == 0:
            raise ValueError(
                f"{t.source}: policy {t.policy!r}, task {t.task!r} has zero trials; a report needs at least one "
                "episode (was the evaluation interrupted before its first episode?)."
            )
    an = report.analyze(trials, level=a.level, method=a.method, paired=False if a.independent else None)
    paths = report.write_report(an, outdir.claim(a.out, "stats report")) if a.out else {}
    if a.json:
        _dump({**an.to_dict(), "files": paths})
        return 0
    for arm in an.arms:
        print(f"{arm['policy']} / {arm['task']}: {arm['successes']}/{arm['trials']} = {arm['estimate']:.3f} "
              f"[{arm['low']:.3f}, {arm['high']:.3f}]")  # fmt: skip
    for c in an.comparisons:
        print(report.verdict(c, an.level))
    if paths:
        print(f"wrote {paths['markdown']}, {paths['json']} and plots in {a.out}")
    return 0


COMMANDS = {"ci": _cmd_ci, "compare": _cmd_compare, "plan": _cmd_plan, "simulate": _cmd_simulate,
            "report": _cmd_report}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Run ``lerobot stats`` with ``argv`` = the words after ``stats``; return the exit code."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parser.parse_args(argv)
    except _UsageError as e:
        parser.print_usage(sys.stderr)
        print(str(e), file=sys.stderr)
        return 2
    except SystemExit as e:  # --help
        return int(e.code or 0)
    try:
        return COMMANDS[args.command](args)
    except (ValueError, OSError) as e:
        print(f"lerobot stats {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
