"""Action chunks ``(B, H, A)`` from a LeRobotDataset, read with LeRobot's own reader, never crossing episodes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass
class ActionChunks:
    """Chunks cut from a dataset's episodes.

    Attributes:
        chunks: ``(B, H, A)`` float32 action chunks.
        episode: ``(B,)`` episode index of each chunk.
        start: ``(B,)`` frame index (within its episode) of each chunk's first step.
        action_names: the action feature's per-dimension names (length A), if the dataset has them.
    """

    chunks: np.ndarray
    episode: np.ndarray
    start: np.ndarray
    action_names: list[str] | None = None


def episode_actions(
    repo_id: str, root: str | None = None, *, action_key: str = "action"
) -> tuple[list[np.ndarray], list[int], list[str] | None]:
    """Per-episode action arrays ``[(T_e, A)]``, their episode indices, and the action names.

    Raises:
        ValueError: the dataset has no ``action_key`` column (the message lists its columns) or it is not a vector.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(repo_id, root=root)
    columns = list(ds.hf_dataset.column_names)
    if action_key not in columns:
        raise ValueError(
            f"Dataset {repo_id!r} (root={root}) has no {action_key!r} column to tokenize; its columns are "
            f"{columns}. Pass action_key=<column> for another one."
        )
    actions = np.asarray(ds.hf_dataset.with_format("numpy")[action_key], dtype=np.float32)
    if actions.ndim == 1:
        actions = actions[:, None]
    if actions.ndim != 2:
        raise ValueError(f"Column {action_key!r} must hold vectors (T, A); got shape {actions.shape}.")
    eps = ds.meta.episodes
    lo = np.asarray(eps["dataset_from_index"], dtype=np.int64)
    hi = np.asarray(eps["dataset_to_index"], dtype=np.int64)
    idx = [int(i) for i in eps["episode_index"]]
    names = ds.meta.features.get(action_key, {}).get("names")
    if isinstance(names, dict):  # some datasets nest names under "motors"/"axes"
        names = next(iter(names.values()), None)
    return [actions[a:b] for a, b in zip(lo, hi)], idx, (list(names) if names else None)


def chunk_episodes(
    episodes: Sequence[np.ndarray], chunk: int, *, stride: int = 1, episode_ids: Sequence[int] | None = None
) -> ActionChunks:
    """Every window of ``chunk`` steps (every ``stride``-th start) inside each episode ``(T_e, A)``.

    Returns:
        ``ActionChunks`` with chunks ``(B, H, A)``, ``H = chunk``; episodes shorter than ``chunk`` give none.

    Raises:
        ValueError: ``chunk`` or ``stride`` < 1, or ``chunk`` longer than every episode.
    """
    if not isinstance(chunk, int) or chunk < 1:
        raise ValueError(f"`chunk` must be a positive integer. Got {chunk!r}.")
    if not isinstance(stride, int) or stride < 1:
        raise ValueError(f"`stride` must be a positive integer. Got {stride!r}.")
    ids = list(range(len(episodes))) if episode_ids is None else list(episode_ids)
    lengths = [len(e) for e in episodes]
    if not lengths or max(lengths) < chunk:
        raise ValueError(
            f"`chunk`={chunk} is longer than every episode (lengths: min {min(lengths, default=0)}, max "
            f"{max(lengths, default=0)}, {len(lengths)} episodes): no chunk fits. Use chunk<={max(lengths, default=0)}."
        )
    out, ep, st = [], [], []
    for e, acts in zip(ids, episodes):
        starts = np.arange(0, len(acts) - chunk + 1, stride)
        if starts.size == 0:
            continue
        win = np.lib.stride_tricks.sliding_window_view(acts, chunk, axis=0)[starts]  # (n, A, H)
        out.append(np.swapaxes(win, 1, 2))  # (n, H, A)
        ep.append(np.full(starts.size, e))
        st.append(starts)
    return ActionChunks(
        chunks=np.ascontiguousarray(np.concatenate(out).astype(np.float32)),
        episode=np.concatenate(ep),
        start=np.concatenate(st),
    )


def load_action_chunks(
    repo_id: str,
    root: str | None = None,
    *,
    chunk: int,
    stride: int = 1,
    episodes: Sequence[int] | None = None,
    action_key: str = "action",
) -> ActionChunks:
    """Action chunks ``(B, H, A)`` of a LeRobotDataset's episodes (all, or the listed episode indices).

    Raises:
        ValueError: no ``action_key`` column, unknown episode indices, or ``chunk`` longer than every episode.
    """
    acts, ids, names = episode_actions(repo_id, root, action_key=action_key)
    if episodes is not None:
        wanted = [int(e) for e in episodes]
        missing = sorted(set(wanted) - set(ids))
        if missing:
            raise ValueError(
                f"Episodes {missing} are not in dataset {repo_id!r} (it has episodes {ids[0]}..{ids[-1]})."
            )
        pos = {e: i for i, e in enumerate(ids)}
        acts, ids = [acts[pos[e]] for e in wanted], wanted
    res = chunk_episodes(acts, chunk, stride=stride, episode_ids=ids)
    res.action_names = names
    return res
