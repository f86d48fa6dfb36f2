"""The ``lerobot`` front door: one command with subcommands beside LeRobot's ``lerobot-*`` scripts.

Usage::

    lerobot train policy=act env=fetch dataset.repo_id=local/fetch_push dataset.root=DIR steps=200
    lerobot eval policy.path=OUT/checkpoints/last/pretrained_model env=fetch eval.n_episodes=10
    lerobot record-demos env=fetch env.task=FetchPush-v4 episodes=100 repo_id=local/fetch_push root=DIR
    lerobot info
    lerobot stats ci 42 50 --method wilson
    lerobot compare policy_a=DIR policy_b=DIR env=fetch trials=100

``train`` and ``eval`` run LeRobot's own ``lerobot-train`` / ``lerobot-eval`` in this process after registering
the installed plugins; ``key=value`` arguments are translated by :func:`lerobot_embodied.args.translate_args`.
"""

from __future__ import annotations

import importlib
import logging
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass

from lerobot_embodied.args import CliError, flag_value, has_flag, split_own, translate_args

USAGE = """usage: lerobot <command> [key=value ...] [--native-flag=value ...]

commands (--debug, or LEROBOT_EMBODIED_DEBUG=1: a traceback instead of a one-line error):
  train          LeRobot's training loop (lerobot-train); policy=X env=X a.b=c
  eval           LeRobot's evaluation (lerobot-eval) on a registered env; backend=ray workers=N: on Ray
  record-demos   roll out a task's scripted expert into a LeRobotDataset
  info           list the plugin policy and env types with distribution and version
  stats          statistics for success rates: ci, compare, plan, report
  compare        a paired, seeded A/B evaluation of two policies with a report
  push           push a trained policy to the Hub-style local cache (from_pretrained("org/name") offline)
  pull           resolve / copy a pushed policy (--revision R, --to DIR)
  hub            ls [org/name] | rm org/name [--revision R] | verify [org/name] | gc
  tokenizer      action tokenizers: fit | report (uniform, quantile, rvq, fast)
  dagger         DAgger rounds around any LeRobot policy with a scripted expert
  experiment     compounding | multimodality | ensembling | randomization: a report with a plot each
  view           a dataset episode in Rerun: dataset.repo_id=R dataset.root=DIR episode=N save=out.rrd;
                 a saved recording in Rerun's web viewer: rrd=rollout.rrd web=true
  demo           the main job end to end: demos, BC vs DAgger, compare, push, reload, Rerun, report.md

`lerobot <command> --help` shows the options of one command."""


def _check_types(flags: list[str]) -> None:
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


def _check_policy_config(flags: list[str]) -> None:
    """Build the ``--policy.*`` config on its own, so its ``__post_init__`` message reaches the user.

    lerobot-train parses ``policy`` as an optional choice; draccus then reports a config's own ``ValueError``
    ("Lower --policy.n_action_steps or raise --policy.horizon") only as "Couldn't instantiate class". Parsed as a
    plain choice, the ``ValueError`` stays the ``ParsingError``'s cause and the front door's handler shows it.
    Anything else draccus objects to is left for lerobot-train to report in its own words.
    """
    import dataclasses

    import draccus
    from draccus.utils import DraccusException
    from lerobot.configs.policies import PreTrainedConfig

    if flag_value(flags, "policy.type") is None or has_flag(flags, "policy.path"):
        return
    policy_only = dataclasses.make_dataclass("PolicyOnly", [("policy", PreTrainedConfig)])
    try:
        draccus.parse(policy_only, args=[f for f in flags if f.startswith("--policy.")], exit_on_error=False)
    except DraccusException as e:
        if _root_cause(e) is not e:  # the config's own check failed: that is the message
            raise


def _run_lerobot_script(prog: str, module: str, flags: list[str]) -> int:
    """Run LeRobot's script ``module.main()`` as if called as ``prog *flags``; return its exit status."""
    mod = importlib.import_module(module)
    saved = sys.argv
    sys.argv = [prog, *flags]
    try:
        mod.main()
    except SystemExit as e:  # draccus exits on --help and on parse errors
        code = e.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    finally:
        sys.argv = saved
    return 0


