"""Crash safety of the aggregated dataset: a SIGKILL at every stage of a write session (LeRobot's finalize
included) leaves ``root`` a complete, loadable dataset; the next writer finishes or undoes what the kill left.

A child process appends synthetic episodes with :class:`AggregateWriter`; the ``LEROBOT_DAGGER_PAUSE`` hook stops
it at a named stage of its third write session, where the test kills it. No sleeps: the child announces the stage.
Recovery and the writer that follows run in the test process. All five stages run in the default tier.
"""

from pathlib import Path

import numpy as np
import pytest
from dagger_helpers import kill_group, lines_until_pause, spawn, write_synthetic_episodes

REPO = "local/crash_safety"

HERE = Path(__file__).resolve().parents[2] / "helpers"  # dagger_helpers, for the killed child
CHILD = f"import sys; sys.path.insert(0, {str(HERE)!r}); from dagger_helpers import write_synthetic_episodes; " \
    "write_synthetic_episodes(sys.argv[1], int(sys.argv[2]))"  # fmt: skip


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


@pytest.mark.timeout(300)
@pytest.mark.parametrize("stage", list(STAGES))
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

    # A new writer (what `resume=true` does) appends after whatever survived, with no gap and no duplicate (in this
    # process: one child per stage keeps all five stages in the default tier).
    write_synthetic_episodes(root, 1)
    assert _episodes(root) == [*[0.0, 1.0, 2.0][:after], 0.0]
    assert [p.name for p in tmp_path.iterdir()] == ["ds"]


def test_recover_prefers_the_copy_with_most_episodes(tmp_path):
    """A finished copy with more episodes than ``root`` replaces it; unfinished staging copies are dropped."""
    from lerobot_embodied.dagger.aggregate import recover

    root = tmp_path / "ds"
    write_synthetic_episodes(root, 2)
    staging = tmp_path / ".ds.staging-dead"
    staging.mkdir()
    (staging / "junk").write_text("half written")
    assert recover(root) == root
    assert not staging.exists() and _episodes(root) == [0.0, 1.0]
    assert recover(tmp_path / "absent") is None
    assert np.isfinite(_episodes(root)).all()
