"""What several commands share: the type checks of ``policy=`` / ``env=`` and running one of LeRobot's scripts."""

from __future__ import annotations

import importlib
import sys

from lerobot_embodied.args import flag_value


def check_types(flags: list[str]) -> None:
    """Fail early, with the available names, on an unknown policy/env type or task."""
    from lerobot_embodied.plugins import validate_choice, validate_env_task

    policy_type = flag_value(flags, "policy.type")
    if policy_type is not None:
        validate_choice("policy", policy_type)
    env_type = flag_value(flags, "env.type")
    if env_type is not None:
        validate_choice("env", env_type)
        task = flag_value(flags, "env.task")
        if task is not None:
            validate_env_task(env_type, task)


def env_config_from_flags(flags: list[str]):
    """The EnvConfig that ``--env.*`` flags describe, parsed by draccus exactly as lerobot-eval parses it."""
    import draccus

    from lerobot_embodied.record import EnvOnly

    return draccus.parse(EnvOnly, args=[f for f in flags if f.startswith("--env.")]).env


def run_lerobot_script(prog: str, module: str, flags: list[str], *, entry: str = "main") -> int:
    """Run the script ``module.<entry>()`` (LeRobot's ``main``) as if called as ``prog *flags``; its exit status."""
    mod = importlib.import_module(module)
    saved = sys.argv
    sys.argv = [prog, *flags]
    try:
        getattr(mod, entry)()
    except SystemExit as e:  # draccus exits on --help and on parse errors
        code = e.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    finally:
        sys.argv = saved
    return 0
