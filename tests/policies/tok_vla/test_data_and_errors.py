"""Reading chunks from a LeRobotDataset, and bad input raising ValueError naming the problem."""

from __future__ import annotations

import numpy as np
import pytest
from lerobot_policy_tok_vla.tokenizers import make_tokenizer
from lerobot_policy_tok_vla.tokenizers.data import chunk_episodes, load_action_chunks

BINNING = ["uniform", "quantile"]


def test_chunks_come_from_one_episode_each(tiny_dataset):
    res = load_action_chunks("local/tok_test", str(tiny_dataset), chunk=8)
    assert res.chunks.shape == (6 * (40 - 8 + 1), 8, 4) and res.chunks.dtype == np.float32
    assert res.action_names == ["a0", "a1", "a2", "a3"]
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/tok_test", root=tiny_dataset)
    acts = np.asarray(ds.hf_dataset.with_format("numpy")["action"])
    lo = np.asarray(ds.meta.episodes["dataset_from_index"])
    for i in [0, 32, 33, len(res.chunks) - 1]:
        a = lo[res.episode[i]] + res.start[i]
        np.testing.assert_array_equal(res.chunks[i], acts[a : a + 8])
        assert res.start[i] + 8 <= 40  # never crosses into the next episode
    sub = load_action_chunks("local/tok_test", str(tiny_dataset), chunk=8, stride=8, episodes=[4, 5])
    assert sub.chunks.shape == (2 * 5, 8, 4) and set(sub.episode.tolist()) == {4, 5}


def test_chunk_longer_than_any_episode_raises(tiny_dataset):
    with pytest.raises(ValueError, match=r"chunk.*longer than every episode"):
        load_action_chunks("local/tok_test", str(tiny_dataset), chunk=41)
    with pytest.raises(ValueError, match="chunk"):
        chunk_episodes([np.zeros((5, 2))], 0)


def test_dataset_without_action_raises(no_action_dataset):
    with pytest.raises(ValueError, match="no 'action' column"):
        load_action_chunks("local/tok_test", str(no_action_dataset), chunk=4)


def test_unknown_episode_raises(tiny_dataset):
    with pytest.raises(ValueError, match=r"Episodes \[9\]"):
        load_action_chunks("local/tok_test", str(tiny_dataset), chunk=4, episodes=[1, 9])


@pytest.mark.parametrize("kind", BINNING)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_raise(kind, bad):
    x = np.zeros((3, 4, 2))
    x[1, 2, 0] = bad
    with pytest.raises(ValueError, match="non-finite"):
        make_tokenizer(kind).fit(x)
    tok = make_tokenizer(kind).fit(np.random.default_rng(0).normal(size=(3, 4, 2)))
    with pytest.raises(ValueError, match="non-finite"):
        tok.encode(x)


@pytest.mark.parametrize("kind", BINNING)
def test_wrong_rank_and_dim_raise(kind):
    tok = make_tokenizer(kind)
    with pytest.raises(ValueError, match="rank 3"):
        tok.fit(np.zeros((10, 2)))
    tok.fit(np.random.default_rng(0).normal(size=(3, 4, 2)))
    with pytest.raises(ValueError, match="rank 3"):
        tok.encode(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="action dim A=3"):
        tok.encode(np.zeros((1, 4, 3)))


def test_unknown_kind_and_bad_options_raise():
    with pytest.raises(ValueError, match=r"Unknown tokenizer 'bins'.*uniform"):
        make_tokenizer("bins")
    with pytest.raises(ValueError, match="n_bins"):
        make_tokenizer("uniform", n_bins=1)
