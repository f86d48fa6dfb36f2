"""Kill-and-resume: SIGKILL ``lerobot dagger`` mid-round (at a known point, through the writer's pause hook); the dataset loads with every completed episode and
``resume=true`` finishes the run without duplicating or losing an episode."""

import json

import pytest
from dagger_helpers import kill_group, lines_until_pause, spawn

from lerobot_embodied.dagger.aggregate import episodes_per_round

TOKENS = [
    "env=fetch",
    "env.task=FetchReach-v4",
    "policy.learner.type=mlp",  # the loop's resume is the claim: the cheapest learner
    "policy.learner.hidden_dims=[32,32]",
    "rounds=1",
    "demo_episodes=2",
    "episodes_per_round=4",
    "beta=constant:0.5",
    "steps_per_round=3",
    "batch_size=8",
    "eval_episodes=1",
    "n_envs=1",
    "repo_id=local/dagger_resume",
]


@pytest.mark.timeout(420)
def test_kill_mid_round_then_resume(tmp_path):
    """Killed inside LeRobot's writer (parquet files open) while round 1's 2nd episode is being written."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_embodied.commands.dagger import main

    out, root = tmp_path / "run", tmp_path / "run" / "dataset"
    code = f"import sys; from lerobot_embodied.commands.dagger import main; sys.exit(main({[*TOKENS, f'out={out}']!r}))"
    proc = spawn(["-c", code], pause="saved@4")  # write sessions: 2 demos, then round 1's episodes
    try:
        lines = lines_until_pause(proc)
        assert lines[-1:] == ["paused:saved"], "the dagger run ended before reaching round 1's 2nd episode"
    finally:
        kill_group(proc)

    done = episodes_per_round(root)
    assert done[0] == [0, 1] and len(done[1]) == 1  # exactly the completed episodes
    ds = LeRobotDataset("local/dagger_resume", root=root)  # loads after the kill
    assert ds.num_episodes == 2 + len(done[1]) and len(ds) == 50 * ds.num_episodes
    assert [r["round"] for r in json.loads((out / "rounds.json").read_text())["rounds"]] == [0]

    assert main([*TOKENS, f"out={out}", "resume=true"]) == 0
    final = episodes_per_round(root)
    assert final == {0: [0, 1], 1: [100_000, 100_001, 100_002, 100_003]}  # kept, completed, no duplicates
    rounds = json.loads((out / "rounds.json").read_text())["rounds"]
    assert [r["round"] for r in rounds] == [0, 1]
    assert rounds[1]["episodes"] == 4 and rounds[1]["expert_labels_total"] == 300
    assert (out / "checkpoints" / "round_1" / "pretrained_model" / "model.safetensors").exists()
