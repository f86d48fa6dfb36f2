"""``lerobot eval ...``: LeRobot's lerobot-eval on a registered env, the do-nothing floor of the suite's envs, and
``rerun=out.rrd`` (one rollout logged to Rerun); ``backend=serial|ray workers=N`` runs seeded, independent episodes
(:mod:`lerobot_embodied.rollouts.evaluate`) instead of lerobot-eval."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from lerobot_embodied.args import CliError, flag_value, has_flag, split_own, translate_args
from lerobot_embodied.commands.common import check_types, env_config_from_flags, run_lerobot_script


@dataclass
class EvalOptions:
    """The front door's own keys of ``lerobot eval`` (everything else is lerobot-eval's)."""

    # Also log one rollout to this Rerun recording (.rrd).
    rerun: str | None = None
    # Open the Rerun viewer for it (also written rerun.spawn=true).
    rerun_spawn: bool = False
    # The recorded rollout's env seed (also written rerun.seed=N; default: the eval seed).
    rerun_seed: int | None = None


RERUN_ALIASES = {"rerun.spawn": "rerun_spawn", "rerun.seed": "rerun_seed"}


def eval_flags(tokens: list[str]) -> list[str]:
    """The lerobot-eval flags for ``lerobot eval`` tokens (synchronous vector envs unless asked otherwise)."""
    flags = translate_args(tokens)
    if not has_flag(flags, "eval.use_async_envs"):
        # Async workers each re-import torch (~70 s on 2 cores); the embedded tasks are cheap to step in-process.
        flags.append("--eval.use_async_envs=false")
    return flags


def main(tokens: list[str]) -> int:
    """``lerobot eval ...`` -> LeRobot's lerobot-eval; ``rerun=out.rrd`` also logs one rollout to Rerun."""
    from lerobot_embodied.plugins import register_plugins

    rerun, tokens = split_own(EvalOptions, tokens, command="eval", aliases=RERUN_ALIASES)
    # Rollout backends (lerobot_embodied.rollouts): backend=serial|ray workers=N ray_address=...; without
    # backend= this is lerobot-eval, unchanged.
    from lerobot_embodied.rollouts.backends import split_backend_args

    tokens, backend = split_backend_args(tokens)
    flags = eval_flags(tokens)
    register_plugins()
    if not any(f in ("-h", "--help") for f in flags):
        check_types(flags)
        n = flag_value(flags, "eval.n_episodes")
        if n is not None and (not n.isdigit() or int(n) < 1):
            raise CliError(f"eval.n_episodes must be a positive integer; got {n!r}. E.g. eval.n_episodes=50.")
        from lerobot_embodied.loading import check_policy_folder

        check_policy_folder(flag_value(flags, "policy.path"))
        out = flag_value(flags, "output_dir")
        if out is not None:
            from lerobot_embodied.durable import check_output_folder

            # lerobot-eval would replace a user's eval_info.json and videos/
            check_output_folder(out, "eval", hint="output_dir=NEW_DIR")
        if flag_value(flags, "env.type") is not None:
            from lerobot_embodied.obs_layout import check_policy_on_env

            check_policy_on_env(flag_value(flags, "policy.path"), env_config_from_flags(flags))
        from lerobot_embodied.hub import verify_cached_policy

        # a corrupt cached blob is an error, not other weights
        verify_cached_policy(flag_value(flags, "policy.path"))
    from lerobot_embodied import floors

    started = floors.now()
    floor = None  # the do-nothing floor, stepped in a forked process while lerobot-eval runs (suite envs)
    if backend.kind is not None:  # seeded episodes on this process or Ray workers; prints its own floor line
        if flag_value(flags, "env.type") is None:
            raise CliError(f"backend={backend.kind} needs env=<type>, e.g. env=fetch env.task=FetchPush-v4.")
        code = eval_main(flags, backend, env_config_from_flags(flags))
    else:
        if flag_value(flags, "output_dir") is not None:
            from lerobot_embodied.durable import claim

            claim(flag_value(flags, "output_dir"), "eval")  # the checks passed: the folder is this command's
        if flag_value(flags, "env.type") in floors.SUITE_ENV_TYPES and not any(
            f in ("-h", "--help") for f in flags
        ):
            n, first = int(flag_value(flags, "eval.n_episodes") or 50), int(flag_value(flags, "seed") or 1000)
            floor = floors.floor_in_background(env_config_from_flags(flags), range(first, first + n))
        code = run_lerobot_script("lerobot-eval", "lerobot.scripts.lerobot_eval", flags)
    lerobot_eval_ok = backend.kind is None and code == 0
    if lerobot_eval_ok and flag_value(flags, "env.type") in floors.SUITE_ENV_TYPES:  # ours: the floor too
        info = floors.find_eval_info(flag_value(flags, "output_dir"), started)
        if info is not None:
            seed = int(flag_value(flags, "seed") or 1000)  # lerobot-eval's default seed
            known = floor() if floor is not None else None
            print(floors.eval_floor_line(info, env_config_from_flags(flags), seed, floor=known, save=True))
    if code != 0 or not (rerun.rerun or rerun.rerun_spawn):
        return code
    from lerobot_embodied.viz import record_rollout

    policy_path = flag_value(flags, "policy.path")
    if policy_path is None or flag_value(flags, "env.type") is None:
        raise CliError("rerun= needs policy.path=... and env=... to replay a rollout.")
    seed = rerun.rerun_seed if rerun.rerun_seed is not None else int(flag_value(flags, "seed") or 1000)
    spawn = rerun.rerun_spawn
    record = record_rollout(policy_path, env_config_from_flags(flags), seed=seed,
                            save=rerun.rerun or None, spawn=spawn)  # fmt: skip
    print(
        f"Rerun: logged 1 rollout (seed {seed}, {record.steps} steps, success={record.success}, "
        f"{record.plans} planned chunks)" + (f" to {record.path}" if record.path else "")
    )
    return 0


