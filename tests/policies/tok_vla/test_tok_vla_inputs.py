"""What reaches the model and what the loss counts: state-only configs, the environment state, continuous state
tokens, autoregressive = teacher-forced with state tokens, action_is_pad, the ordered objective, the offline gate."""

from __future__ import annotations

import logging

import pytest
import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
from tok_vla_helpers import ACTION_DIM, CHUNK, TASKS, tiny_config

MODES = ["vector", "dim", "text"]


def state_only(**overrides):
    """A config without any camera: state (4,) + environment state (3,), action (2,), H = 4."""
    feats = {
        OBS_STATE: PolicyFeature(FeatureType.STATE, (4,)),
        OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (3,)),
    }
    return tiny_config(**{"input_features": feats, **overrides})


def state_batch(batch_size: int = 3, seed: int = 0, with_action: bool = True) -> dict:
    g = torch.Generator().manual_seed(seed)
    out = {
        OBS_STATE: torch.rand((batch_size, 4), generator=g) * 2 - 1,
        OBS_ENV_STATE: torch.rand((batch_size, 3), generator=g) * 2 - 1,
        "task": [TASKS[i % len(TASKS)] for i in range(batch_size)],
    }
    if with_action:
        out[ACTION] = torch.rand((batch_size, CHUNK, ACTION_DIM), generator=g) * 2 - 1
    return out


@pytest.mark.parametrize("mode", MODES)
def test_image_free_config_builds_trains_and_acts(mode):
    policy = TokVLAPolicy(state_only(state_mode=mode))
    assert not policy.config.image_features
    loss, info = policy.forward(state_batch(4))
    loss.backward()
    assert torch.isfinite(loss) and info["first_action_mae"] >= 0
    if mode == "vector":  # the new projection is trained
        assert policy.state_proj[1].weight.grad.abs().sum() > 0
    policy.eval()
    assert policy.select_action(state_batch(2, with_action=False)).shape == (2, ACTION_DIM)


@pytest.mark.parametrize("mode", MODES)
def test_image_free_config_has_no_vision_tower_and_no_unused_parameter(mode):
    """No camera: the tower is not kept, so every trainable parameter gets a gradient (DDP's default needs it)."""
    policy = TokVLAPolicy(state_only(state_mode=mode))
    names = [n for n, _ in policy.named_parameters()]
    assert not any("vision" in n or "multi_modal_projector" in n for n in names)
    loss, _ = policy.forward(state_batch(4))
    loss.backward()
    unused = [n for n, p in policy.named_parameters() if p.requires_grad and p.grad is None]
    assert unused == []
    with pytest.raises(ValueError, match="freeze_vision_tower"):
        TokVLAPolicy(state_only(state_mode=mode, freeze_vision_tower=True))


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("key", [OBS_STATE, OBS_ENV_STATE])
def test_each_state_feature_changes_the_logits(mode, key):
    policy = TokVLAPolicy(state_only(state_mode=mode)).eval()
    b = state_batch(3, with_action=False)
    other = dict(b, **{key: -b[key]})
    with torch.no_grad():
        assert not torch.allclose(policy.action_logits(b), policy.action_logits(other))


def test_state_mode_none_ignores_the_state():
    policy = TokVLAPolicy(tiny_config(state_mode="none")).eval()
    from tok_vla_helpers import batch

    b = batch(3, with_action=False)
    with torch.no_grad():
        torch.testing.assert_close(
            policy.action_logits(b), policy.action_logits(dict(b, **{OBS_STATE: -b[OBS_STATE]}))
        )


@pytest.mark.parametrize("mode", MODES)
def test_autoregressive_greedy_equals_teacher_forced_argmax_with_state_tokens(mode):
    policy = TokVLAPolicy(state_only(state_mode=mode, decoding="autoregressive")).eval()
    b = state_batch(3, with_action=False)
    b["task"][1] = "reach the goal now please"  # prompts of different lengths: left padding
    codes = policy.generate_codes(b)  # K cached steps
    with torch.no_grad():
        logits = policy.action_logits(b, codes)  # one teacher-forced pass
    assert torch.equal(logits.argmax(-1), codes)
    singles = torch.cat([policy.generate_codes({k: v[i : i + 1] for k, v in b.items()}) for i in range(3)])
    assert torch.equal(singles, codes)  # a sample decodes alike in any batch


