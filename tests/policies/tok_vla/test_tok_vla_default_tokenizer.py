"""The default action tokenizer is quantile: fitted on the dataset's chunks when there is one, even bins without."""

from __future__ import annotations

import logging

import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
from lerobot_policy_tok_vla.tokenizers.data import load_action_chunks
from tok_vla_helpers import CHUNK, make_pixel_dataset, tiny_config


def test_default_quantile_without_a_dataset_has_even_bins_over_the_bounds_and_warns(caplog):
    cfg = tiny_config(n_bins=16)
    assert cfg.action_tokenizer == "quantile"
    with caplog.at_level(logging.WARNING):
        tok = TokVLAPolicy(cfg).action_tokenizer
    assert tok.kind == "quantile" and tok.horizon == CHUNK
    lo, hi = cfg.default_action_bounds
    np.testing.assert_allclose(tok.edges, np.tile(np.linspace(lo, hi, 17), (tok.action_dim, 1)), atol=1e-12)
    assert any("no dataset was given" in r.getMessage() for r in caplog.records)


def test_default_quantile_with_a_dataset_puts_its_edges_at_the_data_quantiles(tmp_path):
    root = make_pixel_dataset(tmp_path / "ds", n_episodes=2, length=20, seed=3)
    meta = LeRobotDataset("local/tok_px", root=root).meta
    cfg = tiny_config(n_bins=8)
    tok = TokVLAPolicy(cfg, dataset_stats=meta.stats, dataset_meta=meta).action_tokenizer
    chunks = load_action_chunks("local/tok_px", str(root), chunk=CHUNK).chunks  # (N, H, A)
    flat = chunks.reshape(-1, chunks.shape[-1])  # ((N H), A)
    expected = np.quantile(flat, np.linspace(0, 1, 9), axis=0).T  # (A, 9)
    np.testing.assert_allclose(tok.edges, expected, atol=1e-6)
    # 40 random actions: their quantiles are not the even grid the no-dataset fallback would give
    assert np.abs(tok.edges - np.linspace(-1, 1, 9)).max() > 1e-3
