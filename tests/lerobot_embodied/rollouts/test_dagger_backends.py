"""``lerobot dagger backend=serial|ray``: collection episodes as independent units; the driver aggregates them."""

import json

import numpy as np
import pytest
from dagger_helpers import TINY_LEARNER_TOKENS
from lerobot_env_embodied import FetchEnv
from lerobot_policy_dagger import DaggerConfig
from lerobot_policy_rh_diffusion import RhDiffusionConfig

from lerobot_embodied.cli import main
from lerobot_embodied.dagger.config import DaggerRunConfig
from lerobot_embodied.dagger.parallel import BackendRefusedError, check_backend

TINY = TINY_LEARNER_TOKENS
RUN = ["env=fetch", "env.task=FetchReach-v4", *TINY, "rounds=1", "demo_episodes=3", "episodes_per_round=3",
       "beta=0.5", "steps_per_round=3", "batch_size=8", "eval_episodes=2", "n_envs=2",
       "repo_id=local/dagger_backend"]  # fmt: skip
COLUMNS = ("episode_seed", "round", "beta", "labeler", "intervention", "action", "executed_action",
           "observation.state", "episode_index", "frame_index")  # fmt: skip


def _config(**kw):
    learner = RhDiffusionConfig(device="cpu", push_to_hub=False)
    return DaggerRunConfig(env=FetchEnv(task="FetchReach-v4"), policy=DaggerConfig(learner=learner), **kw)


def test_settings_whose_episodes_are_not_independent_are_refused():
    with pytest.raises(BackendRefusedError, match="query_budget=10 is spent by a round's episodes in order"):
        check_backend(_config(variant="risk_gated", query_budget=10))
    with pytest.raises(BackendRefusedError, match="variant=human_gated runs where the person is"):
        check_backend(_config(variant="human_gated", n_envs=1))
    with pytest.raises(BackendRefusedError, match="labels=expert_plan plans on a copy of the simulator"):
        check_backend(_config(labels="expert_plan"))
    check_backend(_config(variant="risk_gated"))  # no shared budget: independent episodes


def _dataset(out):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    hf = LeRobotDataset("local/dagger_backend", root=out / "dataset").hf_dataset.with_format(None)
    return {c: hf[c] for c in COLUMNS}


@pytest.mark.slow
def test_serial_and_ray_collection_write_the_same_aggregate(tmp_path, capsys):
    assert main(["dagger", *RUN, "backend=serial", f"out={tmp_path / 'serial'}"]) == 0
    assert main(["dagger", *RUN, "backend=ray", "workers=2", f"out={tmp_path / 'ray'}"]) == 0
    assert main(["dagger", *RUN, f"out={tmp_path / 'default'}"]) == 0  # n_envs at a time, in this process
    serial, ray, default = (_dataset(tmp_path / b) for b in ("serial", "ray", "default"))
    assert len(serial["round"]) == 300  # 3 demos + 3 mixture episodes of 50 steps
    for c in COLUMNS:  # frame by frame, provenance included, in the same episode order
        assert ray[c] == serial[c], c
    rounds = [json.loads((tmp_path / b / "rounds.json").read_text())["rounds"] for b in ("serial", "ray")]
    for key in ("expert_labels_total", "expert_executed", "rollout_success_rate", "eval_successes"):
        assert [r[key] for r in rounds[0]] == [r[key] for r in rounds[1]], key
    # Round 0 is the expert alone: the default path's demonstrations are the same frames.
    first = np.array(default["round"]).ravel() == 0
    for c in ("action", "observation.state", "episode_seed"):
        assert np.array_equal(np.array(default[c])[first], np.array(serial[c])[first]), c
    # Round 1 mixes in the learner: its actions were executed (the learner ran on the workers).
    mixed = (np.array(ray["round"]).ravel() == 1) & ~np.array(ray["intervention"]).ravel().astype(bool)
    assert mixed.any()


#: A tiny mlp run for the default tier: 2 demos + 2 mixture episodes of 50 steps, 3 training steps a round.
MLP_RUN = ["env=fetch", "env.task=FetchReach-v4", "policy.learner.type=mlp", "policy.learner.hidden_dims=[32,32]",
           "rounds=1", "demo_episodes=2", "episodes_per_round=2", "beta=constant:0.5", "steps_per_round=3",
           "batch_size=8", "eval_episodes=1", "n_envs=1", "repo_id=local/dagger_backend"]  # fmt: skip


def test_serial_backend_run_counts_the_labels_it_spent(tmp_path):
    """``backend=serial`` end to end (round 0 on the expert, round 1 with the learner loaded on the worker): every
    round's record counts its spent expert queries (labels=window: one query per label) like the in-process path."""
    out = tmp_path / "run"
    assert main(["dagger", *MLP_RUN, "backend=serial", f"out={out}"]) == 0
    rounds = json.loads((out / "rounds.json").read_text())["rounds"]
    assert [r["round"] for r in rounds] == [0, 1]
    assert [r["frames"] for r in rounds] == [100, 100]
    assert [r["expert_labels_spent"] for r in rounds] == [100, 100]
    assert [r["expert_labels_spent_total"] for r in rounds] == [100, 200]
    # Round 1 ran the learner on the worker: some of its steps were the learner's.
    assert rounds[1]["episodes"] == 2 and 0 < rounds[1]["expert_executed"] < 100
