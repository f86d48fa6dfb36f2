"""The fast sampler (`UnetInferencePlan`, precomputed DDIM step) computes the reference sampler's actions.

`RhDiffusionPolicy.fast_sampling = False` runs the reference modules (`ConditionalUnet1d.denoise`, `_ddim_step`);
each test rolls both out from the same seed on the same observations and compares the actions.
"""

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy, UnetInferencePlan
from rh_helpers import observation, tiny_config, training_batch


def _trained_a_little(config: RhDiffusionConfig, steps: int = 3) -> RhDiffusionPolicy:
    """A policy after a few optimizer steps and EMA updates (inference then uses the EMA copy)."""
    torch.manual_seed(0)
    policy = RhDiffusionPolicy(config)
    opt = torch.optim.Adam(policy.get_optim_params(), lr=1e-2)
    for i in range(steps):
        loss, _ = policy.forward(training_batch(config, seed=i), generator=torch.Generator().manual_seed(i))
        loss.backward()
        opt.step()
        opt.zero_grad()
        policy.update()
    return policy.eval()


def _rollouts(
    policy: RhDiffusionPolicy, batch_size: int, steps: int = 6, seed: int = 3
) -> dict[bool, torch.Tensor]:
    """{fast_sampling: (steps, B, A) actions} from the same seed and observations."""
    out = {}
    for fast in (True, False):
        policy.fast_sampling = fast
        policy.reset(seed=seed)
        acts = [policy.select_action(observation(batch_size, seed=100 + s)) for s in range(steps)]
        out[fast] = torch.stack(acts)
    policy.fast_sampling = True
    return out


@pytest.mark.parametrize(
    "overrides",
    [
        {},  # the tiny config: Ta = 4, 5 DDIM steps
        {"n_action_steps": 1, "num_inference_steps": 10},  # re-plan every step, as the defaults do
        {"execution_mode": "inpainting", "inference_delay": 2, "n_action_steps": 2},
        {"execution_mode": "temporal_ensemble"},
        {"use_film_scale_modulation": False, "kernel_size": 3},
        {"down_dims": (16, 32, 64), "horizon": 16, "n_groups": 4},  # three levels
        {"down_dims": (32,)},  # one level: no down/up-sampling
        {"clip_sample": False, "kernel_size": 1},
    ],
    ids=["tiny", "ta1", "inpainting", "ensemble", "bias-film-k3", "3-levels", "1-level", "no-clip-k1"],
)
@pytest.mark.parametrize("batch_size", [1, 3])
def test_fast_sampler_gives_the_reference_actions(overrides, batch_size):
    policy = _trained_a_little(tiny_config(**overrides))
    acts = _rollouts(policy, batch_size)
    torch.testing.assert_close(acts[True], acts[False], atol=1e-5, rtol=1e-5)
    assert not torch.equal(acts[True][0], acts[True][-1])  # the observations change the plan: not a constant


@pytest.mark.parametrize("sampler", ["dpmsolver++", "ddpm"])
def test_fast_denoiser_with_diffusers_samplers(sampler):
    policy = _trained_a_little(tiny_config(sampler=sampler, num_inference_steps=4))
    acts = _rollouts(policy, batch_size=2)
    torch.testing.assert_close(acts[True], acts[False], atol=1e-5, rtol=1e-5)


def test_epsilon_prediction_matches_within_its_rounding():
    # x0 = (x - sqrt(1 - a) eps) / sqrt(a) divides by ~0.02 at the noisiest step: rounding grows, still tiny.
    policy = _trained_a_little(tiny_config(prediction_type="epsilon"))
    acts = _rollouts(policy, batch_size=3)
    torch.testing.assert_close(acts[True], acts[False], atol=1e-3, rtol=1e-3)


