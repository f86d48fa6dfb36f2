"""The normalization floor (issue 16): no state / env / action dimension is divided by less than `norm_floor`, so a
near-constant, noisy entry is not stretched into a full-range feature; wide dimensions are left exactly as they were."""

import numpy as np
import pytest
import torch
from lerobot.processor import PolicyProcessorPipeline
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_rh_diffusion import make_rh_diffusion_pre_post_processors
from lerobot_policy_rh_diffusion.processor_rh_diffusion import floor_stats
from rh_helpers import tiny_config


def _stats():
    # state dim 0 is a 1e-4 m jitter (a blocked finger), dims 1..3 span 2 m; env dim 2 never moves.
    return {
        OBS_STATE: {"min": np.array([0.0, -1.0, -1.0, -1.0]), "max": np.array([1e-4, 1.0, 1.0, 1.0]),
                    "mean": np.zeros(4), "std": np.array([3e-5, 0.5, 0.5, 0.5])},
        OBS_ENV_STATE: {"min": np.array([-1.0, -1.0, 0.2]), "max": np.array([1.0, 1.0, 0.2]),
                        "mean": np.zeros(3), "std": np.array([0.5, 0.5, 0.0])},
        ACTION: {"min": np.array([-1.0, -1.0]), "max": np.array([1.0, 1.0]),
                 "mean": np.zeros(2), "std": np.ones(2)},
    }  # fmt: skip


def test_floor_widens_only_the_narrow_dimensions():
    out = floor_stats(_stats(), [OBS_STATE, OBS_ENV_STATE, ACTION], 1e-3)
    np.testing.assert_allclose(out[OBS_STATE]["min"], [5e-5 - 5e-4, -1, -1, -1], atol=1e-9)
    np.testing.assert_allclose(out[OBS_STATE]["max"], [5e-5 + 5e-4, 1, 1, 1], atol=1e-9)
    np.testing.assert_allclose(out[OBS_STATE]["std"], [1e-3, 0.5, 0.5, 0.5])
    np.testing.assert_allclose(out[OBS_ENV_STATE]["min"], [-1, -1, 0.2 - 5e-4], atol=1e-7)
    np.testing.assert_allclose(out[ACTION]["max"], [1, 1])
    assert floor_stats(_stats(), [OBS_STATE], 0.0)[OBS_STATE]["max"][0] == 1e-4  # 0 turns it off


@pytest.mark.parametrize(("floor", "bounded"), [(1e-3, True), (0.0, False)])
def test_a_jitter_outside_the_training_range_is_not_blown_up(tmp_path, floor, bounded):
    cfg = tiny_config(norm_floor=floor)
    pre, _ = make_rh_diffusion_pre_post_processors(cfg, dataset_stats=_stats())
    # 2e-4 m on the finger (twice its training range) and 1e-4 m off the never-moving env entry.
    obs = {
        OBS_STATE: torch.tensor([[2e-4, 0.0, 0.0, 0.0]]),
        OBS_ENV_STATE: torch.tensor([[0.0, 0.0, 0.2001]]),
    }
    x = pre(obs)
    finger, still = float(x[OBS_STATE][0, 0]), float(x[OBS_ENV_STATE][0, 2])
    assert float(x[OBS_STATE][0, 1]) == pytest.approx(0.0, abs=1e-6)  # a wide dimension: exactly as before
    if bounded:
        assert abs(finger) < 0.5 and abs(still) < 0.5
        # the floored stats are what the checkpoint stores: a reloaded pipeline normalizes the same
        pre.save_pretrained(tmp_path, config_filename="policy_preprocessor.json")
        again = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_preprocessor.json")
        torch.testing.assert_close(again(obs)[OBS_STATE], x[OBS_STATE])
    else:  # LeRobot's plain MIN_MAX: the jitter becomes a huge input
        assert abs(finger) > 2 and abs(still) > 100


def test_norm_floor_must_not_be_negative():
    with pytest.raises(ValueError, match="norm_floor"):
        tiny_config(norm_floor=-1e-3)
