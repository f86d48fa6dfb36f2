"""``lerobot dagger ...``: DAgger rounds around any LeRobot policy with a simulated expert.

Usage::

    lerobot dagger env=fetch env.task=FetchPush-v4 policy.learner.type=rh_diffusion rounds=3 \
        episodes_per_round=20 beta=exp:0.7 steps_per_round=2000 eval_episodes=50 \
        repo_id=local/fetch_push_dagger out=DIR [root=DIR] [resume=true] [variant=hg_dagger hg_threshold=0.5] \
        [backend=serial|ray workers=N ray_address=HOST:PORT]

``env=X`` means ``--env.type=X``; ``policy.learner.type=X`` trains the ``dagger`` wrapper around learner X
(``--policy.type=dagger`` is implied; ``policy.learner.<field>=...`` sets learner fields); ``policy=X`` trains a
bare X instead. Every other ``key=value`` is a field of :class:`~lerobot_embodied.dagger.config.DaggerRunConfig`
(``lerobot dagger --help`` lists them). Prints one line per round and writes ``out/rounds.json``,
``out/learning_curve.png`` and ``out/checkpoints/round_<i>/pretrained_model``. ``backend=ray workers=N`` collects
each round's episodes on Ray workers (:mod:`lerobot_embodied.dagger.parallel`); this process still writes the
dataset, trains and evaluates.
"""

from __future__ import annotations

import logging
import sys

TELEOPERATOR_MODULES = ("keyboard", "gamepad", "so_leader", "koch_leader")


def _register_teleoperators() -> None:
    """Import LeRobot's teleoperator modules so their configs are ``teleop.type=`` choices (as lerobot-record does)."""
    import contextlib
    import importlib

    for name in TELEOPERATOR_MODULES:
        with contextlib.suppress(ImportError):  # an optional device library is missing: not offered
            importlib.import_module(f"lerobot.teleoperators.{name}")


def dagger_config(tokens: list[str]):
    """Parse ``dagger`` tokens into a :class:`DaggerRunConfig` (raises CliError on a malformed token)."""
    from lerobot_embodied.args import CliError, flag_value, has_flag, parse_flags, translate_args
    from lerobot_embodied.dagger.config import DaggerRunConfig
    from lerobot_embodied.plugins import register_plugins, validate_choice, validate_env_task

    flags = translate_args(tokens)
    register_plugins()
    wants_help = any(f in ("-h", "--help") for f in flags)
    if has_flag(flags, "policy.learner.type") and not has_flag(flags, "policy.type"):
        flags.insert(0, "--policy.type=dagger")
    if not wants_help:
        env_type = flag_value(flags, "env.type")
        if env_type is None:
            raise CliError("dagger needs env=<type>, e.g. env=fetch env.task=FetchPush-v4.")
        validate_choice("env", env_type)
        task = flag_value(flags, "env.task")
        if task is not None:
            validate_env_task(env_type, task)
        policy_type = flag_value(flags, "policy.type")
        if policy_type is None:
            raise CliError(
                "dagger needs a learner: policy.learner.type=<type> (e.g. rh_diffusion, act, diffusion)."
            )
        validate_choice("policy", policy_type)
        learner_type = flag_value(flags, "policy.learner.type")
        if learner_type is not None:
            validate_choice("policy", learner_type)
            if learner_type == "dagger":
                raise CliError("policy.learner.type cannot be dagger; name the policy DAgger should train.")
        elif policy_type == "dagger":
            raise CliError("policy=dagger needs policy.learner.type=<type> (the policy DAgger should train).")
    if wants_help or any(f.startswith("--teleop.") for f in flags):
        _register_teleoperators()
    cfg = parse_flags(DaggerRunConfig, flags, command="dagger")
    cfg.policy.device = cfg.device
    if hasattr(cfg.policy, "sync_learner"):
        cfg.policy.sync_learner()
    return cfg


def _print_round(rec: dict) -> None:
    print(
        f"round {rec['round']}: beta={rec['beta']:.3f} episodes={rec['episodes']} "
        f"expert_labels_total={rec['expert_labels_total']} "
        f"expert_labels_spent_total={rec.get('expert_labels_spent_total', rec['expert_labels_total'])} success={rec['success_rate']:.3f} "
        f"[{rec['ci_low']:.3f}, {rec['ci_high']:.3f}] ({rec['eval_episodes']} episodes) "
        f"collect {rec['seconds']['collect']:.1f}s train {rec['seconds']['train']:.1f}s "
        f"eval {rec['seconds']['eval']:.1f}s",
        flush=True,
    )


def main(argv: list[str]) -> int:
    """Entry point of ``lerobot dagger``; returns the exit status (0 done, 1 a run error, 2 a usage error)."""
    from lerobot_embodied.args import CliError
    from lerobot_embodied.dagger.config import DaggerRunError
    from lerobot_embodied.dagger.loop import run_dagger
    from lerobot_embodied.dagger.mixing import ExpertError
    from lerobot_embodied.dagger.parallel import BackendRefusedError
    from lerobot_embodied.dagger.schedules import ScheduleError
    from lerobot_embodied.rollouts.backends import split_backend_args

    logging.getLogger("lerobot").setLevel(logging.WARNING)
    try:
        # backend=serial|ray workers=N ray_address=...: the rollouts' keys (lerobot_embodied.rollouts)
        argv, backend = split_backend_args(list(argv))
        cfg = dagger_config(argv)
    except SystemExit as e:  # draccus: --help or a parse error
        return e.code if isinstance(e.code, int) else 0
    except (CliError, ScheduleError, ValueError) as e:
        print(f"lerobot dagger: {e}", file=sys.stderr)
        return 2
    try:
        records = run_dagger(cfg, on_round=_print_round, backend=backend)
    except (DaggerRunError, ScheduleError, BackendRefusedError) as e:
        print(f"lerobot dagger: {e}", file=sys.stderr)
        return 2
    except ExpertError as e:
        print(f"lerobot dagger: expert error: {e}", file=sys.stderr)
        return 1
    last = records[-1] if records else None
    if last is not None:
        print(f"done: {len(records)} rounds in {cfg.out} (rounds.json, learning_curve.png, checkpoints/)")
    return 0