def eval_main(flags: list[str], backend, env_cfg, *, log=print) -> int:
    """``lerobot eval backend=...``: :func:`lerobot_embodied.rollouts.evaluate.run_eval` from translated lerobot-eval
    ``flags`` (``backend``: a ``BackendOptions``); exit status."""
    from lerobot_embodied.rollouts.backends import BackendError
    from lerobot_embodied.rollouts.evaluate import SUPPORTED, run_eval

    unsupported = sorted(
        {f.lstrip("-").split("=", 1)[0] for f in flags if f.startswith("--") and not f.startswith("--env.")}
        - set(SUPPORTED)
    )
    if unsupported:
        raise BackendError(
            f"backend={backend.kind} runs one seeded episode at a time and takes policy.path=, env.*, eval.n_episodes=, "
            f"seed=, output_dir= and policy.device=; drop {', '.join(unsupported)} (or drop backend= for lerobot-eval)."
        )
    policy = flag_value(flags, "policy.path")
    if not policy:
        raise BackendError(f"backend={backend.kind} needs policy.path=DIR_OR_ID (the policy to evaluate).")
    n = flag_value(flags, "eval.n_episodes") or "50"  # lerobot-eval's default
    if not n.isdigit() or int(n) < 1:
        raise BackendError(f"eval.n_episodes must be a positive integer; got {n!r}. E.g. eval.n_episodes=50.")
    seed = flag_value(flags, "seed") or "1000"  # lerobot-eval's default
    if not seed.isdigit():
        raise BackendError(f"seed must be a non-negative integer (the first episode's seed); got {seed!r}.")
    out = flag_value(flags, "output_dir") or f"outputs/eval/{time.strftime('%Y%m%d_%H%M%S')}_{backend.kind}"
    run_eval(
        policy,
        env_cfg,
        backend=backend,
        n_episodes=int(n),
        seed=int(seed),
        out=Path(out),
        device=flag_value(flags, "policy.device"),
        env_flags=[f for f in flags if f.startswith("--env.")],
        log=log,
    )
    return 0
