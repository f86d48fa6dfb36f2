"""Kill-and-resume: SIGKILL ``lerobot dagger`` mid-round; the dataset loads with every completed episode and
``resume=true`` finishes the run without duplicating or losing an episode."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from dagger_helpers import TINY_LEARNER_TOKENS
from lerobot_policy_dagger.aggregate import episodes_per_round

TOKENS = [
    "env=fetch",
    "env.task=FetchReach-v4",
    *TINY_LEARNER_TOKENS,
    "rounds=1",
    "demo_episodes=2",
    "episodes_per_round=4",
    "beta=constant:0.5",
    "steps_per_round=3",
    "batch_size=8",
    "eval_episodes=2",
    "n_envs=1",
    "repo_id=local/dagger_resume",
]


def _round1_episodes(root) -> int:
    try:
        return len(episodes_per_round(root).get(1, []))
    except Exception:  # a parquet file still being written
        return 0


@pytest.mark.slow  # timing-dependent: a SIGKILL landing inside an episode finalize can corrupt it (known gap)
@pytest.mark.timeout(420)
def test_kill_mid_round_then_resume(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_policy_dagger.cli import main

    out, root = tmp_path / "run", tmp_path / "run" / "dataset"
    code = (
        f"import sys; from lerobot_policy_dagger.cli import main; sys.exit(main({[*TOKENS, f'out={out}']!r}))"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 300
        while _round1_episodes(root) < 1:  # round 0 done, round 1 has written its first episode
            assert proc.poll() is None, "the dagger run ended before it could be killed mid-round"
            assert time.monotonic() < deadline, "round 1 never started"
            time.sleep(0.1)
        time.sleep(0.5)  # the next episode is being rolled out: kill inside it
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()

    done = episodes_per_round(root)
    assert done[0] == [0, 1] and 1 <= len(done[1]) < 4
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
