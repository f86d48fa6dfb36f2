"""Config checks: registry, delta indices, and bad values failing in __post_init__ with the value and a fix."""

import pytest
from lerobot.configs.policies import PreTrainedConfig
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from rh_helpers import tiny_config


def test_registry_resolves_config_type():
    assert PreTrainedConfig.get_choice_class("rh_diffusion") is RhDiffusionConfig
    assert RhDiffusionConfig().type == "rh_diffusion"


def test_delta_indices_follow_the_timeline():
    cfg = tiny_config(n_obs_steps=3, horizon=8, n_action_steps=4)
    assert cfg.observation_delta_indices == [-2, -1, 0]
    assert cfg.action_delta_indices == list(range(8))  # the chunk starts at the current step
    assert cfg.reward_delta_indices is None


@pytest.mark.parametrize(
    ("overrides", "fragments"),
    [
        ({"n_action_steps": 9, "horizon": 8}, ["n_action_steps", "Got 9", "--policy.horizon"]),
        ({"n_obs_steps": 0}, ["n_obs_steps", "Got 0", "Use 1"]),
        ({"sampler": "euler"}, ["sampler", "'euler'", "ddim"]),
        ({"prediction_type": "v"}, ["prediction_type", "'v'", "epsilon"]),
        ({"execution_mode": "open_loop"}, ["execution_mode", "'open_loop'", "inpainting"]),
        ({"denoiser": "mlp"}, ["denoiser", "'mlp'", "unet"]),
        ({"horizon": 10, "n_action_steps": 4, "down_dims": (32, 64, 64)}, ["horizon=10", "Use horizon=12"]),
        ({"inference_delay": 5}, ["inference_delay", "d=5", "Lower --policy.inference_delay"]),
        (
            {"execution_mode": "temporal_ensemble", "inference_delay": 1},
            ["inference_delay`=1", "temporal_ensemble"],
        ),
        ({"num_inference_steps": 0}, ["num_inference_steps", "Got 0"]),
        ({"inpaint_weight": 1.5}, ["inpaint_weight", "1.5"]),
        ({"inpaint_decay": 0.0}, ["inpaint_decay", "0.0"]),
        ({"n_groups": 5}, ["n_groups`=5", "down_dims"]),
        ({"kernel_size": 4}, ["kernel_size", "Got 4"]),
        ({"image_encoder": "resnet18"}, ["image_encoder_weights_path", "--policy.image_encoder=conv"]),
    ],
)
def test_bad_config_fails_with_value_and_fix(overrides, fragments):
    with pytest.raises(ValueError) as err:
        tiny_config(**overrides)
    for fragment in fragments:
        assert fragment in str(err.value)


def test_validate_features_needs_an_observation_and_action():
    cfg = tiny_config(input_features={})
    with pytest.raises(ValueError, match="at least one of"):
        cfg.validate_features()
