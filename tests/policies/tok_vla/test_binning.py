"""Property tests (hypothesis) for the binning tokenizers: uniform and quantile."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from lerobot_policy_tok_vla.tokenizers import QuantileTokenizer, UniformTokenizer, make_tokenizer

FINITE = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False, allow_infinity=False, width=32)


def chunk_arrays(max_b: int = 6, max_h: int = 5, max_a: int = 3):
    shapes = st.tuples(st.integers(1, max_b), st.integers(1, max_h), st.integers(1, max_a))
    return shapes.flatmap(lambda s: arrays(np.float64, s, elements=FINITE))


@settings(max_examples=60, deadline=None)
@given(x=chunk_arrays(), n_bins=st.integers(2, 300))
def test_uniform_round_trip_within_half_a_bin(x, n_bins):
    tok = UniformTokenizer(n_bins=n_bins).fit(x)
    codes = tok.encode(x)
    assert codes.dtype == np.int64 and codes.shape == (x.shape[0], x.shape[1] * x.shape[2])
    assert codes.min() >= 0 and codes.max() < n_bins
    err = np.abs(tok.decode(codes).astype(np.float64) - x)
    half = tok.bin_width / 2
    assert (err <= half * (1 + 1e-6) + 1e-5 * np.abs(x)).all()
    assert tok.n_clipped == 0  # minmax bounds: nothing is out of range on the fitting data


@settings(max_examples=40, deadline=None)
@given(lo=st.floats(-10, 0), width=st.floats(0.1, 20), n_bins=st.integers(2, 512))
def test_uniform_has_exactly_n_bins(lo, width, n_bins):
    """Fitted on [lo, lo + width], a fine sweep of the range hits exactly N distinct codes (not N - 1)."""
    tok = UniformTokenizer(n_bins=n_bins).fit(np.array([[[lo]], [[lo + width]]]))
    assert tok.edges.shape == (1, n_bins + 1) and tok.centers.shape == (1, n_bins)
    sweep = np.linspace(lo, lo + width, 8 * n_bins + 1)[:, None, None]
    codes = tok.encode(sweep)
    assert np.unique(codes).size == n_bins
    assert codes.min() == 0 and codes.max() == n_bins - 1
    # the bin centres encode to themselves
    assert (tok.encode(tok.centers.T[:, None, :]).ravel() == np.arange(n_bins)).all()


def test_openvla_edges_versus_bins_slip():
    """np.linspace(-1, 1, 256) as *edges* gives 255 bins; ours gives 256 over [-1, 1]."""
    tok = UniformTokenizer(n_bins=256).set_bounds([-1.0], [1.0])
    x = np.linspace(-1, 1, 10_001)[:, None, None]
    assert np.unique(tok.encode(x)).size == 256
    assert np.unique(np.digitize(x.ravel(), np.linspace(-1, 1, 256))).size == 256  # 255 bins + the right edge
    assert tok.bin_width[0] == pytest.approx(2 / 256)


@settings(max_examples=40, deadline=None)
@given(x=chunk_arrays(), shift=st.floats(0.5, 100.0), n_bins=st.integers(2, 64))
def test_uniform_clips_and_counts_out_of_range(x, shift, n_bins):
    tok = UniformTokenizer(n_bins=n_bins).fit(x)
    span = float(tok.high.max() - tok.low.min()) + 1.0
    y = np.concatenate([x, x + span + shift, x - span - shift])
    mask = tok.out_of_range(y)
    assert mask[: len(x)].sum() == 0 and mask[len(x) :].all()
    codes = tok.encode(y)
    assert tok.n_clipped == x.size * 2 and tok.n_values_seen == y.size
    assert tok.clip_rate == pytest.approx(2 / 3)
    assert codes.min() >= 0 and codes.max() < n_bins
    rec = tok.decode(codes)
    assert (rec >= tok.low - 1e-4).all() and (rec <= tok.high + 1e-4).all()


def test_uniform_q01_q99_bounds_clip_the_tails():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(1000, 4, 2))
    tok = UniformTokenizer(n_bins=256, bounds="q01_q99").fit(x)
    np.testing.assert_allclose(tok.low, np.quantile(x.reshape(-1, 2), 0.01, axis=0))
    tok.encode(x)
    assert 0.015 < tok.clip_rate < 0.025  # about 2% of the values lie outside [q01, q99]
    with pytest.raises(ValueError, match="bounds"):
        UniformTokenizer(bounds="q05")


@settings(max_examples=60, deadline=None)
@given(x=chunk_arrays(max_b=20), n_bins=st.integers(2, 100))
def test_quantile_round_trip_within_half_its_bin(x, n_bins):
    tok = QuantileTokenizer(n_bins=n_bins).fit(x)
    codes = tok.encode(x)
    assert codes.min() >= 0 and codes.max() < n_bins
    flat = x.reshape(x.shape[0], -1)
    A = x.shape[2]  # noqa: N806 (axis letter)
    rec = tok.decode(codes).reshape(flat.shape).astype(np.float64)
    dims = np.tile(np.arange(A), x.shape[1])
    width = (
        tok.edges[dims[None, :], codes + 1] - tok.edges[dims[None, :], codes]
    )  # (B, K) the value's bin width
    assert (np.abs(rec - flat) <= width / 2 * (1 + 1e-6) + 1e-5 * np.abs(flat) + 1e-7).all()


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n_bins=st.integers(2, 128))
def test_quantile_has_exactly_n_equal_mass_bins_on_continuous_data(seed, n_bins):
    rng = np.random.default_rng(seed)
    x = rng.standard_cauchy(size=(n_bins * 20, 1, 1))  # heavy tails: uniform bins would waste most codes
    tok = QuantileTokenizer(n_bins=n_bins).fit(x)
    counts = np.bincount(tok.encode(x).ravel(), minlength=n_bins)
    assert (counts > 0).sum() == n_bins
    assert counts.max() - counts.min() <= 2  # equal mass


def test_quantile_atoms_decode_exactly():
    """Saturated actions (many exact +-1) get zero-width bins: no gripper sign flip, no error."""
    rng = np.random.default_rng(1)
    x = np.concatenate([np.full(300, -1.0), np.full(300, 1.0), rng.uniform(-1, 1, 400)])[:, None, None]
    tok = QuantileTokenizer(n_bins=32).fit(x)
    rec = tok.decode(tok.encode(np.array([[[-1.0]], [[1.0]]])))
    np.testing.assert_array_equal(rec.ravel(), [-1.0, 1.0])


def test_quantile_uses_finer_bins_where_data_is_dense():
    rng = np.random.default_rng(2)
    dense = rng.normal(scale=0.01, size=(5000, 1, 1))
    x = np.concatenate([dense, rng.uniform(-1, 1, size=(250, 1, 1))])  # 95% near 0, 5% spread over [-1, 1]
    q = QuantileTokenizer(n_bins=64).fit(x)
    u = UniformTokenizer(n_bins=64).fit(x)
    err_q = np.abs(q.decode(q.encode(dense)) - dense).mean()
    err_u = np.abs(u.decode(u.encode(dense)) - dense).mean()
    assert err_q < err_u / 2


def test_binning_decode_rejects_bad_tokens():
    tok = make_tokenizer("uniform", n_bins=8).fit(np.zeros((2, 3, 2)) + np.arange(2))
    with pytest.raises(ValueError, match="multiple of the action dim"):
        tok.decode(np.zeros((1, 5), dtype=np.int64))
    with pytest.raises(ValueError, match=r"\[0, 8\)"):
        tok.decode(np.full((1, 4), 8))
    with pytest.raises(ValueError, match="rank 2"):
        tok.decode(np.zeros(4, dtype=np.int64))
