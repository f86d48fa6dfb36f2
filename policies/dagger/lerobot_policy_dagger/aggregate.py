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

(None of them starts with ``action`` or ``observation``, so LeRobot does not treat them as policy features.)

Crash safety: every episode is finalized on disk (parquet footers and metadata written) as soon as it is saved,
and the next one reopens the dataset with ``LeRobotDataset.resume``. The first episode is written into a hidden
sibling folder and renamed into place, so ``root`` never holds a dataset without a complete episode. A kill loses
at most the episodes still in flight.
"""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path

import numpy as np

PROVENANCE_FEATURES: dict[str, dict] = {
    "round": {"dtype": "int64", "shape": (1,), "names": None},
    "beta": {"dtype": "float32", "shape": (1,), "names": None},
    "labeler": {"dtype": "string", "shape": (1,), "names": None},
    "intervention": {"dtype": "bool", "shape": (1,), "names": None},
}

EXPERT_LABELER = "scripted_expert"


def dagger_features(env_cfg) -> dict[str, dict]:
    """LeRobotDataset features of a DAgger dataset for ``env_cfg``: recording columns + :data:`PROVENANCE_FEATURES`."""
    from lerobot_embodied.record import dataset_features

    return {**dataset_features(env_cfg), **PROVENANCE_FEATURES}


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
        """Write several complete episodes in one session (one finalize); returns their indices.

        Used for the takeover segments of one HG-DAgger rollout: they become durable together.
        """
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        if not episodes or any(len(frames) < 2 for frames in episodes):
            raise ValueError(
                f"every episode needs at least 2 frames (got lengths {[len(f) for f in episodes]}): LeRobot 0.6.1 "
                "stores 1-frame episode stats with other dtypes, which breaks its metadata writer; drop or merge them."
            )
        if not self.root.exists():
            self.root.parent.mkdir(parents=True, exist_ok=True)
            partial = self.root.parent / f".{self.root.name}.partial-{uuid.uuid4().hex[:8]}"
            ds = LeRobotDataset.create(
                repo_id=self.repo_id,
                fps=self.fps,
                features=self.features,
                root=partial,
                use_videos=self.video,
            )
            try:
                self._add(ds, episodes)
            except BaseException:
                shutil.rmtree(partial, ignore_errors=True)
                raise
            os.replace(partial, self.root)
            return list(range(len(episodes)))
        ds = LeRobotDataset.resume(repo_id=self.repo_id, root=self.root)
        first = int(ds.meta.total_episodes)
        try:
            self._add(ds, episodes)
        except BaseException:
            if ds.has_pending_frames():
                ds.clear_episode_buffer()
            ds.finalize()
            raise
        return list(range(first, first + len(episodes)))

    @staticmethod
    def _add(ds, episodes: list[list[dict]]) -> None:
        for frames in episodes:
            for frame in frames:
                ds.add_frame(frame)
            ds.save_episode()
        ds.finalize()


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
