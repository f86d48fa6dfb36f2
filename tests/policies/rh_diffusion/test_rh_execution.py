"""Execution modes: each one's property, observation warm-up at reset, latency hiding and the RTC interface."""

import pytest
import torch
from lerobot.utils.constants import OBS_STATE
from lerobot_policy_rh_diffusion.modeling_rh_diffusion import RhDiffusionPolicy, ensemble_weights, seam_jump
from rh_helpers import ACTION_DIM, observation, tiny_config


class SampleRecorder:
    """Wraps `policy.sample`: records each call's observation, known prefix and weights, and output chunk."""

    def __init__(self, policy: RhDiffusionPolicy):
        self.calls: list[dict] = []
        self._sample = policy.sample
        policy.sample = self

    def __call__(self, obs, generator=None, noise=None, known=None, weights=None):
        chunk = self._sample(obs, generator, noise, known, weights)
        self.calls.append({"obs": obs, "known": known, "weights": weights, "chunk": chunk})
        return chunk


def rollout(policy: RhDiffusionPolicy, steps: int, batch_size: int = 2) -> torch.Tensor:
    """Run select_action for `steps` steps on distinct observations -> (B, T, A)."""
    policy.reset(seed=0)
    return torch.stack([policy.select_action(observation(batch_size, seed=s)) for s in range(steps)], dim=1)


def test_receding_horizon_replans_every_ta_steps_and_drops_the_tail():
    policy = RhDiffusionPolicy(tiny_config(execution_mode="receding_horizon")).eval()
    rec = SampleRecorder(policy)
    actions = rollout(policy, steps=12)  # Ta = 4 -> plans at steps 0, 4, 8
    assert len(rec.calls) == 3
    assert all(c["known"] is None for c in rec.calls)  # nothing of the old tail is kept
    for i, call in enumerate(rec.calls):
        assert torch.equal(actions[:, 4 * i : 4 * i + 4], call["chunk"][:, :4])
        # each plan is conditioned on the observation of the step it was made at
        torch.testing.assert_close(call["obs"][OBS_STATE][:, -1], observation(2, seed=4 * i)[OBS_STATE])


def test_observation_history_warm_up_at_reset():
    policy = RhDiffusionPolicy(tiny_config(n_obs_steps=3, n_action_steps=1)).eval()
    rec = SampleRecorder(policy)
    rollout(policy, steps=3)
    first, third = rec.calls[0]["obs"][OBS_STATE], rec.calls[2]["obs"][OBS_STATE]  # (B, To, D)
    o = [observation(2, seed=s)[OBS_STATE] for s in range(3)]
    torch.testing.assert_close(first, torch.stack([o[0]] * 3, dim=1))  # first obs repeated To times
    torch.testing.assert_close(third, torch.stack(o, dim=1))
    rollout(policy, steps=1)  # reset() clears the history
    torch.testing.assert_close(rec.calls[3]["obs"][OBS_STATE], torch.stack([o[0]] * 3, dim=1))


def test_temporal_ensemble_plans_every_step_with_exp_weights():
    m = 0.5
    policy = RhDiffusionPolicy(
        tiny_config(execution_mode="temporal_ensemble", temporal_ensemble_coeff=m)
    ).eval()
    rec = SampleRecorder(policy)
    actions = rollout(policy, steps=10)
    assert len(rec.calls) == 10
    chunks = [c["chunk"] for c in rec.calls]
    t = 9  # chunks planned at steps 2..9 cover step 9 (H = 8); age i = 9 - planned step
    ages = range(8)
    expected = sum(w * chunks[t - i][:, i] for w, i in zip(ensemble_weights(8, m), ages))
    torch.testing.assert_close(actions[:, t], expected)


@pytest.mark.parametrize("mode", ["receding_horizon", "inpainting"])
def test_delayed_chunks_keep_the_committed_prefix(mode):
    d, ta = 2, 4
    policy = RhDiffusionPolicy(tiny_config(execution_mode=mode, inference_delay=d, n_action_steps=ta)).eval()
    rec = SampleRecorder(policy)
    actions = rollout(policy, steps=14)
    # first plan at 0, then when d actions are left: steps ta - d = 2, 6, 10
    assert len(rec.calls) == 4
    for i in range(1, 4):
        prev, new = rec.calls[i - 1]["chunk"], rec.calls[i]["chunk"]
        start = 0 if i == 1 else d  # index in prev of its first executed new action
        left = prev[:, start + ta - d : start + ta]  # the d actions still queued when re-planning
        assert torch.equal(new[:, :d], left)  # committed prefix kept exactly
        plan_step = (ta - d) + (i - 1) * ta
        executed = actions[:, plan_step : plan_step + ta + d]  # the rollout may end inside the last plan
        assert torch.equal(executed, new[:, : executed.shape[1]])
        assert torch.all(rec.calls[i]["weights"][:d] == 1)