def test_parallel_queries_are_distinct_positions():
    policy = TokVLAPolicy(state_only())
    q = policy.action_queries  # (K, D) learned, one per action token
    assert q.shape[0] == policy.n_action_tokens
    assert torch.cdist(q, q)[~torch.eye(q.shape[0], dtype=torch.bool)].min() > 0


@pytest.mark.parametrize("overrides", [{"label_sigma": 0.0, "l1_weight": 0.0}, {}])
def test_action_is_pad_masks_the_loss(overrides):
    policy = TokVLAPolicy(state_only(**overrides))
    b = state_batch(3)
    pad = torch.zeros(3, CHUNK, dtype=torch.bool)
    pad[:, 2:] = True  # the last two steps of every chunk are past the episode's end
    changed = b[ACTION].clone()
    changed[:, 2:] = -changed[:, 2:]
    with torch.no_grad():
        a, _ = policy.forward(dict(b, action_is_pad=pad))
        c, _ = policy.forward(dict(b, **{ACTION: changed, "action_is_pad": pad}))
        d, _ = policy.forward(dict(b, **{ACTION: changed}))  # unpadded: the change counts
        e, _ = policy.forward(dict(b, **{ACTION: changed, "action_is_pad": torch.zeros_like(pad)}))
    torch.testing.assert_close(a, c)
    assert not torch.allclose(a, d)
    torch.testing.assert_close(d, e)


def test_soft_labels_and_l1_term_follow_their_formulas():
    b = state_batch(3)
    hard = TokVLAPolicy(state_only(label_sigma=0.0, l1_weight=0.0))
    soft = TokVLAPolicy(
        state_only(label_sigma=1e-3, l1_weight=0.0)
    )  # a vanishing sigma is the one-hot target
    with torch.no_grad():
        torch.testing.assert_close(hard.forward(b)[0], soft.forward(b)[0])
        wide = TokVLAPolicy(state_only(label_sigma=3.0, l1_weight=0.5))
        loss, info = wide.forward(b)
        logits = wide.action_logits(b)
        p = torch.softmax(logits, -1)
        expected = (p * wide.code_values[None]).sum(-1)  # (B, K) expected bin value
        l1 = (expected - b[ACTION].flatten(1)).abs().mean()
        codes = wide.encode_actions(b[ACTION])
        j = torch.arange(logits.shape[-1]).float()
        q = torch.exp(-((j - codes[..., None]) ** 2) / 18.0)
        q = q / q.sum(-1, keepdim=True)
        ce = -(q * torch.log_softmax(logits, -1)).sum(-1).mean()
    torch.testing.assert_close(torch.tensor(info["l1"]), l1)
    torch.testing.assert_close(loss, ce + 0.5 * l1)


def test_offline_gate_is_the_greedy_first_action_error(caplog):
    policy = TokVLAPolicy(state_only(gate_log_every=2))
    b = state_batch(5)
    with caplog.at_level(logging.INFO, logger="lerobot_policy_tok_vla.modeling_tok_vla"):
        _, info = policy.forward(b)
        _, info = policy.forward(b)
    policy.eval()
    first = policy.predict_action_chunk({k: v for k, v in b.items() if k != ACTION})[:, 0]  # greedy decoding
    want = (first - b[ACTION][:, 0]).abs().mean().item()
    assert info["first_action_mae"] == pytest.approx(want, abs=1e-6)
    assert "tok_vla gate: first-action MAE" in caplog.text and "training batch 2" in caplog.text