def test_defaults_at_batch_1_match_the_reference():
    inputs = {
        OBS_STATE: PolicyFeature(FeatureType.STATE, (4,)),
        OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (3,)),
    }
    outputs = {ACTION: PolicyFeature(FeatureType.ACTION, (2,))}
    config = RhDiffusionConfig(
        input_features=inputs, output_features=outputs, device="cpu", push_to_hub=False
    )
    assert config.n_action_steps == 1 and config.sampler == "ddim"
    policy = _trained_a_little(config, steps=2)
    acts = _rollouts(policy, batch_size=1, steps=4)
    torch.testing.assert_close(acts[True], acts[False], atol=1e-5, rtol=1e-5)


def test_plan_follows_weight_changes_and_batch_sizes():
    policy = _trained_a_little(tiny_config())
    obs = observation(2)
    policy.reset(seed=0)
    policy.predict_action_chunk(obs)
    plan = policy._unet_plans[id(policy.inference_model.denoiser)]
    assert isinstance(plan, UnetInferencePlan) and plan.fresh()
    with (
        torch.no_grad()
    ):  # an in-place weight change (as an optimizer step or EMA update makes) stales the plan
        next(policy.inference_model.denoiser.parameters()).add_(0.1)
    assert not plan.fresh()
    for batch_size in (
        2,
        1,
        3,
        2,
    ):  # workspaces per batch size, reused when it comes back; (B, To, D) histories
        chunks = {}
        for fast in (True, False):
            policy.fast_sampling = fast
            chunks[fast] = policy.predict_action_chunk(
                observation(batch_size, history=2), generator=torch.Generator().manual_seed(batch_size)
            )
        torch.testing.assert_close(chunks[True], chunks[False], atol=1e-5, rtol=1e-5)
    policy.fast_sampling = True
    assert policy._unet_plans[id(policy.inference_model.denoiser)] is not plan


@pytest.mark.parametrize("prediction_type", ["epsilon", "sample"])
def test_precomputed_ddim_step_matches_the_reference_step(prediction_type):
    policy = RhDiffusionPolicy(tiny_config(prediction_type=prediction_type, num_inference_steps=7))
    timesteps, coeffs = policy._ddim_table()
    g = torch.Generator().manual_seed(0)
    x, out = torch.randn(2, 8, 2, generator=g) * 2, torch.randn(2, 8, 2, generator=g)
    assert len(timesteps) == 7
    for t, c in zip(timesteps, coeffs, strict=True):
        ref = policy._ddim_step(out, t, x)
        torch.testing.assert_close(policy._ddim_fast(out.clone(), x, *c), ref)


@pytest.mark.parametrize(
    "overrides",
    [
        {"n_action_steps": 1, "num_inference_steps": 4},  # the defaults' re-planning
        {"down_dims": (16, 32, 64), "horizon": 16, "n_groups": 4},  # three levels: 2-row products at batch 1
        {"sampler": "ddpm", "num_inference_steps": 4},  # noise drawn every step
        {"execution_mode": "inpainting", "inference_delay": 1, "n_action_steps": 2},  # inpainting noise too
    ],
    ids=["ta1", "3-levels", "ddpm", "inpainting"],
)
def test_row_seeded_batch_is_bitwise_the_batch_1_episodes(overrides):
    """reset(seed=[...]) + one batched rollout gives, row by row, exactly the batch-1 episodes reset with each seed
    (what `lerobot compare batch_size=N` relies on for per-seed records equal to the serial run's)."""
    policy = _trained_a_little(tiny_config(**overrides))
    seeds, steps = [11, 12, 13, 14, 15], 5
    obs = [observation(len(seeds), seed=200 + s) for s in range(steps)]
    policy.reset(seed=seeds)
    batched = torch.stack([policy.select_action(o) for o in obs])  # (steps, B, A)
    for b, seed in enumerate(seeds):
        policy.reset(seed=seed)
        alone = torch.stack([policy.select_action({k: v[b : b + 1] for k, v in o.items()}) for o in obs])
        assert torch.equal(batched[:, b : b + 1], alone), (b, (batched[:, b : b + 1] - alone).abs().max())
    with pytest.raises(ValueError, match="one sampling generator per batch row"):
        policy.reset(seed=seeds[:2])
        policy.select_action(obs[0])
