"""Known-answer tests of the pure helpers, the EMA hook, the fast DDIM step and seeded sampling."""

import math

import pytest
import torch
from diffusers.schedulers.scheduling_ddim import DDIMScheduler
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import (
    RhDiffusionPolicy,
    TemporalEnsembler,
    ema_decay,
    ensemble_weights,
    inpaint_weights,
    seam_jump,
)
from rh_helpers import observation, tiny_config, training_batch


def test_ema_decay_power_schedule():
    assert ema_decay(0, power=0.75) == 0.0  # the first update copies the weights
    assert ema_decay(3, power=0.75) == pytest.approx(1 - 4**-0.75)
    assert ema_decay(10, power=0.5, inv_gamma=2.0) == pytest.approx(1 - 6**-0.5)
    assert ema_decay(10**9, power=0.75, max_decay=0.999) == 0.999
    assert ema_decay(1, power=0.75, min_decay=0.9) == 0.9


def test_ensemble_weights_known_answer():
    w = ensemble_weights(3, coeff=math.log(2))  # 1, 1/2, 1/4
    torch.testing.assert_close(w, torch.tensor([4.0, 2.0, 1.0]) / 7)
    torch.testing.assert_close(ensemble_weights(4, 0.0), torch.full((4,), 0.25))


def test_temporal_ensembler_combines_chunks_by_age():
    ens = TemporalEnsembler(horizon=3, coeff=math.log(2))
    chunks = [torch.full((1, 3, 1), float(v)) + torch.arange(3.0)[None, :, None] * 10 for v in (1, 2, 3, 4)]
    assert ens.push(chunks[0]).item() == 1.0
    # step 1: newest chunk[0] (=2) weight 1, previous chunk[1] (=1 + 10) weight 1/2
    assert ens.push(chunks[1]).item() == pytest.approx((2 + 0.5 * 11) / 1.5)
    # step 2: 3, 2 + 10, 1 + 20 with weights 1, 1/2, 1/4
    assert ens.push(chunks[2]).item() == pytest.approx((3 + 0.5 * 12 + 0.25 * 21) / 1.75)
    # step 3: the first chunk (length 3) no longer covers this step
    assert ens.push(chunks[3]).item() == pytest.approx((4 + 0.5 * 13 + 0.25 * 22) / 1.75)


def test_inpaint_weights_known_answer():
    w = inpaint_weights(horizon=6, committed=2, overlap=5, weight=0.8, decay=2.0)
    expected = [1, 1, 0.8, 0.8 * math.exp(-0.5), 0.8 * math.exp(-1.0), 0]
    torch.testing.assert_close(w, torch.tensor(expected, dtype=torch.float32))


def test_seam_jump_known_answer():
    actions = torch.tensor([[0.0, 0.0], [0.0, 0.0], [3.0, 4.0], [3.0, 4.0], [3.0, 5.0]])
    assert seam_jump(actions, [2]) == pytest.approx(5.0)
    assert seam_jump(actions, [2, 4]) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="at least one chunk boundary"):
        seam_jump(actions, [])


def test_ema_update_hook():
    policy = RhDiffusionPolicy(tiny_config(ema_power=0.75))
    opt = torch.optim.Adam(policy.get_optim_params(), lr=1e-2)
    batch = training_batch(policy.config)
    for step in range(3):
        ema_before = [p.clone() for p in policy.ema_model.parameters()]
        loss, info = policy.forward(batch)
        assert isinstance(info["loss"], float)
        loss.backward()
        opt.step()
        opt.zero_grad()
        policy.update()
        decay = ema_decay(step, 0.75)
        for p_ema, p_old, p in zip(policy.ema_model.parameters(), ema_before, policy.model.parameters()):
            torch.testing.assert_close(p_ema, decay * p_old + (1 - decay) * p)
    assert int(policy.ema_step) == 3
    assert not any(p.requires_grad for p in policy.ema_model.parameters())
    assert {id(p) for p in policy.get_optim_params()}.isdisjoint(
        {id(p) for p in policy.ema_model.parameters()}
    )


@pytest.mark.parametrize("prediction_type", ["epsilon", "sample"])
def test_fast_ddim_step_matches_diffusers(prediction_type):
    policy = RhDiffusionPolicy(tiny_config(prediction_type=prediction_type, num_inference_steps=7))
    ref = DDIMScheduler.from_config(policy.sample_scheduler.config)
    ref.set_timesteps(7)
    policy.sample_scheduler.set_timesteps(7)
    g = torch.Generator().manual_seed(0)
    x, out = torch.randn(2, 8, 2, generator=g) * 2, torch.randn(2, 8, 2, generator=g)
    for t in ref.timesteps:
        torch.testing.assert_close(policy._ddim_step(out, int(t), x), ref.step(out, t, x).prev_sample)


@pytest.mark.parametrize("sampler", ["ddim", "dpmsolver++", "ddpm"])
def test_seeded_sampling_is_reproducible(sampler):
    policy = RhDiffusionPolicy(tiny_config(sampler=sampler)).eval()
    obs = observation(3)
    a = policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(7))
    policy.reset()
    b = policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(7))
    policy.reset()
    c = policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(8))
    assert torch.equal(a, b)
    assert not torch.equal(a, c)


def test_reset_seed_makes_rollouts_reproducible_without_touching_global_rng():
    policy = RhDiffusionPolicy(tiny_config(execution_mode="inpainting")).eval()
    rollouts = []
    state = torch.random.get_rng_state()
    for _ in range(2):
        policy.reset(seed=123)
        rollouts.append(torch.stack([policy.select_action(observation(2, seed=s)) for s in range(9)]))
    assert torch.equal(rollouts[0], rollouts[1])
    assert torch.equal(torch.random.get_rng_state(), state)
    policy.config.inference_seed = 5
    policy.reset()
    first = policy.select_action(observation(2))
    policy.reset()
    assert torch.equal(first, policy.select_action(observation(2)))


def test_seeded_training_loss_is_reproducible():
    policy = RhDiffusionPolicy(tiny_config())
    batch = training_batch(policy.config)
    losses = [policy.forward(batch, generator=torch.Generator().manual_seed(1))[0] for _ in range(2)]
    assert torch.equal(losses[0], losses[1])
    per_sample, _ = policy.forward(batch, reduction="none")
    assert per_sample.shape == (4,)


def test_inference_uses_ema_only_after_the_first_update():
    policy = RhDiffusionPolicy(tiny_config())
    assert policy.inference_model is policy.model  # no update yet: the EMA copy would be the init weights
    policy.update()
    assert policy.inference_model is policy.ema_model
    assert RhDiffusionPolicy(tiny_config(use_ema=False)).inference_model is not None
