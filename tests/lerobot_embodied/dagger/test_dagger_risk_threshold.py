"""Risk gating compares each env's disagreement with the threshold (issue 18 item 9): a threshold between two known
disagreements asks the expert for exactly the env above it, so no constant gate passes."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from lerobot_env_embodied import FetchEnv

from lerobot_embodied.dagger import rollout
from lerobot_embodied.dagger.rollout import Gate, run_batch


class _Policy:
    def reset(self):
        pass


@pytest.mark.parametrize(
    ("threshold", "asked"), [(0.5, [False, True]), (0.1, [True, True]), (0.9, [False, False])]
)
def test_threshold_between_known_disagreements_gates_per_env(monkeypatch, threshold, asked):
    env_cfg = FetchEnv(task="FetchReach-v4")
    action_dim = 4
    # Known disagreement: env 0 is sure (0.2), env 1 is not (0.8), at every step.
    monkeypatch.setattr(
        rollout, "learner_disagreement", lambda bundle, history, samples, g: np.array([0.2, 0.8])
    )
    monkeypatch.setattr(
        rollout, "_learner_actions", lambda bundle, obs, task, history=None: np.zeros((len(obs), action_dim))
    )
    envs = [gym.make(env_cfg.gym_id, disable_env_checker=True, **env_cfg.gym_kwargs) for _ in range(2)]
    try:
        results, _ = run_batch(envs, [3, 4], env_cfg=env_cfg, learner={"policy": _Policy()}, beta=0.0,
                               rngs=[np.random.default_rng(0), np.random.default_rng(1)],
                               gate=Gate("risk", threshold, hold=5))  # fmt: skip
    finally:
        for e in envs:
            e.close()
    for res, ask in zip(results, asked):
        assert res.length > 0
        if ask:  # every step asks again when its hold ends: the expert labels and acts throughout
            assert res.expert_labels == res.expert_executed == res.length and res.takeovers >= 1
        else:
            assert res.expert_labels == res.expert_executed == res.takeovers == 0
