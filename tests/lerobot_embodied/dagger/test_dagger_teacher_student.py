"""Teacher-student DAgger: the privileged expert labels from the simulator's true state while the student sees only
what a real robot would (no object/goal state, a camera, noisy proprioception), with domain randomization on."""

import json
import re

import numpy as np
import pytest
from dagger_helpers import tiny_run

from lerobot_embodied.dagger.config import DaggerRunError
from lerobot_embodied.dagger.loop import run_dagger
from lerobot_embodied.dagger.rollout import StudentView


def test_student_view_drops_env_state_and_adds_seeded_noise():
    obs = {"agent_pos": np.zeros(10, np.float32), "environment_state": np.ones(3, np.float32)}
    view = StudentView(drop_env_state=True, state_noise=0.05, rngs=[np.random.default_rng(3)])
    seen = view(0, obs)
    assert set(seen) == {"agent_pos"} and set(obs) == {"agent_pos", "environment_state"}  # input untouched
    again = StudentView(drop_env_state=True, state_noise=0.05, rngs=[np.random.default_rng(3)])(0, obs)
    np.testing.assert_array_equal(seen["agent_pos"], again["agent_pos"])  # seeded
    draws = np.stack([view(0, obs)["agent_pos"] for _ in range(2000)])  # (2000, 10)
    assert abs(draws.mean()) < 0.005 and draws.std() == pytest.approx(0.05, rel=0.05)
    clean = StudentView()(0, obs)
    assert set(clean) == set(obs) and np.array_equal(clean["agent_pos"], obs["agent_pos"])


def test_bad_student_options_name_the_fix(tmp_path):
    with pytest.raises(DaggerRunError, match=re.escape("env.obs_type=pixels_agent_pos")):
        run_dagger(tiny_run(tmp_path / "a", student="proprio"))
    with pytest.raises(DaggerRunError, match=re.escape("student must be full or proprio, got 'pixels'")):
        run_dagger(tiny_run(tmp_path / "b", student="pixels"))
    with pytest.raises(DaggerRunError, match=re.escape("state_noise must be a finite std >= 0, got -0.1")):
        run_dagger(tiny_run(tmp_path / "c", state_noise=-0.1))


@pytest.mark.timeout(400)
def test_pixel_student_with_noise_and_randomization_end_to_end(tmp_path):
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_env_embodied import FetchEnv, RandomizationConfig

    env = FetchEnv(
        task="FetchReach-v4",
        obs_type="pixels_agent_pos",
        observation_height=32,
        observation_width=32,
        randomize=RandomizationConfig(friction=(0.5, 1.5)),
    )
    out = tmp_path / "ts"
    records = run_dagger(
        tiny_run(out, env=env, rounds=1, beta="0.5", student="proprio", state_noise=0.02, fast_data="false")
    )
    assert [r["round"] for r in records] == [0, 1]
    ds = LeRobotDataset("local/dagger_test", root=out / "dataset")
    assert "observation.environment_state" not in ds.features and "observation.image" in ds.features
    learner = PreTrainedConfig.from_pretrained(records[-1]["checkpoint"]).learner
    assert set(learner.input_features) == {
        "observation.state",
        "observation.image",
    }  # the student's inputs only
    # FetchReach resets the gripper to the same pose every episode: the stored (student) state at t = 0 differs
    # between episodes only through the sensing noise, with about the noise's spread.
    hf = ds.hf_dataset.with_format(None)
    first = [np.asarray(r["observation.state"]) for r in hf if r["frame_index"] == 0]  # (E, 10)
    spread = np.std(np.stack(first)[:, :3], axis=0)  # (3,) gripper x, y, z
    assert len(first) == 4 and np.all(spread > 0.002) and np.all(spread < 0.1)
    summary = json.loads((out / "rounds.json").read_text())["config"]
    assert summary["student"] == "proprio" and summary["state_noise"] == 0.02
    assert summary["randomize"]["friction"] == [0.5, 1.5]
