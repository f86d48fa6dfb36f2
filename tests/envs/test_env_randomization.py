"""Domain randomization: off by default, changes physics, reproducible from the seed, nominal values restored."""

from __future__ import annotations

import json

import lerobot_env_embodied as le
import numpy as np
import pytest
from env_helpers import make

FULL = {"friction": [0.5, 1.5], "mass_scale": [0.5, 2.0], "damping_scale": [0.5, 2.0]}


def _object_trajectory(env, seed: int, actions: np.ndarray) -> np.ndarray:
    """(T, De) environment_state under a fixed open-loop action sequence (A per step)."""
    obs, _ = env.reset(seed=seed)
    out = [obs["environment_state"]]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs["environment_state"])
    return np.stack(out)


def _push_actions(env, seed: int) -> np.ndarray:
    """The expert's actions of one nominal episode, replayed open loop later: (T, 4)."""
    env.reset(seed=seed)
    actions = []
    for _ in range(30):
        a = env.unwrapped.expert_action()
        actions.append(a)
        env.step(a)
    return np.stack(actions)


def test_off_by_default_and_no_info():
    env = make("fetch", task="FetchPush-v4")
    _, info = env.reset(seed=0)
    assert "randomization" not in info
    env.close()


@pytest.mark.parametrize("key", ["friction", "mass_scale"])
def test_randomization_changes_block_trajectory(key):
    """The same action sequence pushes the block differently under different sampled physics."""
    nominal = make("fetch", task="FetchPush-v4")
    actions = _push_actions(nominal, seed=1)
    base = _object_trajectory(nominal, 1, actions)
    env = make("fetch", task="FetchPush-v4", randomize=le.RandomizationConfig(**{key: [0.2, 0.3]}))
    changed = _object_trajectory(env, 1, actions)
    np.testing.assert_allclose(changed[0], base[0])  # same initial state: randomization has its own stream
    assert np.max(np.abs(changed[:, :3] - base[:, :3])) > 0.005  # block position differs by > 5 mm
    nominal.close()
    env.close()


def test_obstacle_randomization_changes_puck_motion():
    actions = np.tile(np.array([[0.0, 1.0]], np.float32), (10, 1))
    trajs = {}
    for name, rnd in [("nominal", None), ("slippery", {"friction": [2.0, 2.0], "mass_scale": [3.0, 3.0]})]:
        env = make("obstacle", randomize=le.RandomizationConfig(**(rnd or {})))
        env.reset(seed=0)
        trajs[name] = np.stack([env.step(a)[0]["agent_pos"] for a in actions])
        env.close()
    assert np.max(np.abs(trajs["nominal"] - trajs["slippery"])) > 0.01


@pytest.mark.parametrize("env_type", ["fetch", "obstacle"])
def test_sampled_values_in_info_reproducible_and_in_range(env_type):
    env = make(env_type, randomize=le.RandomizationConfig(**FULL))
    infos = [env.reset(seed=s)[1]["randomization"] for s in (0, 1, 0)]
    assert infos[0] == infos[2] and infos[0] != infos[1]
    for sampled in infos:
        assert set(sampled) == set(FULL)
        for k, v in sampled.items():
            assert type(v) is float and FULL[k][0] <= v <= FULL[k][1]
        json.dumps(sampled)
    # the model really holds the sampled values
    env.reset(seed=5)
    rnd = env.unwrapped._randomizer
    m = rnd.model
    sampled = env.reset(seed=5)[1]["randomization"]
    np.testing.assert_allclose(m.geom_friction[rnd.friction_geoms, 0], sampled["friction"])
    np.testing.assert_allclose(
        m.body_mass[rnd.mass_bodies], rnd.nominal_mass[rnd.mass_bodies] * sampled["mass_scale"]
    )
    np.testing.assert_allclose(
        m.dof_damping[rnd.damping_dofs], rnd.nominal_damping[rnd.damping_dofs] * sampled["damping_scale"]
    )
    # autoreset (no seed) keeps drawing new, in-range values
    assert env.reset()[1]["randomization"] != env.reset()[1]["randomization"]
    env.close()


def test_friction_set_on_both_touching_surfaces():
    env = make("fetch", task="FetchPush-v4", randomize=le.RandomizationConfig(friction=[0.7, 0.7]))
    env.reset(seed=0)
    import mujoco

    m = env.unwrapped._randomizer.model
    table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "table0")
    block = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "object0")
    for body in (table, block):
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body]
        assert geoms and np.allclose(m.geom_friction[geoms, 0], 0.7)
    env.close()


def test_nominal_values_restored_before_each_sample():
    env = make("obstacle", randomize=le.RandomizationConfig(mass_scale=[2.0, 3.0]))
    rnd = env.unwrapped._randomizer
    for seed in range(5):  # scales never compound across episodes
        s = env.reset(seed=seed)[1]["randomization"]["mass_scale"]
        np.testing.assert_allclose(
            rnd.model.body_mass[rnd.mass_bodies], rnd.nominal_mass[rnd.mass_bodies] * s
        )
    rnd.ranges = dict.fromkeys(rnd.ranges)  # switch off: the next episode is nominal again
    env.reset(seed=0)
    np.testing.assert_array_equal(rnd.model.body_mass, rnd.nominal_mass)
    np.testing.assert_array_equal(rnd.model.geom_friction, rnd.nominal_friction)
    np.testing.assert_array_equal(rnd.model.dof_damping, rnd.nominal_damping)
    env.close()


def test_experts_still_succeed_under_moderate_randomization():
    env = make(
        "fetch",
        task="FetchPush-v4",
        randomize=le.RandomizationConfig(
            friction=[0.7, 1.3], mass_scale=[0.8, 1.2], damping_scale=[0.8, 1.2]
        ),
    )
    from env_helpers import rollout

    rate = np.mean([rollout(env, s, stop_on_success=True)[0] for s in range(20)])
    env.close()
    assert rate >= 0.9
