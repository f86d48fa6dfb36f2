"""bench/dagger_probe_mlp.py's smooth FetchPush expert: continuous where the scripted one switches, equal elsewhere."""

import re

import lerobot_env_embodied  # noqa: F401
import numpy as np
import pytest
from lerobot_env_embodied.fetch import fetch_expert_action

OBJ = np.array([1.3, 0.75, 0.425])
GOAL = OBJ + np.array([0.15, 0.0, 0.0])  # block->goal along +x: "along" is dx, "lateral" is dy


def _scripted(grip: np.ndarray, obj: np.ndarray = OBJ, goal: np.ndarray = GOAL) -> np.ndarray:
    agent = np.zeros(10)
    agent[:3] = grip
    state = np.zeros(15)
    state[0:3], state[12:15] = obj, goal
    return fetch_expert_action("FetchPush-v4", agent, state, "scripted")[:3].astype(np.float64)


# (name, gripper offset from the block at a threshold, goal, what moves across it, unit direction of the move)
_CROSSINGS = [
    ("lateral 1.5 cm", [-0.055, 0.015, 0.0], GOAL, "grip", [0.0, 1.0, 0.0]),
    ("along -3 cm", [-0.03, 0.0, 0.0], GOAL, "grip", [1.0, 0.0, 0.0]),
    ("along -9 cm", [-0.09, 0.0, 0.0], GOAL, "grip", [1.0, 0.0, 0.0]),
    ("below block + 2 cm", [-0.055, 0.0, 0.02], GOAL, "grip", [0.0, 0.0, 1.0]),
    ("below block + 3.5 cm", [-0.055, 0.04, 0.035], GOAL, "grip", [0.0, 0.0, 1.0]),
    ("hold within 2 cm", [-0.055, 0.0, 0.0], OBJ + np.array([0.02, 0.0, 0.0]), "obj", [1.0, 0.0, 0.0]),
]


@pytest.mark.parametrize("name, offset, goal, moves, direction", _CROSSINGS, ids=[c[0] for c in _CROSSINGS])
def test_smooth_expert_is_continuous_across_thresholds(load_bench, name, offset, goal, moves, direction):
    probe = load_bench("dagger_probe_mlp")
    step = 1e-6 * np.asarray(direction)  # metres either side of the threshold
    grip = OBJ + np.asarray(offset)
    states = (
        [(grip - step, OBJ), (grip + step, OBJ)]
        if moves == "grip"
        else [(grip, OBJ - step), (grip, OBJ + step)]
    )
    scripted = [_scripted(g, o, goal) for g, o in states]
    smooth = [probe.smooth_push_expert(g, o, goal) for g, o in states]
    s_jump, m_jump = np.linalg.norm(scripted[1] - scripted[0]), np.linalg.norm(smooth[1] - smooth[0])
    assert s_jump > 0.3, f"{name}: the scripted expert was expected to switch branch here (jump {s_jump})"
    assert m_jump < 1e-2, f"{name}: the smooth expert jumped by {m_jump} over 2e-6 m"


def test_smooth_expert_equals_scripted_far_from_thresholds(load_bench):
    probe = load_bench("dagger_probe_mlp")
    rng = np.random.default_rng(0)
    far = 0
    for _ in range(4000):
        obj = OBJ + np.r_[rng.uniform(-0.1, 0.1, 2), 0.0]
        goal = obj + np.r_[rng.uniform(-0.2, 0.2, 2), 0.0]
        grip = obj + np.r_[rng.uniform(-0.15, 0.15, 2), rng.uniform(-0.01, 0.1)]
        to_goal = goal[:2] - obj[:2]
        dist = np.linalg.norm(to_goal)
        d = to_goal / dist
        rel = grip[:2] - obj[:2]
        along, lateral = rel @ d, rel @ np.array([-d[1], d[0]])
        dz = grip[2] - obj[2]
        margins = [
            dist - 0.02, abs(lateral) - 0.015, along + 0.09, along + 0.03, dz - 0.02, dz - 0.035,
            np.linalg.norm(grip[:2] - (obj[:2] - d * 0.055)) - 0.012,
        ]  # fmt: skip
        if min(abs(m) for m in margins) < 0.015:  # within 7.5 gate widths of some threshold
            continue
        far += 1
        np.testing.assert_allclose(
            probe.smooth_push_expert(grip, obj, goal), _scripted(grip, obj, goal), atol=5e-3
        )
    assert far > 200  # enough states, spread over the branches below
    # One hand-made state per branch, each far from all thresholds: push, descend, lift, travel, hold.
    for offset, goal in [
        ([-0.06, 0.0, -0.01], GOAL), ([-0.06, 0.0, 0.06], GOAL), ([0.06, 0.06, 0.0], GOAL),
        ([0.06, 0.06, 0.08], GOAL), ([0.06, 0.06, 0.08], OBJ + np.array([0.005, 0.0, 0.0])),
    ]:  # fmt: skip
        grip = OBJ + np.asarray(offset)
        np.testing.assert_allclose(
            probe.smooth_push_expert(grip, OBJ, goal), _scripted(grip, OBJ, goal), atol=5e-3
        )


def test_probe_smooth_expert_drives_and_labels(load_bench, capsys):
    probe = load_bench("dagger_probe_mlp")
    # The smooth expert alone solves the first evaluation seeds (50/50 on all 50 at the default width).
    assert probe.main(["--mode", "expert", "--expert", "smooth", "--eval-episodes", "3"]) == 0
    assert re.search(r"expert smooth width 0.002 success 3/3", capsys.readouterr().out)
    # Every label of a smooth-expert episode is smooth_push_expert of the visited state (goal z is unused by it).
    from lerobot_env_embodied import FetchEnv

    from lerobot_embodied.dagger.loop import _make_envs

    env = _make_envs(FetchEnv(task="FetchPush-v4"), 1)[0]
    xs, labels, _ = probe._episode(env, 7, None, 1.0, np.random.default_rng(0), "minimal", expert="smooth")
    x = np.array(xs, dtype=np.float64)  # (T, 8): gripper xyz, block xyz, goal xy
    want = [probe.smooth_push_expert(r[0:3], r[3:6], np.r_[r[6:8], 0.0]) for r in x]
    np.testing.assert_allclose(np.array(labels), np.array(want), atol=1e-5)
    with pytest.raises(SystemExit, match="smooth-width"):
        probe.main(["--expert", "smooth", "--smooth-width", "0"])
    env.close()
