"""`bench/tok_vla.py --multitask --early-weight W --early-frames F`: the training-frame sampler.

Frames among the first F of their episode get weight W, the others 1; W = 1 (the default) or F = 0 keeps the
uniform `torch.randint` draw the loop used before the option, so a default run is bit-identical to an older one.
"""

from __future__ import annotations

import pytest
import torch


@pytest.fixture
def bench(load_bench):
    return load_bench("tok_vla")


def _frame_index(lengths: list[int]) -> torch.Tensor:
    return torch.cat([torch.arange(n) for n in lengths])  # (N,) step within each episode


def test_weights_are_w_on_early_frames_and_one_elsewhere(bench):
    fi = _frame_index([5, 3, 6])
    w = bench.early_frame_weights(fi, early_weight=4.0, early_frames=2)
    expected = torch.tensor([4, 4, 1, 1, 1, 4, 4, 1, 4, 4, 1, 1, 1, 1], dtype=torch.float64)
    assert torch.equal(w, expected)
    # F longer than an episode weights the whole episode.
    w = bench.early_frame_weights(fi, early_weight=0.5, early_frames=4)
    assert torch.equal(w, torch.where(fi < 4, 0.5, 1.0).double())
    assert w[5:8].eq(0.5).all()


def test_default_leaves_uniform_draw_unchanged(bench):
    fi = _frame_index([50] * 7)
    assert bench.early_frame_weights(fi, early_weight=1.0, early_frames=12) is None
    assert bench.early_frame_weights(fi, early_weight=5.0, early_frames=0) is None
    g_new, g_old = torch.Generator().manual_seed(0), torch.Generator().manual_seed(0)
    for _ in range(20):  # the loop's draw before the option: torch.randint(0, n, (B,), generator=g)
        assert torch.equal(
            bench.draw_batch(len(fi), 32, g_new, None), torch.randint(0, len(fi), (32,), generator=g_old)
        )


def test_weighted_draw_is_weighted_random_sampler_and_oversamples(bench):
    fi = _frame_index([50] * 40)
    w = bench.early_frame_weights(fi, early_weight=5.0, early_frames=12)
    g, g_ref = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    sampler = torch.utils.data.WeightedRandomSampler(w, 32, replacement=True, generator=g_ref)
    for _ in range(5):
        assert bench.draw_batch(len(fi), 32, g, w).tolist() == list(sampler)
    draws = torch.cat([bench.draw_batch(len(fi), 256, g, w) for _ in range(100)])  # (25600,)
    share = (fi[draws] < 12).double().mean().item()
    expected = 12 * 5 / (12 * 5 + 38)  # 0.61, vs 12 / 50 = 0.24 uniform
    assert abs(share - expected) < 0.02, share


def test_bad_options_raise(bench):
    fi = _frame_index([10])
    with pytest.raises(ValueError, match="early_weight"):
        bench.early_frame_weights(fi, early_weight=0.0, early_frames=3)
    with pytest.raises(ValueError, match="early_frames"):
        bench.early_frame_weights(fi, early_weight=2.0, early_frames=-1)
    with pytest.raises(ValueError, match="one per training frame"):
        bench.draw_batch(11, 4, torch.Generator().manual_seed(0), torch.ones(10, dtype=torch.float64))


def test_cli_defaults_are_uniform(bench, monkeypatch):
    seen = {}

    def fake_run(*args, **kwargs):
        seen.update(kwargs)
        raise SystemExit(0)

    monkeypatch.setattr(bench, "run_multitask", fake_run)
    with pytest.raises(SystemExit):
        bench.multitask_main(["--multitask"])
    assert seen["early_weight"] == 1.0 and seen["early_frames"] == 0
    with pytest.raises(SystemExit):
        bench.multitask_main(["--multitask", "--early-weight", "5", "--early-frames", "12"])
    assert seen["early_weight"] == 5.0 and seen["early_frames"] == 12