def test_rtc_interface_keeps_delay_prefix_and_ignores_padding():
    policy = RhDiffusionPolicy(tiny_config(execution_mode="inpainting")).eval()
    prev = torch.zeros(6, ACTION_DIM)  # RTC pads the leftover with zeros to its execution horizon
    prev[:4] = torch.linspace(-0.5, 0.5, 8).view(4, 2)
    out = policy.predict_action_chunk(observation(1), inference_delay=2, prev_chunk_left_over=prev)
    assert out.shape == (1, 8, ACTION_DIM)
    assert torch.equal(out[0, :2], prev[:2])
    known, w = policy._rtc_known(prev, delay=2)
    assert torch.equal(known[0, :4], prev[:4])
    assert w[:2].tolist() == [1.0, 1.0] and 0 < w[2] < 1 and w[4:].sum() == 0  # padded rows carry no weight
    no_prev = policy.predict_action_chunk(observation(1), inference_delay=0, prev_chunk_left_over=None)
    assert no_prev.shape == (1, 8, ACTION_DIM)


def test_rtc_explicit_length_keeps_a_hold_still_tail():
    # Issue 18 item 11: a real all-zero ("hold still") tail is guided when the caller says how long the leftover is.
    policy = RhDiffusionPolicy(tiny_config(execution_mode="inpainting")).eval()
    prev = torch.zeros(6, ACTION_DIM)
    prev[:2] = torch.tensor([[0.3, -0.2], [0.1, 0.0]])  # two moves, then four real zero (hold) actions
    known, w = policy._rtc_known(prev, delay=2, length=6)
    assert torch.equal(known[0, :6], prev) and (w[2:6] > 0).all() and w[6:].sum() == 0
    _, legacy_w = policy._rtc_known(prev, delay=2)  # no length: LeRobot's padded call, as before
    assert legacy_w[2:].sum() == 0
    out = policy.predict_action_chunk(
        observation(1), inference_delay=2, prev_chunk_left_over=prev, prev_chunk_length=6
    )
    assert torch.equal(out[0, :2], prev[:2])
    with pytest.raises(ValueError, match="prev_chunk_length"):
        policy.predict_action_chunk(
            observation(1), inference_delay=2, prev_chunk_left_over=prev, prev_chunk_length=7
        )


def _train_offset_model(steps: int = 250) -> RhDiffusionPolicy:
    """Tiny model on chunks a_k = c + 0.05 k with c ~ U(-0.8, 0.8) independent of the observation.

    Independent chunks then disagree at every seam by |c - c'| (about 0.5) while steps inside a chunk are 0.05.
    """
    torch.manual_seed(0)  # weight init only; sampling below uses explicit generators
    cfg = tiny_config(n_obs_steps=1, use_ema=False, optimizer_lr=3e-3, down_dims=(32, 64))
    policy = RhDiffusionPolicy(cfg)
    opt = torch.optim.Adam(policy.get_optim_params(), lr=3e-3)
    g = torch.Generator().manual_seed(0)
    ramp = 0.05 * torch.arange(cfg.horizon, dtype=torch.float32)[None, :, None]
    for _ in range(steps):
        batch = observation(64, seed=int(torch.randint(0, 10**6, (1,), generator=g)), history=1)
        c = torch.rand(64, 1, ACTION_DIM, generator=g) * 1.6 - 0.8
        batch["action"] = c + ramp  # (B, H, A)
        loss, _ = policy.forward(batch, generator=g)
        loss.backward()
        opt.step()
        opt.zero_grad()
    return policy.eval()


def test_inpainting_reduces_the_seam_jump():
    policy = _train_offset_model()
    ta, steps = policy.config.n_action_steps, 24
    boundaries = list(range(ta, steps, ta))
    jumps = {}
    for mode in ("receding_horizon", "inpainting"):
        policy.config.execution_mode = mode
        actions = rollout(policy, steps=steps, batch_size=16)  # (B, T, A)
        jumps[mode] = seam_jump(actions, boundaries)
        inner = [b + 1 for b in boundaries]  # steps inside a chunk, for scale
        jumps[mode + "_inner"] = seam_jump(actions, inner)
    assert jumps["receding_horizon"] > 0.2, jumps
    assert jumps["inpainting"] < 0.5 * jumps["receding_horizon"], jumps
    assert jumps["receding_horizon_inner"] < 0.5 * jumps["receding_horizon"], jumps
