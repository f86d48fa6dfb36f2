"""``mixing=per_chunk``: one beta coin per executed chunk, so a chunk runs whole or the expert acts for its length."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lerobot_embodied.dagger.collect import round_gate
from lerobot_embodied.dagger.config import DaggerRunError
from lerobot_embodied.dagger.rollout import Gate, run_batch


class _ZeroPolicy:
    """A learner that always answers the zero action (stands in for a loaded checkpoint)."""

    def reset(self):
        pass

    def select_action(self, obs):
        return torch.zeros(obs["observation.state"].shape[0], 4)


def _bundle():
    ident = lambda x: x  # noqa: E731
    return {"policy": _ZeroPolicy(), "pre": ident, "post": ident, "env_pre": ident, "env_post": ident}


def _who_acted(gate: Gate, seeds: list[int]) -> np.ndarray:
    """(N, T) bool: the executed action was the expert's, per env and step."""
    import gymnasium as gym
    from lerobot_env_embodied import FetchEnv

    from lerobot_embodied.dagger.aggregate import dagger_features

    cfg = FetchEnv(task="FetchReach-v4", episode_length=16)
    envs = [gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs) for _ in seeds]
    try:
        results, _ = run_batch(envs, seeds, env_cfg=cfg, learner=_bundle(), beta=0.5,
                               rngs=[np.random.default_rng(s) for s in seeds], gate=gate,
                               record={"round": 1, "beta": 0.5}, features=dagger_features(cfg))  # fmt: skip
    finally:
        for e in envs:
            e.close()
    return np.stack([[bool(f["intervention"][0]) for f in r.frames] for r in results])


def test_per_chunk_coins_hold_for_whole_chunks_and_per_step_coins_do_not():
    chunked = _who_acted(Gate("beta", chunk=4), [0, 1, 2, 3])  # (4, 16)
    blocks = chunked.reshape(4, 4, 4)  # (N, chunks, Ta)
    assert (blocks == blocks[:, :, :1]).all()  # constant within every chunk
    assert chunked.any() and not chunked.all()  # both the expert and the learner acted
    per_step = _who_acted(Gate("beta"), [0, 1, 2, 3]).reshape(4, 4, 4)
    assert not (per_step == per_step[:, :, :1]).all()


def test_per_chunk_draws_the_first_coin_of_each_chunk_from_the_episode_stream():
    # The same per-episode generator decides: chunk k's coin is that stream's k-th draw.
    got = _who_acted(Gate("beta", chunk=4), [7])[0, ::4]
    rng = np.random.default_rng(7)
    assert got.tolist() == [bool(rng.random() < 0.5) for _ in range(4)]


def test_gate_uses_the_learners_chunk_only_for_per_chunk_mixing(tmp_path):
    from dagger_helpers import tiny_run

    assert (
        round_gate(tiny_run(tmp_path, mixing="per_chunk"), 1).chunk == 4
    )  # the tiny learner's n_action_steps
    assert round_gate(tiny_run(tmp_path), 1).chunk == 1
    assert round_gate(tiny_run(tmp_path, mixing="per_chunk"), 0).chunk == 1  # round 0: expert demos


def test_unknown_mixing_is_refused(tmp_path):
    from dagger_helpers import tiny_run

    from lerobot_embodied.dagger.loop import run_dagger

    with pytest.raises(DaggerRunError, match="mixing must be one of per_step, per_chunk"):
        run_dagger(tiny_run(tmp_path / "run", mixing="chunky"))
    with pytest.raises(DaggerRunError, match="use variant=dagger"):
        run_dagger(tiny_run(tmp_path / "run2", mixing="per_chunk", variant="hg_dagger"))
