"""FetchPush's recovering expert (issue 20 item 1): a stateless vector field that corrects a drift instead of lifting
and restarting. Bars: alone >= 48/50 seeds; >= 45/50 with sigma = 0.3 Gaussian noise on the executed actions; the
label changes by at most 1 per cm of gripper motion at random states 6-20 cm from the block. The scripted expert
stays the default (``env.expert``; its demos train better, see docs/notes/recovering-expert.md); its labels jump where its rules
switch."""

from __future__ import annotations

import lerobot_env_embodied as le
import numpy as np
import pytest
from env_helpers import make, rollout
from lerobot_env_embodied.fetch import fetch_expert_action

SEEDS = range(50)
PUSH = "FetchPush-v4"


def _noisy(sigma: float, seed: int):
    rng = np.random.default_rng(10_000 + seed)

    def controller(env, obs):
        a = env.unwrapped.expert_action()
        return np.clip(a + rng.normal(0.0, sigma, a.shape), -1.0, 1.0).astype(np.float32)

    return controller


def _successes(expert: str, sigma: float, seeds=SEEDS) -> list[bool]:
    env = make("fetch", task=PUSH, expert=expert)
    try:
        return [rollout(env, s, None if sigma == 0 else _noisy(sigma, s))[0] for s in seeds]
    finally:
        env.close()


def test_the_scripted_expert_is_the_default_and_recovering_is_selectable():
    assert le.FetchEnv().expert == "scripted"
    assert make("fetch", task=PUSH, expert="recovering").unwrapped.expert == "recovering"


@pytest.mark.slow  # the bars on 50 seeds; the default tier runs the first 10 below
@pytest.mark.parametrize(("sigma", "bar"), [(0.0, 48), (0.3, 45)])
def test_recovering_expert_success(sigma, bar):
    ok = _successes("recovering", sigma)
    assert sum(ok) >= bar, (
        f"{sum(ok)}/50 with sigma={sigma}; failed seeds {[s for s, o in zip(SEEDS, ok) if not o]}"
    )


@pytest.mark.parametrize(("sigma", "bar"), [(0.0, 10), (0.3, 9)])
def test_recovering_expert_success_first_seeds(sigma, bar):
    ok = _successes("recovering", sigma, range(10))
    assert sum(ok) >= bar, f"{sum(ok)}/10 with sigma={sigma} on seeds 0..9"


def test_the_two_experts_differ_and_both_demonstrate():
    env = make("fetch", task=PUSH, expert="scripted")
    env.reset(seed=0)
    scripted = env.unwrapped.expert_action()
    env.close()
    env2 = make("fetch", task=PUSH, expert="recovering")
    env2.reset(seed=0)
    recovering = env2.unwrapped.expert_action()
    env2.close()
    assert not np.allclose(scripted, recovering)  # a different expert answers
    assert sum(_successes("scripted", 0.0, range(10))) == 10


def _label_change_per_cm(expert: str, n: int = 1500, seed: int = 0) -> np.ndarray:
    """|label(x + h u) - label(x)| / |h u| in action units per cm, at random states 6-20 cm from the block."""
    rng = np.random.default_rng(seed)
    obj = np.array([1.3, 0.75, 0.425])
    out = []
    while len(out) < n:
        goal = obj + np.r_[rng.uniform(-0.15, 0.15, 2), 0.0]
        off = np.r_[rng.uniform(-0.2, 0.2, 2), rng.uniform(0.0, 0.1)]  # gripper above the table
        if np.linalg.norm(goal[:2] - obj[:2]) < 0.06 or not 0.06 <= np.linalg.norm(off) <= 0.2:
            continue
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        h = 1e-3  # 1 mm
        env_state = np.r_[obj, np.zeros(9), goal]

        a0, a1 = (
            fetch_expert_action(PUSH, np.r_[g, np.zeros(7)], env_state, expert)
            for g in (obj + off, obj + off + h * u)
        )
        out.append(np.linalg.norm(a1 - a0) / (h * 100))
    return np.array(out)


def test_recovering_labels_change_smoothly_away_from_contact():
    change = _label_change_per_cm("recovering")
    assert change.max() <= 1.0, f"largest label change {change.max():.2f} per cm"
    # the scripted expert's rules switch: somewhere its label jumps (lift vs push vs travel)
    assert _label_change_per_cm("scripted").max() > 5.0


def test_unknown_expert_names_the_choices():
    with pytest.raises(ValueError, match=r"--env.expert= one of \['recovering', 'scripted'\]"):
        le.FetchEnv(expert="oracle")
