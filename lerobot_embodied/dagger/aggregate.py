"""The aggregated LeRobotDataset of a DAgger run: expert demos and every round's labelled rollouts, one dataset.

Columns: the suite's recording columns (:func:`lerobot_embodied.record.dataset_features`: ``observation.*``, the
clean expert label as ``action``, ``executed_action``, ``next.reward``, ``next.success``, ``next.done``,
``episode_seed``, ``task``) plus per-frame provenance:

| column          | dtype   | meaning                                                                   |
|-----------------|---------|---------------------------------------------------------------------------|
| ``round``       | int64   | DAgger round (0 = expert demonstrations)                                  |
| ``beta``        | float32 | the round's probability of executing the expert's action                 |
| ``labeler``     | string  | who produced ``action`` (``scripted_expert``)                             |
| ``intervention``| bool    | the EXECUTED action was the expert's (beta coin, or an HG-DAgger takeover) |

With ``labels=expert_plan`` every frame also carries ``expert_plan`` (float32, shape (H, A)): the expert's own
H-step rollout from that frame's state on a restored copy of the simulator (row 0 is ``action``), which the in-memory
data path trains on instead of LeRobot's action window (:mod:`lerobot_embodied.fast_data`).

(None of them starts with ``action`` or ``observation``, so LeRobot does not treat them as policy features.)

Crash safety: no write ever touches ``root`` in place. Each write session (one episode, or the takeover segments
of one rollout) copies the dataset's metadata into a hidden sibling (``.<name>.staging-<id>``; the data parquet
files, which LeRobot's ``resume`` never rewrites, are hard-linked), appends with LeRobot's own writer there
(``LeRobotDataset.resume`` / ``save_episode`` / ``finalize``), renames the finished copy to ``.<name>.ready-<id>``
and swaps it with ``root`` in one atomic ``renameat2(RENAME_EXCHANGE)`` (two renames where the filesystem lacks it).
So ``root`` is always a complete dataset: a kill at any point (inside LeRobot's finalize included) loses only the
episodes of the session in flight, and :func:`recover` (run by every :class:`AggregateWriter`) promotes a finished
copy that a kill left beside ``root`` and removes the rest.

Test hook: ``LEROBOT_DAGGER_PAUSE=<stage>[@<n>]`` prints ``paused:<stage>`` at the n-th (default first) time this
process reaches ``<stage>`` and waits for a line on stdin, so kill tests act on a known state instead of sleeping.
Stages of a write session, in order: ``staged`` (copy made), ``saved`` (episodes saved, LeRobot's finalize not yet
run: its parquet writers are open), ``finalized``, ``ready`` (renamed, not yet swapped), ``swapped`` (``root`` is the
new dataset, the old copy not yet removed).
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path

import numpy as np

from lerobot_embodied.durable import exchange_dirs, pause_point, swap_in

PROVENANCE_FEATURES: dict[str, dict] = {
    "round": {"dtype": "int64", "shape": (1,), "names": None},
    "beta": {"dtype": "float32", "shape": (1,), "names": None},
    "labeler": {"dtype": "string", "shape": (1,), "names": None},
    "intervention": {"dtype": "bool", "shape": (1,), "names": None},
}

EXPERT_LABELER = "scripted_expert"
#: The per-frame column of the expert's H-step plan (``labels=expert_plan``).
EXPERT_PLAN = "expert_plan"


def dagger_features(env_cfg, *, student: str = "full", plan_horizon: int = 0) -> dict[str, dict]:
    """LeRobotDataset features of a DAgger dataset for ``env_cfg``: recording columns + :data:`PROVENANCE_FEATURES`.

    ``student="proprio"`` leaves out ``observation.environment_state``: the student never sees it (teacher-student).
    ``plan_horizon=H > 0`` adds :data:`EXPERT_PLAN` of shape (H, A) (``labels=expert_plan``).
    """
    from lerobot.utils.constants import OBS_ENV_STATE

    from lerobot_embodied.record import dataset_features

    feats = {**dataset_features(env_cfg), **PROVENANCE_FEATURES}
    if student == "proprio":
        feats.pop(OBS_ENV_STATE, None)
    if plan_horizon:
        from lerobot.utils.constants import ACTION

        action_dim = int(feats[ACTION]["shape"][0])
        feats[EXPERT_PLAN] = {"dtype": "float32", "shape": (int(plan_horizon), action_dim), "names": None}
    return feats


class AggregateWriter:
    """Appends whole episodes to one LeRobotDataset at ``root``, each durable once :meth:`write_episode` returns.

    Args:
        root: the dataset folder (created with the first episode when absent; appended to when present).
        repo_id: the dataset's repo id.
        fps: frames per second (the env's).
        features: ``{key: {"dtype", "shape", "names"}}``, e.g. :func:`dagger_features`.
        video: store camera frames as MP4 (False stores images inside the parquet files).
    """

    def __init__(
        self, *, root: str | Path, repo_id: str, fps: int, features: dict[str, dict], video: bool = False
    ):
        self.root = Path(root)
        self.repo_id = repo_id
        self.fps = int(fps)
        self.features = features
        self.video = video
        recover(self.root)
        if self.root.exists():
            self._check_features()

    def _check_features(self) -> None:
        from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

        meta = LeRobotDatasetMetadata(self.repo_id, root=self.root)
        missing = sorted(set(self.features) - set(meta.features))
        if missing:
            raise ValueError(
                f"dataset at {str(self.root)!r} lacks the columns {missing}; it was not written by this DAgger "
                f"configuration. Choose another root= (or out=) or delete it."
            )
        if EXPERT_PLAN in self.features:
            want, have = (
                tuple(self.features[EXPERT_PLAN]["shape"]),
                tuple(meta.features[EXPERT_PLAN]["shape"]),
            )
            if want != have:
                raise ValueError(
                    f"dataset at {str(self.root)!r} stores expert plans of shape {have}, this run plans {want} "
                    "(horizon, action dim): choose another root= (or out=), or the learner horizon it was built with."
                )

    @property
    def num_episodes(self) -> int:
        """Episodes already in the dataset at ``root`` (0 when it does not exist yet)."""
        if not self.root.exists():
            return 0
        from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

        return int(LeRobotDatasetMetadata(self.repo_id, root=self.root).total_episodes)

    def write_episode(self, frames: list[dict]) -> int:
        """Write one complete episode (a list of frame dicts with a ``task``) and finalize it; returns its index."""
        return self.write_episodes([frames])[0]

    def write_episodes(self, episodes: list[list[dict]]) -> list[int]:
        """Write several complete episodes in one session (one finalize, one atomic swap); returns their indices.

        Used for the takeover segments of one HG-DAgger rollout: they become durable together. ``root`` is not
        touched until the session's copy is complete (see the module docstring).
        """
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        if not episodes or any(len(frames) < 2 for frames in episodes):
            raise ValueError(
                f"every episode needs at least 2 frames (got lengths {[len(f) for f in episodes]}): LeRobot 0.6.1 "
                "stores 1-frame episode stats with other dtypes, which breaks its metadata writer; drop or merge them."
            )
        recover(self.root)
        self.root.parent.mkdir(parents=True, exist_ok=True)
        tag = uuid.uuid4().hex[:8]
        staging = _sibling(self.root, "staging", tag)
        try:
            if self.root.exists():
                _stage_copy(self.root, staging)
                ds = LeRobotDataset.resume(repo_id=self.repo_id, root=staging)
            else:
                ds = LeRobotDataset.create(
                    repo_id=self.repo_id,
                    fps=self.fps,
                    features=self.features,
                    root=staging,
                    use_videos=self.video,
                )
            first = int(ds.meta.total_episodes)
            pause_point("staged")
            for frames in episodes:
                for frame in frames:
                    ds.add_frame(frame)
                ds.save_episode()
            pause_point("saved")
            ds.finalize()
            pause_point("finalized")
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        ready = _sibling(self.root, "ready", tag)
        os.replace(staging, ready)
        pause_point("ready")
        _promote(ready, self.root)
        return list(range(first, first + len(episodes)))


def _sibling(root: Path, kind: str, tag: str) -> Path:
    return root.parent / f".{root.name}.{kind}-{tag}"


def _stage_copy(root: Path, staging: Path) -> None:
    """Copy ``root`` to ``staging``: data parquet files hard-linked (LeRobot's resume only adds new ones), the rest
    (metadata, videos, which LeRobot may rewrite or extend) copied."""

    def copy(src: str, dst: str) -> None:
        rel = Path(src).relative_to(root)
        if rel.parts[0] == "data" and rel.suffix == ".parquet":
            try:
                os.link(src, dst)
                return
            except OSError:  # a filesystem without hard links
                pass
        shutil.copy2(src, dst)

    shutil.copytree(root, staging, copy_function=copy)


def _promote(ready: Path, root: Path) -> None:
    """Make the finished copy ``ready`` the dataset at ``root``; the previous dataset is removed."""
    old = _sibling(root, "old", ready.name.rsplit("-", 1)[-1])
    swap_in(ready, root, old=old, on_swapped=lambda: pause_point("swapped"))


def _total_episodes(path: Path) -> int:
    """``total_episodes`` in ``path/meta/info.json`` (-1 when unreadable)."""
    try:
        return int(json.loads((path / "meta" / "info.json").read_text())["total_episodes"])
    except (OSError, ValueError, KeyError):
        return -1


def recover(root: str | Path) -> Path | None:
    """Finish or undo what a killed write session left beside the dataset at ``root``; returns ``root`` or None.

    Unfinished copies (``.<name>.staging-*``) are removed. Of ``root`` and the finished copies (``.<name>.ready-*``,
    ``.<name>.old-*``), the one with the most episodes becomes ``root`` (a finished copy is ``root`` plus the
    session's episodes, or the previous dataset after a swap) and the others are removed. Safe to call any time
    no writer is running on ``root``.
    """
    root = Path(root)
    if not root.parent.exists():
        return None
    for p in root.parent.glob(f".{root.name}.staging-*"):
        shutil.rmtree(p, ignore_errors=True)
    for p in root.parent.glob(f".{root.name}.partial-*"):  # the first-episode folders of earlier versions
        shutil.rmtree(p, ignore_errors=True)
    copies = sorted(root.parent.glob(f".{root.name}.ready-*")) + sorted(
        root.parent.glob(f".{root.name}.old-*")
    )
    if not copies:
        return root if root.exists() else None
    best = max(copies, key=_total_episodes)
    if _total_episodes(best) > (_total_episodes(root) if root.exists() else -1):
        if root.exists() and not exchange_dirs(best, root):
            shutil.rmtree(root)
            os.replace(best, root)
        elif not root.exists():
            os.replace(best, root)
    for p in copies:
        if p.exists():
            shutil.rmtree(p, ignore_errors=True)
    return root if root.exists() else None


def read_provenance(root: str | Path) -> dict[str, np.ndarray]:
    """Per-frame provenance of the dataset at ``root`` read straight from its parquet files.

    Returns:
        ``{"episode_index", "round", "intervention", "episode_seed", "next.success"}`` as (F,) arrays in frame
        order (empty arrays when ``root`` does not exist).
    """
    import pyarrow.parquet as pq

    cols = ["index", "episode_index", "round", "intervention", "episode_seed", "next.success"]
    root = Path(root)
    files = sorted((root / "data").rglob("*.parquet")) if root.exists() else []
    parts: dict[str, list[np.ndarray]] = {c: [] for c in cols}
    for f in files:
        table = pq.read_table(f, columns=cols)
        for c in cols:
            parts[c].append(np.asarray([np.ravel(v)[0] if np.ndim(v) else v for v in table[c].to_pylist()]))
    out = {c: (np.concatenate(v) if v else np.array([], dtype=np.int64)) for c, v in parts.items()}
    order = np.argsort(out["index"], kind="stable")
    return {c: out[c][order] for c in cols if c != "index"}


def episodes_per_round(root: str | Path) -> dict[int, list[int]]:
    """``{round: [episode_seed of each episode in it, in order]}`` of the dataset at ``root``."""
    prov = read_provenance(root)
    out: dict[int, list[int]] = {}
    if prov["episode_index"].size == 0:
        return out
    _, first = np.unique(prov["episode_index"], return_index=True)
    for i in sorted(first):
        out.setdefault(int(prov["round"][i]), []).append(int(prov["episode_seed"][i]))
    return out
