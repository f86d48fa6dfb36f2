"""``lerobot compare ...``: a paired, seeded A/B evaluation of two policies with a report
(:mod:`lerobot_embodied.compare`); ``rerun=DIR`` also logs one seeded rollout of each arm."""

from __future__ import annotations

import sys

from lerobot_embodied_eval import report as report_mod
from lerobot_embodied_eval.sequential import A_BETTER, B_BETTER

from lerobot_embodied.args import CliError
from lerobot_embodied.compare import a_is_worse, parse_args, run_compare
from lerobot_embodied.rollouts.backends import split_backend_args


def _check_compare_layouts(tokens: list[str]) -> None:
    """Refuse a compare arm trained on another observation layout than the env, before any rollout."""
    from lerobot_embodied.compare import parse_args
    from lerobot_embodied.obs_layout import check_policy_on_env
    from lerobot_embodied.rollouts.backends import split_backend_args

    try:
        # backend= / workers= / ray_address= are the rollouts' keys (compare_main takes them out itself)
        args = parse_args(split_backend_args(tokens)[0])
    except (Exception, SystemExit):  # malformed arguments: compare itself reports them, with its own message
        return
    for arm in (args.policy_a, args.policy_b):
        check_policy_on_env(arm, args.env)


def main(tokens: list[str]) -> int:
    """``lerobot compare ...`` (the eval harness); ``rerun=DIR`` also logs one seeded rollout of each arm."""
    rerun_dir = None
    rest = []
    for tok in tokens:
        if tok.lstrip("-").startswith("rerun="):
            rerun_dir = tok.split("=", 1)[1]
        else:
            rest.append(tok)
            if tok.startswith(("policy_a=", "policy_b=")):  # a corrupt cached blob: an error
                from lerobot_embodied.hub import verify_cached_policy

                verify_cached_policy(tok.split("=", 1)[1])
    _check_compare_layouts(rest)
    code = compare_main(rest)
    if rerun_dir is None or code not in (0, 1):
        return code
    from pathlib import Path

    from lerobot_embodied.compare import parse_args
    from lerobot_embodied.rollouts.backends import split_backend_args
    from lerobot_embodied.viz import record_rollout

    args = parse_args(split_backend_args(rest)[0])
    env_cfg = args.env
    for arm in ("policy_a", "policy_b"):
        path = Path(rerun_dir) / f"{arm}.rrd"
        rec = record_rollout(getattr(args, arm), env_cfg, seed=args.seed, save=path)
        print(f"Rerun: {arm} seed {args.seed}: {rec.steps} steps, success={rec.success} -> {path}")
    return code


def compare_main(argv: list[str]) -> int:
    """Entry point for ``lerobot compare``; ``argv`` are the raw ``key=value`` tokens after ``compare``.

    Returns 0 on success, 1 with ``fail_if_worse`` when policy_a is significantly worse, 2 on bad input.
    """
    try:
        argv, backend = split_backend_args(list(argv))  # backend=ray workers=N ray_address=... (rollouts)
        args = parse_args(argv)
    except SystemExit as e:  # --help: every key with its default
        return e.code if isinstance(e.code, int) else 0
    except CliError as e:
        print(f"lerobot compare: error: {e}", file=sys.stderr)
        return 2
    try:
        an, test, out = run_compare(args, backend=backend)
    except CliError as e:
        print(f"lerobot compare: error: {e}", file=sys.stderr)
        return 2
    if test is not None:
        pairs = test.n_pairs
        word = {A_BETTER: "policy_a is better", B_BETTER: "policy_b is better"}.get(
            test.decision, test.decision
        )
        print(f"sequential verdict after {pairs} pairs: {word} (S={test.s:+d}, {test.discordant} discordant)")
    for c in an.comparisons:  # the sequential decision is the valid one when the test ran
        print(report_mod.verdict(c, an.level, test.to_dict() if test is not None else None))
    for task, fl in an.floors.items():
        beyond = ", ".join(f"{pol} {k}/{fl['trials'] - fl['solved']}" for pol, k in fl["beyond"].items())
        print(f"do-nothing floor ({task}): {fl['solved']}/{fl['trials']} of the paired seeds start solved; "
              f"successes beyond it: {beyond}")  # fmt: skip
    print(f"report: {out / 'report.md'}")
    if args.fail_if_worse and a_is_worse(an, test, args.alpha):
        print("policy_a is significantly worse than policy_b (--fail-if-worse)", file=sys.stderr)
        return 1
    return 0
