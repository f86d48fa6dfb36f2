"""FAST tokenizer: round trip within its scale, variable K with padding, decode repairs fuzzed sequences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lerobot_policy_tok_vla.tokenizers import FASTTokenizer


def smooth(n: int, h: int = 10, a: int = 3, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, h)[None, :, None]
    amp, freq, phase = rng.normal(size=(3, n, 1, a))
    return np.clip(amp * np.sin(2 * np.pi * np.abs(freq) * t + phase), -2, 2)


@pytest.fixture(scope="module")
def fitted():
    return FASTTokenizer(scale=10.0, vocab_size=300, bounds="minmax").fit(smooth(400))


@pytest.mark.parametrize("scale", [2.0, 10.0, 50.0])
def test_round_trip_within_its_scale(scale):
    x = smooth(200, seed=1)
    tok = FASTTokenizer(
        scale=scale, vocab_size=2 * int(np.ceil(np.sqrt(10) * scale)) + 200, bounds="minmax"
    ).fit(x)
    rec = tok.decode(tok.encode(x))
    assert tok.n_repaired == 0 and tok.n_clipped == 0
    half_range = (tok.high - tok.low) / 2  # (A,)
    rms = np.sqrt(((rec - x) ** 2).mean(axis=1))  # (B, A) per chunk and dim
    assert (rms <= 0.5 / scale * half_range * (1 + 1e-4) + 1e-6).all()


def test_tokens_are_padded_and_compress_smooth_chunks(fitted):
    x = smooth(50, seed=2)
    codes = fitted.encode(x)
    lens = fitted.lengths(codes)
    assert codes.shape == (50, lens.max()) and codes.dtype == np.int64
    assert (codes[np.arange(codes.shape[1])[None, :] >= lens[:, None]] == fitted.pad_id).all()
    assert codes.max() < fitted.vocab_size <= 300
    assert fitted.tokens_per_chunk < 10 * 3  # BPE merges: fewer tokens than H * A coefficients


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_decode_repairs_fuzzed_sequences(fitted, data):
    x = smooth(4, seed=3)
    codes = fitted.encode(x)
    fuzzed = data.draw(
        st.lists(
            st.lists(st.integers(-5, fitted.vocab_size + 5), min_size=0, max_size=3 * codes.shape[1]),
            min_size=1,
            max_size=4,
        ).map(lambda rows: [r + [fitted.pad_id] * (3 * codes.shape[1] - len(r)) for r in rows])
    )
    before = fitted.n_repaired
    rec = fitted.decode(np.array(fuzzed, dtype=np.int64))
    assert rec.shape == (len(fuzzed), 10, 3) and np.isfinite(rec).all()
    assert (rec >= fitted.low - 1e-5).all() and (rec <= fitted.high + 1e-5).all()
    assert fitted.n_repaired >= before


def test_repairs_are_counted_and_nearest_valid_chunk(fitted):
    x = smooth(3, seed=4)
    codes = fitted.encode(x)
    n0 = fitted.n_repaired
    fitted.decode(codes)
    assert fitted.n_repaired == n0  # well-formed: nothing repaired
    bad = codes.copy()
    bad[0, 0] = fitted.vocab_size + 7  # unknown id
    bad[1, :] = fitted.pad_id  # empty sequence -> all-zero coefficients -> the range's midpoint
    rec = fitted.decode(bad)
    assert fitted.n_repaired == n0 + 2
    np.testing.assert_allclose(rec[1], np.broadcast_to((fitted.low + fitted.high) / 2, (10, 3)), atol=1e-5)
    np.testing.assert_allclose(rec[2], fitted.decode(codes[2:3])[0])


def test_fast_rejects_bad_input(fitted):
    with pytest.raises(ValueError, match="non-finite"):
        fitted.encode(np.full((1, 10, 3), np.inf))
    with pytest.raises(ValueError, match="H=10"):
        fitted.encode(np.zeros((1, 5, 3)))
    with pytest.raises(ValueError, match="vocab_size"):
        FASTTokenizer(scale=10, vocab_size=20).fit(smooth(10))
