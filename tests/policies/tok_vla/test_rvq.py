"""RVQ tokenizer: shapes, level prefixes, error shrinking with levels, training beating its k-means init, seeds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from lerobot_policy_tok_vla.tokenizers import RVQTokenizer, make_tokenizer

TINY = dict(
    levels=4, codebook_size=32, latents=2, latent_dim=6, hidden=32, steps=150, batch_size=64, progress=False
)


def smooth_chunks(n: int, h: int = 8, a: int = 3, seed: int = 0) -> np.ndarray:
    """Smooth random trajectories (B, H, A): a few sinusoids, like controller outputs."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, h)[None, :, None]
    amp, freq, phase = rng.normal(size=(3, n, 1, a))
    return (amp * np.sin(2 * np.pi * (0.3 + 0.5 * np.abs(freq)) * t + phase)).astype(np.float32)


@pytest.fixture(scope="module")
def data():
    return smooth_chunks(600), smooth_chunks(200, seed=1)


@pytest.fixture(scope="module")
def fitted(data):
    return RVQTokenizer(**TINY).fit(data[0])


def test_shapes_vocab_and_level_major_tokens(fitted, data):
    _, test = data
    codes = fitted.encode(test)
    assert codes.shape == (200, 8) and codes.dtype == np.int64
    assert fitted.tokens_per_chunk == 8 and fitted.vocab_size == 4 * 32
    level = np.repeat(np.arange(4), 2)  # level-major: [l1 l1 l2 l2 ...]
    assert ((codes // 32) == level).all()
    np.testing.assert_array_equal(fitted.encode(test, n_levels=2), codes[:, :4])  # prefix property
    assert fitted.decode(codes).shape == test.shape


def test_error_shrinks_as_levels_are_added(fitted, data):
    _, test = data
    codes = fitted.encode(test)
    errs = [np.abs(fitted.decode(codes[:, : 2 * q]) - test).mean() for q in range(1, 5)]
    assert all(b < a for a, b in itertools.pairwise(errs)), errs
    assert errs[-1] < 0.6 * errs[0]


def test_training_beats_its_kmeans_init(data):
    """Same seed, same k-means initialisation (steps=0 is the init alone); training must cut held-out error.

    With a random encoder / decoder (pca_init=False) the k-means codebooks sit on random projections; with the
    default PCA start the init is already close to optimal on these near-linear chunks, so we check it does not
    get worse.
    """
    train, test = data

    def err(tok):
        return np.abs(tok.decode(tok.encode(test)) - test).mean()

    for pca_init, factor in [(False, 0.6), (True, 1.05)]:
        kw = {**TINY, "pca_init": pca_init, "steps": 200}
        init = RVQTokenizer(**{**kw, "steps": 0}).fit(train)
        trained = RVQTokenizer(**kw).fit(train)
        assert err(trained) < factor * err(init), (pca_init, err(init), err(trained))
        assert trained.history[0]["step"] == 0 and "mse" in trained.history[-1]


def test_logs_codebook_usage_and_perplexity(fitted, data):
    last = fitted.history[-1]
    assert len(last["usage"]) == 4 and all(0 < u <= 1 for u in last["usage"])
    assert all(1 <= p <= 32 for p in last["perplexity"])
    u = fitted.usage(fitted.encode(data[1]))
    assert len(u["usage"]) == 4 and u["perplexity"][0] > 4  # dead-code revival keeps codes in use


def test_same_seed_same_codes_and_global_rng_untouched(data):
    train, test = data
    torch.manual_seed(123)
    before = torch.get_rng_state()
    np_before = np.random.get_state()[1].copy()
    kw = {**TINY, "steps": 30}
    a = RVQTokenizer(**kw, seed=3).fit(train)
    assert torch.equal(torch.get_rng_state(), before)
    assert (np.random.get_state()[1] == np_before).all()
    b = RVQTokenizer(**kw, seed=3).fit(train)
    c = RVQTokenizer(**kw, seed=4).fit(train)
    np.testing.assert_array_equal(a.encode(test), b.encode(test))
    assert not np.array_equal(a.encode(test), c.encode(test))


def test_rvq_rejects_bad_input(fitted):
    with pytest.raises(ValueError, match="fitted on chunks of H=8"):
        fitted.encode(np.zeros((2, 9, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        fitted.encode(np.full((2, 8, 3), np.nan))
    with pytest.raises(ValueError, match="rank 3"):
        fitted.encode(np.zeros((8, 3)))
    with pytest.raises(ValueError, match="K=3"):
        fitted.decode(np.zeros((1, 3), dtype=np.int64))
    with pytest.raises(ValueError, match="outside their level"):
        fitted.decode(np.zeros((1, 4), dtype=np.int64))  # level-2 positions need ids in [32, 64)
    with pytest.raises(ValueError, match="levels"):
        make_tokenizer("rvq", levels=0)


def test_a_latent_below_the_chunk_rank_caps_the_error(data):
    """``latents * latent_dim`` below the chunks' rank truncates before anything is quantized (the encoder's linear
    part starts as PCA), so the error stays near PCA truncation; a latent as large as the chunk gets well below it."""
    train, test = data
    x, y = train.reshape(len(train), -1), test.reshape(len(test), -1)  # (N, H*A)
    mu = x.mean(0)
    _, _, vh = np.linalg.svd(x - mu, full_matrices=False)
    pca3 = np.abs((y - mu) @ vh[:3].T @ vh[:3] + mu - y).mean()  # best 3-dim linear code, unquantized

    def err(latent_dim):
        tok = RVQTokenizer(**{**TINY, "latents": 1, "latent_dim": latent_dim}).fit(train)
        return np.abs(tok.decode(tok.encode(test)) - test).mean()

    small, full = err(3), err(x.shape[1])
    assert small > 0.9 * pca3, (small, pca3)
    assert full < 0.75 * small, (full, small)
