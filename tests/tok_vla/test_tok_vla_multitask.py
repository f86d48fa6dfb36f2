"""Multi-task (slow): `bench/tok_vla.py --multitask` at smaller sizes, one tiny tok_vla on FetchReach + FetchPush.

`run_multitask` trains one policy on both tasks' pixel demos with their instructions and evaluates, on the same
seeds, each task with its own instruction and with the other's (LeRobot's rollout, the instruction arriving as the
env's task description), plus FetchPush's do-nothing floor. Success numbers and the paired distance tests are
printed, not asserted (a random-init backbone at these sizes learns little). Asserted: the loss falls, every arm ran
its episodes, and on recorded FetchReach frames the FetchReach instruction gives chunks closer to the expert's
labels than the FetchPush instruction does on the same observations (learned instruction conditioning; a policy
that ignored the prompt, or an untrained one, would not show it). Sizes: TOK_VLA_MT_EPISODES (40 per task),
TOK_VLA_MT_STEPS (1500), TOK_VLA_MT_EVAL (10 per arm).
"""

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import lerobot_env_embodied  # noqa: F401
import pytest

pytestmark = pytest.mark.slow

BENCH = Path(__file__).resolve().parents[2] / "bench" / "tok_vla.py"
EPISODES = int(os.environ.get("TOK_VLA_MT_EPISODES", "40"))
STEPS = int(os.environ.get("TOK_VLA_MT_STEPS", "1500"))
EVAL_EPISODES = int(os.environ.get("TOK_VLA_MT_EVAL", "10"))


def _bench():
    spec = importlib.util.spec_from_file_location("bench_tok_vla", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.timeout(3000)  # 8-20 min on 2 shared cores, depending on the load
def test_multitask_instruction_following(tmp_path):
    import torch

    torch.manual_seed(0)
    report = _bench().run_multitask(tmp_path, episodes=EPISODES, steps=STEPS, eval_episodes=EVAL_EPISODES)
    print(json.dumps({k: v for k, v in report.items() if k != "per_episode"}, indent=2))
    first, last = report["loss_first20_last100"]
    assert last < 0.6 * first, report["loss_first20_last100"]
    assert set(report["success"]) == {
        "FetchReach-v4 own",
        "FetchReach-v4 swapped",
        "FetchPush-v4 own",
        "FetchPush-v4 swapped",
        "FetchPush-v4 do-nothing",
    }
    assert all(arm["n"] == EVAL_EPISODES for arm in report["success"].values())
    assert report["swap_chunks_differ"] > 0.5, report["swap_chunks_differ"]
    err = report["reach_frames_abs_error_by_instruction"]
    assert err["FetchReach-v4"] < err["FetchPush-v4"], err
