"""Crash safety of the aggregated dataset: a SIGKILL at every stage of a write session (LeRobot's finalize
included) leaves ``root`` a complete, loadable dataset; the next writer finishes or undoes what the kill left.

A child process appends synthetic episodes with :class:`AggregateWriter`; the ``LEROBOT_DAGGER_PAUSE`` hook stops
it at a named stage of its third write session, where the test kills it. No sleeps: the child announces the stage.
"""

import textwrap

import numpy as np
import pytest
from dagger_helpers import kill_group, lines_until_pause, spawn

REPO = "local/crash_safety"

CHILD = textwrap.dedent(
    """
    import sys
    import numpy as np
    from lerobot_env_embodied import ObstacleEnv
    from lerobot_embodied.dagger.aggregate import AggregateWriter, dagger_features

    root, n = sys.argv[1], int(sys.argv[2])
    cfg = ObstacleEnv()
    writer = AggregateWriter(root=root, repo_id="local/crash_safety", fps=cfg.fps, features=dagger_features(cfg))
    for e in range(n):
        frames = []
        for t in range(3):
            a = np.full(2, e + t / 10, dtype=np.float32)
            frames.append({
                "observation.state": np.full(4, e, dtype=np.float32),
                "observation.environment_state": np.zeros(2, dtype=np.float32),
                "action": a, "executed_action": a,
                "next.reward": np.zeros(1, dtype=np.float32), "next.success": np.array([t == 2]),
                "next.done": np.array([t == 2]), "episode_seed": np.array([e], dtype=np.int64),
                "round": np.array([e], dtype=np.int64), "beta": np.array([0.5], dtype=np.float32),
                "labeler": "scripted_expert", "intervention": np.array([False]), "task": "reach the goal",
            })
        writer.write_episode(frames)
        print(f"wrote:{e}", flush=True)
    """
)


def _child(root, n, pause=None):
    return spawn(["-c", CHILD, str(root), str(n)], pause)


def _episodes(root) -> list[float]:
    """First action value of every episode, read back through LeRobot's own loader (fails if not loadable)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(REPO, root=root)
    assert len(ds) == 3 * ds.num_episodes
    return [round(float(ds[3 * i]["action"][0]), 3) for i in range(ds.num_episodes)]


# stage -> (pause spec hitting the 3rd write session, i.e. episode 2; episodes in root right after the kill; after a
# new writer's recovery). The first session creates root by a plain rename, so "swapped" first occurs in the 2nd.
STAGES = {
    "staged": ("staged@3", 2, 2),
    "saved": ("saved@3", 2, 2),  # inside LeRobot's writer: parquet files open, footers unwritten
    "finalized": ("finalized@3", 2, 2),
    "ready": ("ready@3", 2, 3),  # the finished copy sits beside root: recovery promotes it
    "swapped": ("swapped@2", 3, 3),
}
# ~40 s each (two child processes importing LeRobot): only "saved", inside LeRobot's writer, runs by default.
SLOW_STAGES = {"staged", "finalized", "ready", "swapped"}


@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    "stage", [pytest.param(s, marks=pytest.mark.slow) if s in SLOW_STAGES else s for s in STAGES]
)
def test_kill_at_each_write_stage_keeps_root_loadable(tmp_path, stage):
    from lerobot_embodied.dagger.aggregate import recover

    pause, before, after = STAGES[stage]
    root = tmp_path / "ds"
    proc = _child(root, 4, pause=pause)
    try:
        lines = lines_until_pause(proc)
        assert lines[-1:] == [f"paused:{stage}"], f"child never reached {stage}: {lines}"
        assert lines[:2] == ["wrote:0", "wrote:1"]
    finally:
        kill_group(proc)

    assert _episodes(root) == [0.0, 1.0, 2.0][:before]  # root is complete as it stands after the kill
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".ds.")]
    assert leftovers, "the killed session's copy should still sit beside root"
    recover(root)
    assert [p.name for p in tmp_path.iterdir()] == ["ds"]
    assert _episodes(root) == [0.0, 1.0, 2.0][:after]

    # A new writer (what `resume=true` does) appends after whatever survived, with no gap and no duplicate.
    proc = _child(root, 1)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0 and "wrote:0" in out
    assert _episodes(root) == [*[0.0, 1.0, 2.0][:after], 0.0]
    assert [p.name for p in tmp_path.iterdir()] == ["ds"]


def test_recover_prefers_the_copy_with_most_episodes(tmp_path):
    """A finished copy with more episodes than ``root`` replaces it; unfinished staging copies are dropped."""
    from lerobot_embodied.dagger.aggregate import recover

    root = tmp_path / "ds"
    proc = _child(root, 2)
    proc.communicate(timeout=120)
    assert proc.returncode == 0
    staging = tmp_path / ".ds.staging-dead"
    staging.mkdir()
    (staging / "junk").write_text("half written")
    assert recover(root) == root
    assert not staging.exists() and _episodes(root) == [0.0, 1.0]
    assert recover(tmp_path / "absent") is None
    assert np.isfinite(_episodes(root)).all()
