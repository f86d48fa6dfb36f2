"""bench/action_tokenizers.py: the compressibility measures on chunks with known answers."""

from __future__ import annotations

import pytest


def test_compressibility_on_known_chunks(load_bench):
    """A constant dim, all-zero chunks, a rank-2 signal: PCA with >= 2 dims is exact, jumps are counted."""
    import numpy as np

    b = load_bench("action_tokenizers")
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 8)
    amp = rng.uniform(-0.5, 0.5, size=(100, 2))
    chunks = np.zeros((100, 8, 3))
    chunks[:, :, 0] = amp[:, :1] * t  # ramps: rank 2 over (dim 0, dim 1); dim 2 constant 0
    chunks[:, :, 1] = amp[:, 1:] * t
    chunks[80:] = 0.0  # 20% all-zero chunks
    chunks[:10, 4:, 0] += 0.5  # 10% of the chunks jump by 0.5 (one more PCA direction)
    c = b.compressibility(chunks, chunks, target_mae=0.01)
    assert c["constant_dims"] == [2]
    assert c["zero_chunks"] == pytest.approx(0.2) and c["jump_chunks"] == pytest.approx(0.1)
    assert c["pca"][4] < 1e-9  # rank 3 (two ramps and one step): 4 PCA dims reconstruct exactly
    assert c["jitter"] < 1e-9  # ramps are monotone: median-3 changes nothing
    errs = [d["mae"] for d in c["dpcm"]]
    assert errs == sorted(errs) and c["dpcm_at_target"]["mae"] <= 0.01