@pytest.mark.parametrize("mode", ["vector", "dim"])
def test_state_only_checkpoint_saves_and_loads_the_new_weights(tmp_path, mode):
    policy = TokVLAPolicy(state_only(state_mode=mode))
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-2)
    policy.forward(state_batch(3))[0].backward()
    opt.step()
    policy.eval()
    policy.save_pretrained(tmp_path / "ck")
    loaded = TokVLAPolicy.from_pretrained(tmp_path / "ck")
    sa, sb = policy.state_dict(), loaded.state_dict()
    assert set(sa) == set(sb) and any(k.startswith(("state_proj", "state_dim")) for k in sa)
    assert "action_queries" in sa
    for k in sa:
        assert torch.equal(sa[k], sb[k]), k
    b = state_batch(3, seed=1, with_action=False)
    assert torch.equal(policy.predict_action_chunk(b), loaded.predict_action_chunk(b))


def test_states_of_any_width_up_to_max_state_dim_share_the_weights():
    """Multi-task: a 3-dim and a 5-dim state use the same projection (zero-padded to max_state_dim)."""
    narrow = TokVLAPolicy(state_only(max_state_dim=8))
    feats = dict(narrow.config.input_features, **{OBS_STATE: PolicyFeature(FeatureType.STATE, (5,))})
    wide = TokVLAPolicy(state_only(max_state_dim=8, input_features=feats))
    wide.load_state_dict(narrow.state_dict())  # same parameter shapes whatever the widths
    b = state_batch(2, with_action=False)
    padded = dict(b, **{OBS_STATE: torch.cat([b[OBS_STATE], torch.zeros(2, 1)], dim=1)})
    with torch.no_grad():
        torch.testing.assert_close(narrow.action_logits(b), wide.action_logits(padded))


def test_instruction_override_replaces_the_batch_task():
    """`instruction=` (the swapped-instruction evaluation) acts exactly like that task string in the batch."""
    cfg = state_only()
    policy = TokVLAPolicy(cfg).eval()
    b = state_batch(2, with_action=False)
    b["task"] = [TASKS[0], TASKS[0]]
    swapped = dict(b, task=[TASKS[1], TASKS[1]])
    with torch.no_grad():
        own, other = policy.action_logits(b), policy.action_logits(swapped)
        assert not torch.allclose(own, other)  # the instruction reaches the logits
        policy.config.instruction = TASKS[1]
        torch.testing.assert_close(policy.action_logits(b), other)


def test_state_noise_acts_in_training_only():
    """`state_noise_std` perturbs the states the model reads in training; evaluation reads them as they are."""
    b = state_batch(3)
    plain = TokVLAPolicy(state_only()).train()
    noisy = TokVLAPolicy(state_only(state_noise_std=0.1)).train()
    torch.manual_seed(0)
    assert plain.forward(b)[0] == plain.forward(b)[0]
    assert noisy.forward(b)[0] != noisy.forward(b)[0]
    noisy.eval()
    plain.eval()
    with torch.no_grad():  # same weights (same tiny_seed): no noise at inference
        torch.testing.assert_close(noisy.action_logits(b), plain.action_logits(b))
    with pytest.raises(ValueError, match="state_noise_std"):
        state_only(state_noise_std=-1.0)


def test_expected_readout_is_the_softmax_weighted_bin_centres():
    """`action_readout=expected`: the chunk is sum_j softmax(logits)_j * centre_j per position; tokens unchanged."""
    b = state_batch(3, with_action=False)
    token = TokVLAPolicy(state_only()).eval()
    expected = TokVLAPolicy(state_only(action_readout="expected")).eval()
    with torch.no_grad():
        logits = expected.action_logits(b)  # (B, K, V)
        chunk = expected.predict_action_chunk(b)  # (B, H, A)
        codes = expected._codes  # (B, K) the tokens predict_action_chunk decoded
        centres = expected.code_values  # (K, V)
        want = (logits.softmax(-1) * centres[None]).sum(-1).reshape(3, CHUNK, ACTION_DIM)
        torch.testing.assert_close(chunk, want)
        assert torch.equal(codes, token.generate_codes(b))  # same weights: the same greedy tokens
        lo, hi = centres.min(), centres.max()
        assert (chunk >= lo).all() and (chunk <= hi).all()
    with pytest.raises(ValueError, match="action_readout"):
        state_only(action_readout="expected", action_tokenizer="rvq")
