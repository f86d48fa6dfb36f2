"""``env.expert_plan(H)``: the expert's H-step rollout on a copy of the simulator state, restored bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from lerobot_env_embodied import FetchEnv, ObstacleEnv

H = 6


def _make(cfg):
    return gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)


def _physics(env) -> dict[str, np.ndarray]:
    u = env.unwrapped
    d = u._raw.unwrapped.data if hasattr(u, "_raw") else u.data
    return {k: getattr(d, k).copy() for k in ("qpos", "qvel", "act", "mocap_pos", "mocap_quat", "qacc_warmstart",
                                              "site_xpos", "ctrl")} | {"time": np.array(d.time)}  # fmt: skip


@pytest.mark.parametrize(
    "cfg",
    [
        FetchEnv(task="FetchPush-v4", episode_length=30),
        FetchEnv(task="FetchPickAndPlace-v4", episode_length=30, perturb={"action_noise": 0.2}),
        ObstacleEnv(),
    ],
    ids=["push", "pick_place_noisy", "obstacle"],
)
def test_planning_at_every_step_leaves_the_episode_bit_identical(cfg):
    """An episode that plans before every step sees exactly the observations, rewards, infos and physics of the
    same episode without plans (the perturbation noise stream included: a plan draws no random number)."""
    planned, plain = _make(cfg), _make(cfg)
    try:
        obs_a, _ = planned.reset(seed=5)
        obs_b, _ = plain.reset(seed=5)
        for t in range(30):
            plan = planned.unwrapped.expert_plan(H)  # (H, A)
            assert plan.shape == (H, planned.action_space.shape[0]) and plan.dtype == np.float32
            assert np.isfinite(plan).all()
            for k in obs_a:
                assert np.array_equal(obs_a[k], obs_b[k]), (t, k)
            for k, v in _physics(planned).items():
                assert np.array_equal(v, _physics(plain)[k]), (t, k)
            act = planned.unwrapped.expert_action()
            assert np.array_equal(plan[0], act)  # row 0 is the label at this state
            obs_a, r_a, term_a, trunc_a, info_a = planned.step(act)
            obs_b, r_b, term_b, trunc_b, info_b = plain.step(plain.unwrapped.expert_action())
            assert (r_a, term_a, trunc_a) == (r_b, term_b, trunc_b)
            assert info_a == info_b
            if term_a or trunc_a:
                break
    finally:
        planned.close()
        plain.close()


@pytest.mark.parametrize("task", ["FetchPush-v4", "FetchPickAndPlace-v4"])
def test_the_plan_is_what_the_expert_does_when_executed_from_that_state(task):
    """On the deterministic (unperturbed) env, executing the expert for H steps from s_t answers the plan's rows."""
    env = _make(FetchEnv(task=task))
    try:
        env.reset(seed=2)
        for _ in range(7):
            env.step(env.unwrapped.expert_action())
        plan = env.unwrapped.expert_plan(H)
        executed = []
        for _ in range(H):
            executed.append(env.unwrapped.expert_action())
            env.step(executed[-1])
        np.testing.assert_array_equal(plan, np.stack(executed))
        assert not np.allclose(plan, plan[:1])  # the expert moves: the rows are not one repeated action
    finally:
        env.close()


def test_a_plan_runs_past_the_episode_end():
    """At the last step of an episode the plan still has H real expert steps (the raw simulator has no limit)."""
    env = _make(FetchEnv(task="FetchReach-v4", episode_length=4))
    try:
        env.reset(seed=0)
        for _ in range(3):
            env.step(env.unwrapped.expert_action())
        plan = env.unwrapped.expert_plan(H)
        assert plan.shape == (H, 4) and np.isfinite(plan).all()
        *_, truncated, _ = env.step(env.unwrapped.expert_action())
        assert truncated  # the plan did not advance the time limit
    finally:
        env.close()


@pytest.mark.parametrize("horizon", [0, -2, 2.5])
def test_a_bad_horizon_is_refused_by_name(horizon):
    env = _make(ObstacleEnv())
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match=f"integer >= 1.*got {horizon!r}"):
            env.unwrapped.expert_plan(horizon)
    finally:
        env.close()
