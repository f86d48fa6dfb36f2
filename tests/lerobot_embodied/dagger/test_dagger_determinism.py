"""Same seed, same DAgger run: the collection and evaluation rollouts do not depend on what the process did before.

Issue 33: the demo's DAgger step gave 69/80 and 63/80 with the same seed while BC reproduced. The DAgger path's one
source of run-history dependence: the in-process collection drew the learner's sampling noise (rh_diffusion's
initial noise, torch's global RNG) from wherever round i-1's training and evaluation had left it, and the
evaluation seeded it once for all its batches; so a run resumed after round 0 (a fresh process) collected other
round-1 episodes than the uninterrupted run. Each batch is now seeded from its own first env seed, as the rollout
backends seed each episode. The test: one uninterrupted run, and one that stops after round 0 and resumes in a new
process; the round-1 rollouts (every executed action) and every evaluation outcome must be equal, and a second
uninterrupted run gives the same episodes bit for bit.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HELPERS = Path(__file__).resolve().parents[2] / "helpers"

SCRIPT = """
import sys
sys.path.insert(0, {helpers!r})
from dagger_helpers import tiny_run
from lerobot.utils.import_utils import register_third_party_plugins
from lerobot_embodied.dagger.loop import run_dagger

register_third_party_plugins()
out, stop_after, resume = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
cfg = tiny_run(out, rounds=1, beta="0.5", steps_per_round=2, eval_episodes=3, n_envs=2, resume=resume)

def on_round(rec):
    if rec["round"] == stop_after:
        raise SystemExit(3)  # a crash after this round's record is written

try:
    run_dagger(cfg, on_round=on_round)
except SystemExit as e:
    sys.exit(e.code)
"""


def _run(out: Path, *, stop_after: int = -1, resume: bool = False) -> int:
    code = SCRIPT.format(helpers=str(HELPERS))
    proc = subprocess.run([sys.executable, "-c", code, str(out), str(stop_after), "1" if resume else "0"],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode in (0, 3), proc.stderr[-3000:]
    return proc.returncode


def _episodes(out: Path) -> dict:
    """Round-1 executed actions and every round's evaluation outcomes of the run in ``out``."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    hf = LeRobotDataset("local/dagger_test", root=out / "dataset").hf_dataset.with_format(None)
    rounds = np.array([np.ravel(x)[0] for x in hf["round"]])
    executed = np.array(hf["executed_action"], dtype=np.float32)
    recs = json.loads((out / "rounds.json").read_text())["rounds"]
    return {
        "executed_r1": executed[rounds == 1],
        "eval": [r["eval_successes"] for r in recs],
        "rollout": [r["rollout_success_rate"] for r in recs],
    }


@pytest.mark.timeout(900)
def test_resumed_and_repeated_runs_give_the_same_episodes(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert _run(a) == 0
    assert _run(b, stop_after=0) == 3  # round 0 done, then the process dies
    assert [r["round"] for r in json.loads((b / "rounds.json").read_text())["rounds"]] == [0]
    assert _run(b, resume=True) == 0  # round 1 in a fresh process
    assert _run(c) == 0
    ea, eb, ec = _episodes(a), _episodes(b), _episodes(c)
    assert ea["executed_r1"].shape == (100, 4)  # 2 episodes x 50 steps, (A,) = 4
    # The learner acted in round 1 (beta 0.5): its sampled actions are part of what must repeat.
    np.testing.assert_array_equal(eb["executed_r1"], ea["executed_r1"])
    np.testing.assert_array_equal(ec["executed_r1"], ea["executed_r1"])
    assert eb["eval"] == ea["eval"] == ec["eval"] and len(ea["eval"]) == 2 and len(ea["eval"][0]) == 3
    assert eb["rollout"] == ea["rollout"] == ec["rollout"]
