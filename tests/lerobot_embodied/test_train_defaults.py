"""`lerobot train` defaults for the suite's small policies: one torch thread on CPU, batch 64; env eval only if due."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from lerobot_embodied.args import CliError, split_own
from lerobot_embodied.commands.train import SMALL_POLICY_BATCH, TrainOptions, train_flags, train_threads
from lerobot_embodied.fast_data import fast_path_blockers


def test_small_policies_get_the_batch_default_and_others_keep_lerobots():
    assert f"--batch_size={SMALL_POLICY_BATCH}" in train_flags(["policy=rh_diffusion"])
    assert f"--batch_size={SMALL_POLICY_BATCH}" in train_flags(["policy=mlp"])
    assert "--batch_size=8" in train_flags(["policy=mlp", "batch_size=8"])
    assert not any(f.startswith("--batch_size") for f in train_flags(["policy=act"]))


def test_one_thread_for_small_policies_on_cpu_unless_the_user_chose(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert train_threads(train_flags(["policy=rh_diffusion"]), None) == 1
    assert train_threads(train_flags(["policy=mlp", "policy.device=cpu"]), None) == 1
    assert train_threads(train_flags(["policy=mlp", "policy.device=cuda"]), None) is None
    assert train_threads(train_flags(["policy=act"]), None) is None
    assert train_threads(train_flags(["policy=act"]), 3) == 3
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert train_threads(train_flags(["policy=rh_diffusion"]), None) is None  # the user's own setting stands


def test_threads_token_is_taken_out_and_checked():
    own, rest = split_own(TrainOptions, ["policy=mlp", "threads=2", "steps=3"], command="train")
    assert rest == ["policy=mlp", "steps=3"] and own.threads == 2
    with pytest.raises(CliError, match=r"threads must be a positive integer.*got 0"):
        split_own(TrainOptions, ["threads=0"], command="train")
    with pytest.raises(CliError, match=r"threads='two'"):
        split_own(TrainOptions, ["threads=two"], command="train")


def _cfg(env_eval_freq: int, steps: int, env=True):
    return SimpleNamespace(
        is_reward_model_training=False, peft=None,
        dataset=SimpleNamespace(streaming=False, image_transforms=SimpleNamespace(enable=False)),
        env=object() if env else None, env_eval_freq=env_eval_freq, steps=steps,
        wandb=SimpleNamespace(enable=False), job=SimpleNamespace(is_remote=False),
    )  # fmt: skip


def test_env_in_train_config_blocks_the_fast_path_only_when_an_evaluation_is_due():
    # LeRobot's default env_eval_freq is 20000: a 5000-step run with env=fetch never evaluates in training.
    assert not [r for r in fast_path_blockers(_cfg(20000, 5000)) if "evaluation" in r]
    assert [r for r in fast_path_blockers(_cfg(1000, 5000)) if "evaluation" in r]
    assert not [r for r in fast_path_blockers(_cfg(0, 5000)) if "evaluation" in r]


@pytest.mark.parametrize("steps", ["0", "-3", "abc"])
def test_train_refuses_steps_that_train_nothing(steps, capsys):
    from lerobot_embodied.cli import main

    assert main(["train", "policy=mlp", f"steps={steps}", "dataset.repo_id=local/x"]) == 2
    assert "steps must be a positive integer" in capsys.readouterr().err


def test_torchcodec_warnings_become_one_line_said_once():
    import logging

    from lerobot_embodied.cli import VideoBackendNotice

    notice = VideoBackendNotice()

    def record(msg: str) -> logging.LogRecord:
        return logging.LogRecord("lerobot.utils.import_utils", logging.WARNING, "x", 1, msg, None, None)

    first = record(
        "Could not load libtorchcodec. Likely causes:\n 1. FFmpeg ...\n[start of libtorchcodec loading"
    )
    assert notice.filter(first) and "\n" not in first.getMessage() and "pyav" in first.getMessage()
    assert not notice.filter(record("'torchcodec' is installed but cannot be loaded (see the error above)."))
    other = record("something else")
    assert notice.filter(other) and other.getMessage() == "something else"