# The suite's small policies (well under 10 M parameters): on a CPU one torch thread is fastest for them, since
# intra-op threads buy nothing at their sizes and lose most of the time to synchronisation whenever another process
# competes for the cores (400 steps: 40 s with 2 threads under load, 7 s with 1); and LeRobot's default batch of 8
# gives them too few samples per step, so `lerobot train` uses SMALL_POLICY_BATCH unless batch_size= is given.
SMALL_POLICIES = frozenset({"rh_diffusion", "mlp"})
SMALL_POLICY_BATCH = 64


@dataclass
class TrainOptions:
    """The front door's own keys of ``lerobot train`` (everything else is lerobot-train's)."""

    # torch intra-op threads of the training process (default: 1 for the suite's small policies on CPU).
    threads: int | None = None
    # The in-memory data path: auto (when the dataset fits and the config is one it reproduces), true or false.
    fast_data: str = "auto"
    # none (this process) or accelerate (num_processes ranks).
    launcher: str = "none"
    # Ranks under launcher=accelerate.
    num_processes: int = 1

    def __post_init__(self) -> None:
        if self.threads is not None and self.threads < 1:
            raise CliError(
                f"threads must be a positive integer (torch threads); got {self.threads}. E.g. threads=1."
            )
        if self.fast_data not in ("true", "false", "auto"):
            raise CliError(f"fast_data must be true, false or auto; got {self.fast_data!r}.")
        if self.launcher not in ("accelerate", "none"):
            raise CliError(
                f"launcher must be accelerate or none; got {self.launcher!r}. E.g. launcher=accelerate."
            )
        if self.num_processes < 1:
            raise CliError(
                f"num_processes must be a positive integer; got {self.num_processes}. E.g. num_processes=2."
            )
        if self.num_processes > 1 and self.launcher == "none":
            raise CliError(
                f"num_processes={self.num_processes} needs launcher=accelerate (one process trains without a launcher)."
            )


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


def train_threads(flags: list[str], threads: int | None) -> int | None:
    """Torch threads for a training run: ``threads=``, else 1 for a small policy on CPU, else torch's default.

    ``OMP_NUM_THREADS`` in the environment counts as a choice the user made (None: leave torch as it is).
    """
    import os

    if threads is not None:
        return threads
    if os.environ.get("OMP_NUM_THREADS"):
        return None
    small = flag_value(flags, "policy.type") in SMALL_POLICIES
    on_cpu = flag_value(flags, "policy.device") in (None, "cpu")
    return 1 if small and on_cpu else None


def train_flags(tokens: list[str]) -> list[str]:
    """The lerobot-train flags for ``lerobot train`` tokens, with offline-friendly defaults added.

    For the suite's small policies (``SMALL_POLICIES``) the batch defaults to ``SMALL_POLICY_BATCH``.
    """
    flags = translate_args(tokens)
    if (has_flag(flags, "policy.type") or has_flag(flags, "policy.path")) and not has_flag(
        flags, "policy.push_to_hub"
    ):
        flags.append("--policy.push_to_hub=false")
    if flag_value(flags, "policy.type") in SMALL_POLICIES and not has_flag(flags, "batch_size"):
        flags.append(f"--batch_size={SMALL_POLICY_BATCH}")
    if not has_flag(flags, "wandb.enable"):
        flags.append("--wandb.enable=false")
    return flags


def eval_flags(tokens: list[str]) -> list[str]:
    """The lerobot-eval flags for ``lerobot eval`` tokens (synchronous vector envs unless asked otherwise)."""
    flags = translate_args(tokens)
    if not has_flag(flags, "eval.use_async_envs"):
        # Async workers each re-import torch (~70 s on 2 cores); the embedded tasks are cheap to step in-process.
        flags.append("--eval.use_async_envs=false")
    return flags


