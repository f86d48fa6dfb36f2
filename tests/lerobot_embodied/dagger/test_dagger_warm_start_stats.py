"""Warm start without the trap: ``warm_start_stats=fixed`` keeps round 0's normalization; ``refit`` installs the
new aggregate's (LeRobot's fine-tuning behaviour), and the checkpoints say which."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from dagger_helpers import tiny_run
from safetensors.torch import load_file

from lerobot_embodied.dagger.config import DaggerRunError
from lerobot_embodied.dagger.loop import run_dagger


def _normalizer_stats(ckpt: str | Path) -> dict[str, torch.Tensor]:
    (path,) = Path(ckpt).glob("policy_preprocessor_step_*_normalizer_processor.safetensors")
    return load_file(str(path))


def _run(tmp_path, stats: str):
    return run_dagger(
        tiny_run(
            tmp_path / stats, rounds=1, beta="0.5", warm_start=True, warm_start_stats=stats, fast_data="true"
        )
    )


def test_fixed_keeps_round_zeros_statistics_and_refit_installs_the_aggregates(tmp_path):
    fixed = _run(tmp_path, "fixed")
    f0, f1 = (_normalizer_stats(r["checkpoint"]) for r in fixed)
    assert f0.keys() == f1.keys()
    for key in f0:
        torch.testing.assert_close(f0[key], f1[key])
    refit = _run(tmp_path, "refit")
    r0, r1 = (_normalizer_stats(r["checkpoint"]) for r in refit)
    for key in r0:
        torch.testing.assert_close(r0[key], f0[key])  # same round 0
    assert any(not torch.equal(r0[k], r1[k]) for k in r0)  # the aggregate's new statistics


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"warm_start_stats": "frozen"}, "warm_start_stats must be refit or fixed"),
        ({"warm_start_stats": "fixed", "fast_data": "false"}, "use fast_data=auto"),
    ],
)
def test_bad_warm_start_stats_are_refused(tmp_path, overrides, match):
    with pytest.raises(DaggerRunError, match=match):
        run_dagger(tiny_run(tmp_path / "run", warm_start=True, **overrides))


def test_warm_started_rounds_keep_the_learners_normalization(tmp_path):
    """LeRobot's fine-tuning installs the wrapper's normalization_mapping as the normalizer's norm_map: it must be
    the learner's, or warm-started rounds train and run unnormalized."""
    import json

    from dagger_helpers import tiny_learner
    from lerobot_policy_dagger import DaggerConfig

    cfg = DaggerConfig(learner=tiny_learner(), device="cpu")
    assert cfg.normalization_mapping == cfg.learner.normalization_mapping != {}
    recs = _run(tmp_path, "refit")
    for rec in recs:
        (path,) = Path(rec["checkpoint"]).glob("policy_preprocessor.json")
        steps = json.loads(path.read_text())["steps"]
        (norm,) = [s for s in steps if "normalizer" in s.get("registry_name", "")]
        assert norm["config"]["norm_map"], f"round {rec['round']} saved an empty norm_map"
