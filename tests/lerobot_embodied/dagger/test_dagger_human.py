"""Human-gated DAgger through LeRobot's Teleoperator interface, with a scripted stand-in for the person.

The stand-in is a real ``lerobot.teleoperators.Teleoperator`` subclass with the keyboard_ee action keys; it
"takes over" on steps 10..24 of every 50-step episode (its IS_INTERVENTION event) and always commands +x.
"""

import json
import re
from dataclasses import dataclass

import numpy as np
import pytest
from dagger_helpers import tiny_run
from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.teleoperators.teleoperator import Teleoperator
from lerobot.teleoperators.utils import TeleopEvents

from lerobot_embodied.dagger.config import DaggerRunError
from lerobot_embodied.dagger.loop import run_dagger
from lerobot_embodied.dagger.teleop import TeleopExpert


@TeleoperatorConfig.register_subclass("scripted_person_test")
@dataclass(kw_only=True)
class ScriptedPersonConfig(TeleoperatorConfig):
    start: int = 10
    stop: int = 25


class ScriptedPerson(Teleoperator):
    config_class = ScriptedPersonConfig
    name = "scripted_person_test"

    def __init__(self, config):
        super().__init__(config)
        self.cfg, self.steps, self._connected = config, 0, False

    action_features = property(lambda self: {k: float for k in ("delta_x", "delta_y", "delta_z", "gripper")})
    feedback_features = property(lambda self: {})
    is_connected = property(lambda self: self._connected)
    is_calibrated = property(lambda self: True)

    def connect(self, calibrate: bool = True) -> None:
        self._connected = True

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def get_action(self):
        return {"delta_x": 1.0, "delta_y": 0.0, "delta_z": 0.0, "gripper": 1.0}  # +x, gripper "stay"

    def get_teleop_events(self):
        t = self.steps % 50  # asked once per step; episodes are 50 steps
        self.steps += 1
        return {TeleopEvents.IS_INTERVENTION: self.cfg.start <= t < self.cfg.stop}

    def send_feedback(self, feedback) -> None:
        pass

    def disconnect(self) -> None:
        self._connected = False


def test_teleop_expert_maps_keys_and_names_missing_ones(tmp_path):
    person = ScriptedPerson(ScriptedPersonConfig(calibration_dir=tmp_path))
    expert = TeleopExpert(person)
    assert person.is_connected
    np.testing.assert_array_equal(expert.action(), [1.0, 0.0, 0.0, 0.0])  # gripper {0,1,2} -> {-1,0,1}
    scaled = TeleopExpert(person, keys=["delta_y", "delta_x"], scale=[2.0, 0.5], offset=0.0)
    np.testing.assert_array_equal(scaled.action(), [0.0, 0.5])
    with pytest.raises(ValueError, match=re.escape("but not ['wrist_roll']; set teleop_keys=")):
        TeleopExpert(person, keys=["delta_x", "wrist_roll"]).action()


def test_human_gated_needs_one_env_and_a_teleoperator(tmp_path):
    with pytest.raises(DaggerRunError, match=re.escape("set n_envs=1 (got 2)")):
        run_dagger(tiny_run(tmp_path / "a", variant="human_gated"))
    with pytest.raises(DaggerRunError, match=re.escape("teleop.type=keyboard_ee")):
        run_dagger(tiny_run(tmp_path / "b", variant="human_gated", n_envs=1))


@pytest.mark.timeout(400)
def test_human_gated_rounds_record_only_the_persons_takeovers(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = tmp_path / "human"
    cfg = tiny_run(out, rounds=1, beta="0.5", variant="human_gated", n_envs=1, realtime=False)
    person = ScriptedPerson(ScriptedPersonConfig(calibration_dir=tmp_path / "calib"))
    records = run_dagger(cfg, teleop=person)
    r0, r1 = records
    assert (
        r0["expert_labels"] == 100 and r0["expert_executed"] == 100
    )  # round 0: the person drives every step
    assert r1["expert_labels"] == 30 and r1["takeovers"] == 2  # steps 10..24 of each of 2 episodes
    assert r1["seconds"]["human"] > 0
    ds = LeRobotDataset("local/dagger_test", root=out / "dataset")
    hf = ds.hf_dataset.with_format(None)
    rows = [r for r in hf if np.ravel(r["round"])[0] == 1]
    assert len(rows) == 30 and {r["labeler"] for r in hf} == {"human_teleop"}
    assert all(np.ravel(r["intervention"])[0] for r in rows)
    np.testing.assert_array_equal(np.stack([r["action"] for r in rows]), np.tile([1.0, 0, 0, 0], (30, 1)))
    assert sorted(r["frame_index"] for r in rows if r["episode_index"] == rows[0]["episode_index"]) == list(
        range(15)
    )
    assert json.loads((out / "rounds.json").read_text())["config"]["variant"] == "human_gated"