def launch_command(flags: list[str], num_processes: int, *, gpus: int) -> list[str]:
    """The multi-process ``lerobot-train`` command ``lerobot train launcher=accelerate`` runs.

    With at least ``num_processes`` CUDA devices: ``accelerate launch --multi_gpu --num_processes N -m
    lerobot.scripts.lerobot_train FLAGS``. On CPU, accelerate's multi-CPU mode needs MPI, so the same script runs
    under PyTorch's own launcher (``python -m torch.distributed.run --nproc_per_node N``), whose environment
    LeRobot's ``Accelerator`` picks up (DDP over gloo). The fast data path is single-process: multi-process runs
    go through lerobot-train's own data path, whose sampler gives each rank its shard.
    """
    script = ["-m", "lerobot.scripts.lerobot_train", *flags]
    if gpus >= num_processes:
        return [sys.executable, "-m", "accelerate.commands.launch", "--multi_gpu",
                "--num_processes", str(num_processes), *script]  # fmt: skip
    return [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", str(num_processes),
            *script]  # fmt: skip


def _dataset_fits_in_memory(flags: list[str]) -> bool:
    """True when the flags' local dataset can train on the fast path (numeric features, images that fit)."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    from lerobot_embodied.fast_data import in_memory_blockers

    repo_id, root = flag_value(flags, "dataset.repo_id"), flag_value(flags, "dataset.root")
    if repo_id is None:
        return False
    try:
        meta = LeRobotDatasetMetadata(repo_id, root=root)
    except Exception:  # not local (yet): let lerobot-train resolve it
        return False
    return not in_memory_blockers(meta.features, meta.total_frames)


def train_output(flags: list[str]) -> list[str]:
    """Apply the output-folder rule to ``lerobot train output_dir=`` before lerobot-train starts; return the flags.

    lerobot-train writes only into a new folder (any existing ``output_dir`` without ``resume=true`` is its
    ``FileExistsError``, after the dataset has loaded), and ``resume=true`` needs ``config_path=``. Here: an empty
    ``output_dir`` is removed (nothing to lose; lerobot-train creates it again); one holding a training run is
    refused naming ``resume=true``; any other is the user's and is refused; a parent that cannot be written is
    named before any training step; and ``resume=true`` without ``config_path=`` resumes the run's last checkpoint.
    """
    import os
    from pathlib import Path

    from lerobot_embodied.durable import check_output_folder

    value = flag_value(flags, "output_dir")
    if value is None:
        return flags
    out = Path(value)
    last = out / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    if (flag_value(flags, "resume") or "false").lower() == "true":
        if has_flag(flags, "config_path"):
            return flags
        if not last.is_file():
            raise CliError(
                f"resume=true: output_dir={out} holds no checkpoint to resume (no checkpoints/last/pretrained_model/"
                "train_config.json: the run stopped before its first checkpoint, see save_freq=); start again "
                "with a new output_dir=NEW_DIR, or remove that folder yourself."
            )
        return [*flags, f"--config_path={last}"]
    if out.is_dir() and not out.is_symlink():
        if not any(out.iterdir()):
            out.rmdir()  # an empty folder holds nothing to lose; lerobot-train refuses any existing one
            return flags
        if (out / "checkpoints").is_dir():
            raise CliError(
                f"output_dir={out} already holds a training run; pass resume=true to continue it from its last "
                "checkpoint, or give a new output_dir=NEW_DIR."
            )
    check_output_folder(out, "train", hint="output_dir=NEW_DIR")
    parent = next(p for p in out.absolute().parents if p.exists())
    if not os.access(parent, os.W_OK):
        raise CliError(f"output_dir={out}: {parent} is not writable; give a path you can write to.")
    return flags


def cmd_train(tokens: list[str]) -> int:
    """``lerobot train ...`` -> LeRobot's training loop.

    ``fast_data=auto`` (default) trains datasets that fit in memory (numeric features, camera images under
    :data:`lerobot_embodied.fast_data.MAX_IMAGE_BYTES`) through :mod:`lerobot_embodied.fast_data`
    (in-memory windows, LeRobot's own step and checkpoints) and everything else through lerobot-train itself.
    """
    from lerobot_embodied.plugins import register_plugins

    own, tokens = split_own(TrainOptions, tokens, command="train")
    fast, threads, num_processes = own.fast_data, own.threads, own.num_processes
    launcher = None if own.launcher == "none" else own.launcher
    flags = train_flags(tokens)
    register_plugins()
    helping = any(f in ("-h", "--help") for f in flags)
    if not helping:
        _check_types(flags)
        _check_policy_config(flags)
        flags = train_output(flags)
        steps = flag_value(flags, "steps")
        if steps is not None and (not steps.isdigit() or int(steps) < 1):
            raise CliError(
                f"steps must be a positive integer (training steps); got {steps!r}. E.g. steps=5000."
            )
        if flag_value(flags, "env.type") is not None:
            from lerobot_embodied.obs_layout import check_dataset_on_env

            check_dataset_on_env(flag_value(flags, "dataset.root"), _env_config_from_flags(flags))
        n = train_threads(flags, threads)
        if n is not None:
            import torch

            torch.set_num_threads(n)
    if launcher is not None and not helping:
        import subprocess

        import torch

        if fast == "true":
            raise CliError(
                "fast_data=true trains in one process; drop it (or fast_data=false) with launcher=."
            )
        cmd = launch_command(flags, num_processes, gpus=torch.cuda.device_count())
        env = {**os.environ, "OMP_NUM_THREADS": str(train_threads(flags, threads) or os.environ.get(
            "OMP_NUM_THREADS", "1"))}  # fmt: skip
        return subprocess.run(cmd, env=env).returncode
    if not helping and fast != "false":
        use_fast = fast == "true" or _dataset_fits_in_memory(flags)
        if use_fast:
            return _run_lerobot_script("lerobot-train", "lerobot_embodied.fast_data", flags)
    return _run_lerobot_script("lerobot-train", "lerobot.scripts.lerobot_train", flags)


def _env_config_from_flags(flags: list[str]):
    """The EnvConfig that ``--env.*`` flags describe, parsed by draccus exactly as lerobot-eval parses it."""
    import draccus

    from lerobot_embodied.record import EnvOnly

    return draccus.parse(EnvOnly, args=[f for f in flags if f.startswith("--env.")]).env


def cmd_eval(tokens: list[str]) -> int:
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
        _check_types(flags)
        n = flag_value(flags, "eval.n_episodes")
        if n is not None and (not n.isdigit() or int(n) < 1):
            raise CliError(f"eval.n_episodes must be a positive integer; got {n!r}. E.g. eval.n_episodes=50.")
        from lerobot_embodied.loading import check_policy_folder

        check_policy_folder(flag_value(flags, "policy.path"))
        out = flag_value(flags, "output_dir")
        if out is not None:
            from lerobot_embodied.durable import check_output_folder

            check_output_folder(
                out, "eval", hint="output_dir=NEW_DIR"
            )  # lerobot-eval would replace its files
        if flag_value(flags, "env.type") is not None:
            from lerobot_embodied.obs_layout import check_policy_on_env

            check_policy_on_env(flag_value(flags, "policy.path"), _env_config_from_flags(flags))
        from lerobot_embodied.hub import verify_cached_policy

        # a corrupt cached blob is an error, not other weights
        verify_cached_policy(flag_value(flags, "policy.path"))
    from lerobot_embodied import floors

    started = floors.now()
    if backend.kind is not None:  # seeded episodes on this process or Ray workers; prints its own floor line
        from lerobot_embodied.rollouts.evaluate import eval_main

        if flag_value(flags, "env.type") is None:
            raise CliError(f"backend={backend.kind} needs env=<type>, e.g. env=fetch env.task=FetchPush-v4.")
        code = eval_main(flags, backend, _env_config_from_flags(flags))
    else:
        if flag_value(flags, "output_dir") is not None:
            from lerobot_embodied.durable import claim

            claim(flag_value(flags, "output_dir"), "eval")  # the checks passed: the folder is this command's
        code = _run_lerobot_script("lerobot-eval", "lerobot.scripts.lerobot_eval", flags)
    lerobot_eval_ok = backend.kind is None and code == 0
    if lerobot_eval_ok and flag_value(flags, "env.type") in floors.SUITE_ENV_TYPES:  # ours: the floor too
        info = floors.find_eval_info(flag_value(flags, "output_dir"), started)
        if info is not None:
            seed = int(flag_value(flags, "seed") or 1000)  # lerobot-eval's default seed
            print(floors.eval_floor_line(info, _env_config_from_flags(flags), seed))
    if code != 0 or not (rerun.rerun or rerun.rerun_spawn):
        return code
    from lerobot_embodied.viz import record_rollout

    policy_path = flag_value(flags, "policy.path")
    if policy_path is None or flag_value(flags, "env.type") is None:
        raise CliError("rerun= needs policy.path=... and env=... to replay a rollout.")
    seed = rerun.rerun_seed if rerun.rerun_seed is not None else int(flag_value(flags, "seed") or 1000)
    spawn = rerun.rerun_spawn
    record = record_rollout(policy_path, _env_config_from_flags(flags), seed=seed,
                            save=rerun.rerun or None, spawn=spawn)  # fmt: skip
    print(
        f"Rerun: logged 1 rollout (seed {seed}, {record.steps} steps, success={record.success}, "
        f"{record.plans} planned chunks)" + (f" to {record.path}" if record.path else "")
    )
    return 0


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


def cmd_compare(tokens: list[str]) -> int:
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
    code = _lazy("lerobot_embodied.compare:compare_main")(rest)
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


def cmd_info(tokens: list[str]) -> int:
    """``lerobot info [--all]``: the plugin policy and env types (``--all``: LeRobot's built-ins too).

    Without ``--all`` the types are read from the plugins' source (:func:`~lerobot_embodied.plugins.declared_types`),
    so nothing of LeRobot's is imported; ``--all`` asks LeRobot's registries after importing everything.
    """
    from lerobot_embodied.plugins import declared_types, registered_types

    if any(t not in ("--all",) for t in tokens):
        raise CliError(f"`lerobot info` takes only --all (built-in types too); got {tokens}.")
    rows = registered_types(include_builtin=True) if "--all" in tokens else declared_types()
    header = ("kind", "type", "distribution", "version")
    table = [header] + [(r.kind, r.name, r.distribution, r.version) for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    for row in table:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip())
    return 0


def _lazy(target: str) -> Callable[[list[str]], int]:
    """A subcommand implemented elsewhere as ``module:function(argv) -> int``, imported on use."""

    def run(tokens: list[str]) -> int:
        module, func = target.split(":")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as e:
            raise CliError(
                f"This command needs {module.split('.')[0]!r}, which is not installed ({e})."
            ) from e
        return int(getattr(mod, func)(tokens) or 0)

    return run


COMMANDS: dict[str, Callable[[list[str]], int]] = {
    "train": cmd_train,
    "eval": cmd_eval,
    "record-demos": _lazy("lerobot_embodied.record:main"),
    "info": cmd_info,
    "stats": _lazy("lerobot_embodied_eval.cli:main"),
    "compare": cmd_compare,
    "push": _lazy("lerobot_embodied.hub_cli:push_main"),
    "pull": _lazy("lerobot_embodied.hub_cli:pull_main"),
    "hub": _lazy("lerobot_embodied.hub_cli:hub_main"),
    "view": _lazy("lerobot_embodied.viz:view_main"),
    "demo": _lazy("lerobot_embodied.demo:main"),
    "tokenizer": _lazy("lerobot_embodied.tokenizer_cli:main"),
    "dagger": _lazy("lerobot_embodied.dagger.cli:main"),
    "experiment": _lazy("lerobot_embodied.experiments:main"),
}


class VideoBackendNotice(logging.Filter):
    """Collapse LeRobot's torchcodec warnings (a ~30-line FFmpeg loading traceback, repeated for every dataset and
    config built) into one line, said once per process: without FFmpeg, LeRobot decodes video with pyav, and the
    suite's state datasets decode no video at all. A user reads the traceback as a crash."""

    def __init__(self) -> None:
        super().__init__()
        self.said = False

    def filter(self, record: logging.LogRecord) -> bool:
        if "torchcodec" not in str(record.msg):
            return True
        if self.said:
            return False
        self.said = True
        record.msg = (
            "torchcodec cannot load FFmpeg on this machine: LeRobot decodes videos with pyav instead "
            "(state datasets decode none; install FFmpeg 4-8 to use torchcodec)"
        )
        record.args = ()
        return True


def quiet_video_backend_warnings() -> None:
    """Install :class:`VideoBackendNotice` on LeRobot's import-utils logger (idempotent)."""
    logger = logging.getLogger("lerobot.utils.import_utils")
    if not any(isinstance(f, VideoBackendNotice) for f in logger.filters):
        logger.addFilter(VideoBackendNotice())


# ----------------------------------------------------------------------------------------------------------------
# The front door's error handler: what a user can get wrong by typing is one line, never a traceback.

#: Keys whose value is a path the user typed (the first missing one is what a Hub lookup error is about).
PATH_KEYS = (
    "policy.path",
    "dataset.root",
    "policy_a",
    "policy_b",
    "root",
    "out",
    "output_dir",
    "--eval-info",
)


#: Keys naming a folder the command writes (absent until it runs: never "the missing path" of a lookup error).
OUTPUT_KEYS = ("out", "output_dir")
#: Keys naming a folder the command reads (a file there is the mistake).
FOLDER_KEYS = ("policy.path", "dataset.root", "policy_a", "policy_b")
#: LeRobot modules whose ValueError is about the arguments it was given (its configs' validation, env and device
#: choice), not a bug: shown as one line.
LEROBOT_INPUT_CHECKS = ("lerobot.configs", "lerobot.envs.factory", "lerobot.utils.device_utils")


def _debug_requested(argv: list[str]) -> tuple[list[str], bool]:
    """Take ``--debug`` out of ``argv``; debug is also on with ``LEROBOT_EMBODIED_DEBUG=1``."""
    import os

    rest = [a for a in argv if a != "--debug"]
    env = os.environ.get("LEROBOT_EMBODIED_DEBUG", "").lower() in ("1", "true", "yes")
    return rest, env or len(rest) != len(argv)


def _typed_paths(tokens: list[str]) -> list[tuple[str, str]]:
    """``(key, value)`` of every path-valued argument in ``tokens`` (``key=value`` or ``--key value``)."""
    out = []
    for i, tok in enumerate(tokens):
        key, sep, value = tok.lstrip("-").partition("=")
        if not sep and tok.startswith("--") and i + 1 < len(tokens):
            value = tokens[i + 1]
        typed_path = key in PATH_KEYS or f"--{key}" in PATH_KEYS or key.endswith((".path", ".root", "_path"))
        if typed_path and value:
            out.append((key, value))
    return out


def _malformed_json(tokens: list[str]) -> str | None:
    """The first typed ``.json`` file (or ``.json`` file directly inside a typed folder) that is not valid JSON."""
    import json
    from pathlib import Path

    for _, value in _typed_paths(tokens):
        path = Path(value)
        candidates = sorted(path.glob("*.json")) if path.is_dir() else [path]
        for f in candidates:
            if f.suffix == ".json" and f.is_file():
                try:
                    json.loads(f.read_text())
                except (ValueError, OSError):
                    return str(f)
    return None


def _draccus_key(e: BaseException) -> str | None:
    """The dotted key of the first draccus ``DecodingError`` in ``e``'s cause chain (``episodes``), if any."""
    import draccus.utils

    cur: BaseException | None = e
    for _ in range(32):
        if cur is None:
            return None
        if isinstance(cur, draccus.utils.DecodingError) and cur.key_path:
            return ".".join(map(str, cur.key_path))
        cur = cur.__cause__ or cur.__context__
    return None


def _root_cause(e: BaseException) -> BaseException:
    """The innermost non-draccus exception draccus wrapped (``Couldn't instantiate class`` hides a config's
    ``__post_init__`` message in ``__cause__``); ``e`` itself when there is none."""
    import draccus.utils

    seen = set()
    cur: BaseException | None = e
    found = e
    while cur is not None and id(cur) not in seen:
        seen.add(id(cur))
        if not isinstance(cur, draccus.utils.DraccusException):
            found = cur
            break
        cur = cur.__cause__ or cur.__context__
    return found


def user_error_message(e: BaseException, tokens: list[str]) -> str | None:
    """The one-line ``<what> (<value>): <fix>`` for an error a user's input caused, or None for a bug.

    Known: the suite's own errors (``ValueError`` subclasses raised with a message for the user), draccus
    parsing errors (with a config's own ``__post_init__`` message when draccus wrapped one), Hugging Face Hub
    validation and offline errors (naming the typed path that is missing), malformed JSON, unreadable
    safetensors files, and ``OSError`` on a path.
    """
    import json

    import draccus.utils

    def one_line(text: object) -> str:
        return " ".join(str(text).split())

    if isinstance(e, draccus.utils.DraccusException):
        inner = _root_cause(e)
        if inner is e:
            return f"invalid arguments ({one_line(e)}): see `lerobot <command> --help`"
        known = user_error_message(
            inner, tokens
        )  # a config's own check, a Hub error about a missing path, ...
        if known is not None:
            return known
        key = _draccus_key(e)
        what = f"invalid value for `{key}`" if key else "invalid configuration"
        return f"{what} ({one_line(inner)}): change the value it names"
    try:
        from huggingface_hub.errors import HFValidationError, LocalEntryNotFoundError, OfflineModeIsEnabled
    except ImportError:  # pragma: no cover - huggingface_hub is a LeRobot dependency
        hub_errors: tuple[type[BaseException], ...] = ()
    else:
        hub_errors = (HFValidationError, LocalEntryNotFoundError, OfflineModeIsEnabled)
    if hub_errors and isinstance(e, hub_errors):
        from pathlib import Path

        typed = [(k, v) for k, v in _typed_paths(tokens) if k not in OUTPUT_KEYS]
        files = [(k, v) for k, v in typed if k in FOLDER_KEYS and Path(v).is_file()]
        if files:
            key, value = files[0]
            return (
                f"{key} is a file, not a folder ({value}): give the folder it is in, or the folder you meant"
            )
        missing = [(k, v) for k, v in typed if not Path(v).exists()]
        if missing:
            key, value = missing[0]
            return (
                f"{key} does not exist ({value}): give an existing local folder, or an org/name pushed with "
                "`lerobot push` (see `lerobot hub ls`)"
            )
        return f"not found locally or on the Hub ({one_line(e)}): check the paths and repo ids you gave"
    if isinstance(e, json.JSONDecodeError):
        bad = _malformed_json(tokens)
        if bad is not None:
            return (
                f"malformed JSON in {bad} ({e.msg} at line {e.lineno}, column {e.colno}): the file is truncated "
                "or not JSON; rewrite it, or start again in a new folder"
            )
        return f"malformed JSON ({e.msg} at line {e.lineno}, column {e.colno}): the file is truncated or not JSON; rewrite it or give another"
    if type(e).__name__ == "SafetensorError":
        return f"unreadable model.safetensors ({one_line(e)}): the checkpoint is truncated or corrupt; save or push it again"
    if isinstance(e, FileExistsError) and not getattr(e, "filename", None):  # lerobot-train's own check
        out = next((v for k, v in _typed_paths(tokens) if k in OUTPUT_KEYS), None)
        where = f"output_dir {out} already exists" if out else one_line(e)
        return (
            f"{where}: pass resume=true to continue the run in it, or give a new output_dir=NEW_DIR "
            "(lerobot-train writes only into a new folder)"
        )
    if isinstance(e, FileNotFoundError) and not getattr(
        e, "filename", None
    ):  # LeRobot's "X not found in DIR"
        import re

        named = re.search(r"[\w.-]+\.(?:json|safetensors)\b", str(e))
        if named and named.group(0) in ("config.json", "model.safetensors"):
            return (
                f"{one_line(e)}: a policy folder holds config.json and model.safetensors (lerobot-train's "
                "checkpoints/last/pretrained_model); give such a folder, or save the checkpoint again"
            )
        return f"{one_line(e)}: check the path" + (
            f" (the missing file is {named.group(0)})" if named else ""
        )
    if isinstance(e, OSError) and getattr(e, "filename", None):
        fixes = {
            FileNotFoundError: "check the path",
            NotADirectoryError: "a part of the path is a file, not a folder; give a folder",
            IsADirectoryError: "it is a folder; give a file",
            FileExistsError: "it already exists; remove it or give another path",
            PermissionError: "give a path you can write to, or change its permissions",
        }
        fix = next((f for cls, f in fixes.items() if isinstance(e, cls)), "check the path")
        return f"{e.strerror or one_line(e)} ({e.filename}): {fix}"
    if _raised_by_suite(e):  # the suite's own checks (CompareError, DaggerRunError, a config's ValueError)
        return one_line(e)
    if isinstance(e, ValueError) and _raised_in(e, LEROBOT_INPUT_CHECKS):
        return f"{one_line(e)} (LeRobot's check of the arguments): change the value it names"
    return None


def _raised_in(e: BaseException, prefixes: tuple[str, ...]) -> bool:
    """Whether the innermost frame of ``e``'s traceback is in a module named ``prefixes*``."""
    tb = e.__traceback__
    if tb is None:
        return False
    while tb.tb_next is not None:
        tb = tb.tb_next
    return str(tb.tb_frame.f_globals.get("__name__", "")).startswith(prefixes)


SUITE_PACKAGES = ("lerobot_embodied", "lerobot_policy_", "lerobot_env_")


def _raised_by_suite(e: BaseException) -> bool:
    """Whether ``e`` is one of the suite's own error types, or a ``ValueError`` the suite's code raised."""
    if type(e).__module__.startswith(SUITE_PACKAGES) and isinstance(e, (ValueError, RuntimeError)):
        return True
    return isinstance(e, ValueError) and _raised_in(e, SUITE_PACKAGES)


#: What to do after Ctrl-C, for the commands that resume.
INTERRUPT_HINTS = {
    "train": "; rerun with resume=true to continue from the last checkpoint (save_freq=)",
    "dagger": "; rerun with resume=true to continue from the last completed round",
    "compare": "; rerun the same command to resume (episodes.jsonl keeps the finished episodes)",
    "eval": "; with backend=, rerun the same command to resume (episodes.jsonl keeps the finished episodes)",
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``lerobot`` command; returns the exit status (130 after Ctrl-C)."""
    argv, debug = _debug_requested(list(sys.argv[1:] if argv is None else argv))
    quiet_video_backend_warnings()
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE)
        return 0 if argv else 2
    command, tokens = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"lerobot: unknown command {command!r}. Commands: {', '.join(COMMANDS)}.", file=sys.stderr)
        return 2
    try:
        return COMMANDS[command](tokens)
    except KeyboardInterrupt:  # Ctrl-C: what was written stays (every writer is crash-safe), no traceback
        if debug:
            raise
        hint = INTERRUPT_HINTS.get(command, "")
        print(f"lerobot {command}: interrupted{hint}", file=sys.stderr)
        return 130
    except CliError as e:
        if debug:
            raise
        print(f"lerobot {command}: error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # a known mistake is one line (--debug: the traceback); anything else is a bug
        message = None if debug else user_error_message(e, tokens)
        if message is None:
            raise
        print(f"lerobot {command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
