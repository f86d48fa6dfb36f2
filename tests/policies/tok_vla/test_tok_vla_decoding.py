"""Constrained decoding: only action ids, exactly K of them, whatever the logits say (fuzzed, adversarial)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy, constrained_pick
from lerobot_policy_tok_vla.tokenizers import make_tokenizer
from tok_vla_helpers import ACTION_DIM, CHUNK, batch, tiny_config

SPECIALS = [math.nan, math.inf, -math.inf, 1e38, -1e38, 0.0]


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    vocab=st.integers(2, 64),
    temperature=st.sampled_from([0.0, 1e-6, 0.5, 1.0, 50.0]),
    special_frac=st.floats(0.0, 1.0),
)
def test_constrained_pick_fuzzed_logits_stay_in_range(seed, vocab, temperature, special_frac):
    rng = np.random.default_rng(seed)
    B = 4  # noqa: N806
    logits = rng.normal(0, 1e3, (B, vocab))
    special = rng.random((B, vocab)) < special_frac
    logits[special] = rng.choice(SPECIALS, size=int(special.sum()))
    lo = torch.as_tensor(rng.integers(0, vocab - 1, B))
    hi = lo + torch.as_tensor(rng.integers(1, vocab + 1, B)).clamp(max=vocab - lo)
    logits_t = torch.as_tensor(logits, dtype=torch.float32)
    # adversary: the best scores sit just outside the allowed range
    for b in range(B):
        if lo[b] > 0:
            logits_t[b, lo[b] - 1] = math.inf
        if hi[b] < vocab:
            logits_t[b, hi[b]] = 1e38
    ids = constrained_pick(logits_t, lo, hi, temperature, torch.Generator().manual_seed(seed))
    assert ids.dtype == torch.int64 and ids.shape == (B,)
    assert ((ids >= lo) & (ids < hi)).all(), (ids, lo, hi)


def test_constrained_pick_is_argmax_inside_the_range():
    logits = torch.tensor([[9.0, 1.0, 3.0, 2.0, 8.0], [0.0, 0.0, 0.0, 0.0, 0.0]])
    ids = constrained_pick(logits, torch.tensor([1, 2]), torch.tensor([4, 5]))
    assert ids.tolist() == [2, 2]  # best inside [1, 4) is id 2; a tie picks the first allowed id


def _adversarial(policy: TokVLAPolicy, monkeypatch, seed: int = 0) -> None:
    """Replace the action-code logits by noise with NaN, +-inf and huge scores (the best often out of range)."""
    real = policy.code_logits
    g = torch.Generator().manual_seed(seed)

    def code_logits(hidden):
        out = real(hidden)
        x = torch.randn(out.shape, generator=g) * 10
        x[..., -1] = 1e9  # the last code: out of every RVQ level's range but the last
        x[..., 0] = math.inf
        return torch.where(torch.rand(x.shape, generator=g) < 0.3, math.nan, x)

    monkeypatch.setattr(policy, "code_logits", code_logits)


@pytest.mark.parametrize("decoding", ["autoregressive", "parallel"])
@pytest.mark.parametrize("temperature", [0.0, 1.0])
def test_policy_decoding_never_leaves_the_action_ids(monkeypatch, decoding, temperature):
    policy = TokVLAPolicy(tiny_config(decoding=decoding, temperature=temperature)).eval()
    _adversarial(policy, monkeypatch)
    for seed in range(3):
        codes = policy.generate_codes(batch(3, seed=seed, with_action=False))
        assert codes.shape == (3, policy.n_action_tokens)
        assert ((codes >= 0) & (codes < policy.action_tokenizer.vocab_size)).all()
        chunk = policy.decode_actions(codes)
        assert chunk.shape == (3, CHUNK, ACTION_DIM) and torch.isfinite(chunk).all()


def test_rvq_positions_keep_their_level_range(monkeypatch):
    rng = np.random.default_rng(0)
    chunks = np.cumsum(rng.normal(0, 0.1, (256, CHUNK, ACTION_DIM)), axis=1).clip(-1, 1)
    tok = make_tokenizer("rvq", levels=3, codebook_size=8, latents=2, steps=10, batch_size=64, progress=False)
    policy = TokVLAPolicy(tiny_config(), action_tokenizer=tok.fit(chunks)).eval()
    assert policy.n_action_tokens == 6
    _adversarial(policy, monkeypatch)
    codes = policy.generate_codes(batch(4, with_action=False))
    level = torch.arange(6) // 2
    assert ((codes >= level * 8) & (codes < (level + 1) * 8)).all()
    policy.decode_actions(codes)  # the RVQ decoder accepts every constrained sequence (it raises otherwise)


def test_fast_pad_is_sticky_and_decodes(monkeypatch):
    rng = np.random.default_rng(0)
    chunks = np.cumsum(rng.normal(0, 0.1, (256, CHUNK, ACTION_DIM)), axis=1).clip(-1, 1)
    tok = make_tokenizer("fast", vocab_size=64).fit(chunks)
    policy = TokVLAPolicy(tiny_config(temperature=1.0), action_tokenizer=tok).eval()
    _adversarial(policy, monkeypatch)
    codes = policy.generate_codes(batch(4, with_action=False))
    pad = tok.pad_id
    for row in codes.tolist():
        if pad in row:
            first = row.index(pad)
            assert all(c == pad for c in row[first:])
    assert policy.decode_actions(codes).shape == (4, CHUNK, ACTION_DIM)


def test_cached_decoding_matches_teacher_forcing_and_batching():
    policy = TokVLAPolicy(tiny_config()).eval()
    b = batch(3, with_action=False)
    codes = policy.generate_codes(b)
    logits = policy.action_logits(b, codes)  # (B, K, V) in one teacher-forced pass
    assert torch.equal(logits.argmax(-1), codes)
    singles = torch.cat([policy.generate_codes({k: v[i : i + 1] for k, v in b.items()}) for i in range(3)])
    assert torch.equal(singles, codes)  # left padding and position ids: a sample decodes alike in any batch


@pytest.mark.parametrize("decoding", ["autoregressive", "parallel"])
def test_embedding_path_matches_the_backbones_own_forward(decoding):
    """Text-state prompt with an image: our embeddings + direct prefix-LM mask = PaliGemma's own forward pass."""
    policy = TokVLAPolicy(tiny_config(state_mode="text", decoding=decoding)).eval()
    b = batch(3, with_action=False)
    b["task"][1] = "reach the goal now please"  # different prompt lengths: left padding
    x, mask = policy.encode_prefix(b)
    enc = policy.encode_prompt(b)  # the processor's ids of the same prompt
    assert int(mask.sum()) == int(enc["attention_mask"].sum())
    with torch.no_grad():
        ours = policy._run(x, mask, torch.ones_like(mask), use_cache=False).last_hidden_state[mask]
        own = policy.vlm.model(**enc, use_cache=False).last_hidden_state  # HF's own prefix-LM mask
    theirs = own[enc["attention_mask"].bool()]
    torch.testing.assert_close(ours, theirs, rtol=0, atol=1e-5)


def test_fast_chunks_longer_than_k_are_cut_and_counted():
    rng = np.random.default_rng(0)
    chunks = np.cumsum(rng.normal(0, 0.1, (256, CHUNK, ACTION_DIM)), axis=1).clip(-1, 1)
    tok = make_tokenizer("fast", vocab_size=64).fit(chunks)
    policy = TokVLAPolicy(tiny_config(max_action_tokens=2), action_tokenizer=tok)
    b = batch(4)
    codes = policy.encode_actions(b["action"])
    assert codes.shape == (4, 2)
    assert policy.n_truncated_chunks == int((tok.lengths(tok.encode(b["action"].numpy())) > 2).sum()) > 0
