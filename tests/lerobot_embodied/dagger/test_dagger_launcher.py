"""DAgger rounds trained by several DDP ranks (``launcher=accelerate num_processes=N``, issue 21): the refusals
(fast), and a real two-rank run whose rounds evaluate and checkpoint like a one-process run (slow)."""

from __future__ import annotations

import json

import pytest
from dagger_helpers import tiny_run

from lerobot_embodied.dagger.config import DaggerRunError


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        ({"launcher": "ray"}, "launcher must be none or accelerate, got 'ray'"),
        ({"num_processes": 0}, "num_processes must be a positive integer, got 0"),
        ({"num_processes": 2}, "num_processes=2 needs launcher=accelerate"),
        ({"launcher": "accelerate", "fast_data": "true"}, "cannot do fast_data=true"),
        (
            {"launcher": "accelerate", "warm_start": True, "warm_start_stats": "fixed"},
            "use warm_start_stats=refit",
        ),
    ],
)
def test_launcher_settings_that_cannot_work_are_refused_with_the_fix(tmp_path, overrides, needle):
    with pytest.raises(DaggerRunError, match=needle):
        tiny_run(tmp_path, **overrides)  # checked when built


def test_launcher_keys_parse_from_the_command_line():
    from lerobot_embodied.commands.dagger import dagger_config

    cfg = dagger_config(["env=fetch", "policy.learner.type=mlp", "launcher=accelerate", "num_processes=2"])
    assert (cfg.launcher, cfg.num_processes) == ("accelerate", 2)


@pytest.mark.slow  # each round starts two lerobot-train ranks (~1-2 min each on 2 cores)
@pytest.mark.timeout(1200)
def test_two_rank_rounds_write_checkpoints_and_evaluate(tmp_path):
    from lerobot_policy_dagger import DaggerConfig
    from lerobot_policy_mlp import MlpConfig

    from lerobot_embodied.dagger.loop import run_dagger

    learner = MlpConfig(hidden_dims=(32, 32), device="cpu", push_to_hub=False)
    cfg = tiny_run(tmp_path / "out", policy=DaggerConfig(learner=learner, device="cpu"), rounds=1, beta="0.5",
                   n_envs=1, launcher="accelerate", num_processes=2, warm_start=True)  # fmt: skip
    records = run_dagger(cfg)
    assert [r["round"] for r in records] == [0, 1]
    out = tmp_path / "out"
    for i in (0, 1):
        ckpt = out / "checkpoints" / f"round_{i}" / "pretrained_model"
        assert (ckpt / "model.safetensors").is_file() and (ckpt / "policy_preprocessor.json").is_file()
        assert json.loads((out / "train" / f"round_{i}_train_config.json").read_text())["steps"] == 3
    assert [r["eval_episodes"] for r in json.loads((out / "rounds.json").read_text())["rounds"]] == [2, 2]
