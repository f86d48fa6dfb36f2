"""``lerobot train ...``: LeRobot's training loop (lerobot-train) with the installed plugins registered.

``key=value`` arguments are lerobot-train's flags (:func:`lerobot_embodied.args.translate_args`); the front door's
own keys are :class:`TrainOptions`. The run goes through :mod:`lerobot_embodied.training`: the in-memory data path
where the dataset fits (``fast_data=auto``), LeRobot's own ``lerobot-train`` otherwise, or ``num_processes`` DDP
ranks under ``launcher=accelerate``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from lerobot_embodied import training
from lerobot_embodied.args import CliError, flag_value, has_flag, split_own, translate_args
from lerobot_embodied.commands.common import check_types, env_config_from_flags, run_lerobot_script
from lerobot_embodied.errors import root_cause

# The suite's small policies (well under 10 M parameters): on a CPU one torch thread is fastest for them, since
# intra-op threads buy nothing at their sizes and lose most of the time to synchronisation whenever another process
# competes for the cores (400 steps: 40 s with 2 threads under load, 7 s with 1); and LeRobot's default batch of 8
# gives them too few samples per step, so `lerobot train` uses SMALL_POLICY_BATCH unless batch_size= is given.
SMALL_POLICIES = frozenset({"rh_diffusion", "mlp", "tok_vla"})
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
        problem = training.option_problem(
            fast_data=self.fast_data, launcher=self.launcher, num_processes=self.num_processes
        )
        if problem is not None:
            raise CliError(problem)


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


def check_policy_config(flags: list[str]) -> None:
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
        if root_cause(e) is not e:  # the config's own check failed: that is the message
            raise


def train_from_command_line() -> None:
    """lerobot-train's command line (``sys.argv``) parsed exactly as lerobot-train parses it, then
    :func:`lerobot_embodied.training.train` (the in-memory path, or lerobot-train with a log line saying why)."""
    from lerobot.configs import parser
    from lerobot.configs.train import TrainPipelineConfig

    argv = list(sys.argv)

    def _entry(cfg: TrainPipelineConfig):
        training.train(cfg, fast_data="true", argv=argv)

    _entry.__annotations__["cfg"] = TrainPipelineConfig  # draccus reads the real class (module uses PEP 563)
    parser.wrap()(_entry)()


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


def main(tokens: list[str]) -> int:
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
        check_types(flags)
        check_policy_config(flags)
        flags = train_output(flags)
        steps = flag_value(flags, "steps")
        if steps is not None and (not steps.isdigit() or int(steps) < 1):
            raise CliError(
                f"steps must be a positive integer (training steps); got {steps!r}. E.g. steps=5000."
            )
        if flag_value(flags, "env.type") is not None:
            from lerobot_embodied.obs_layout import check_dataset_on_env

            check_dataset_on_env(flag_value(flags, "dataset.root"), env_config_from_flags(flags))
        n = train_threads(flags, threads)
        if n is not None:
            import torch

            torch.set_num_threads(n)
    if launcher is not None and not helping:
        if fast == "true":
            raise CliError(
                "fast_data=true trains in one process; drop it (or fast_data=false) with launcher=."
            )
        _, proc = training.run_launched(flags, num_processes, threads=train_threads(flags, threads))
        return proc.returncode
    if not helping and fast != "false":
        use_fast = fast == "true" or training.dataset_fits_in_memory(
            flag_value(flags, "dataset.repo_id"), flag_value(flags, "dataset.root")
        )
        if use_fast:
            return run_lerobot_script("lerobot-train", "lerobot_embodied.commands.train", flags,
                                      entry="train_from_command_line")  # fmt: skip
    return run_lerobot_script("lerobot-train", "lerobot.scripts.lerobot_train", flags)
