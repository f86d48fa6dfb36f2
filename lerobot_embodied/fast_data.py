"""Fast training on LeRobotDatasets that fit in memory: in-memory windows + LeRobot's own training step.

Why: one ``LeRobotDataset[i]`` with observation/action windows costs milliseconds (a Hugging Face ``datasets`` row
access per key and per window step, then per-row torch conversion), so for a small policy ``lerobot-train`` spends
most of its time building batches. A state-only dataset fits in memory many times over, so
:class:`InMemoryWindows` loads its columns once into tensors and gathers whole batches with tensor indexing.

It reproduces LeRobotDataset's item semantics exactly (tested on every index of a recorded dataset): windows from
the policy's delta indices clamped to the episode, ``<key>_is_pad`` masks, scalar columns, the task string. The
order of samples comes from LeRobot's own :class:`EpisodeAwareSampler` (``drop_n_last_frames`` included), and the
step is LeRobot's own ``update_policy`` with its ``make_policy`` / ``make_pre_post_processors`` /
``make_optimizer_and_scheduler``, its metrics tracker and its checkpoint writer, so checkpoints load in
``lerobot-eval`` and resume in ``lerobot-train`` (and vice versa).

Camera features stored as images (``record-demos`` default, ``video=false``) are decoded once into uint8 tensors
and converted to LeRobot's float32 ``(C, H, W)`` in [0, 1] per batch, when the frames fit in
:data:`MAX_IMAGE_BYTES`; video, depth and LeRobot's dataset-side image augmentation (``image_transforms``) keep
LeRobot's path (:func:`in_memory_blockers`). rh_diffusion's and mlp's random-shift augmentation
(``policy.image_random_shift``) runs inside the policy's training forward, so it works on this path and on
lerobot-train's alike (one camera or several: ``observation.images.<name>`` columns are held like any image).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import torch
from lerobot.utils.constants import ACTION

LOW_DIM_DTYPES = frozenset({"float32", "float64", "int64", "int32", "bool"})
#: The most decoded camera-frame bytes (uint8) the fast path holds in memory; larger datasets keep LeRobot's path.
MAX_IMAGE_BYTES = 2 * 1024**3


def in_memory_blockers(features: dict[str, dict], num_frames: int) -> list[str]:
    """Reasons a dataset's features cannot be held by :class:`InMemoryWindows` (empty list = they can).

    Numeric vectors and strings always can; ``image`` features (RGB frames stored in the parquet files) can while
    all frames together stay under :data:`MAX_IMAGE_BYTES` as uint8; ``video`` and depth-map features and anything
    else cannot.

    Args:
        features: ``dataset.meta.features``.
        num_frames: ``dataset.meta.total_frames`` (or the episode-filtered count).
    """
    reasons = []
    video = [k for k, ft in features.items() if ft["dtype"] == "video"]
    if video:
        reasons.append(f"video features {video} (decoded per sample by LeRobot; record with video=false)")
    images = {k: ft for k, ft in features.items() if ft["dtype"] == "image"}
    depth = [k for k, ft in images.items() if (ft.get("info") or {}).get("is_depth_map")]
    if depth:
        reasons.append(f"depth-map features {depth} (LeRobot converts their units per sample)")
    other = [k for k, ft in features.items()
             if ft["dtype"] not in LOW_DIM_DTYPES | {"string", "image", "video"}]  # fmt: skip
    if other:
        reasons.append(f"features of unsupported dtypes {other}")
    if images:
        size = num_frames * sum(int(np.prod(ft["shape"])) for ft in images.values())
        if size > MAX_IMAGE_BYTES:
            reasons.append(
                f"camera frames too large to hold in memory ({size / 1024**3:.1f} GiB as uint8 > "
                f"{MAX_IMAGE_BYTES / 1024**3:.0f} GiB)"
            )
    return reasons


def _decode_images(column) -> torch.Tensor:
    """A pyarrow ``image`` column (structs of PNG/JPEG ``bytes`` or a file ``path``) as uint8 ``(N, C, H, W)``.

    Raises:
        ValueError: for a frame that is not 8-bit (a depth map): the fast path holds RGB/grey frames only.
    """
    import io

    from PIL import Image

    frames = []
    for value in column.to_pylist():
        src = io.BytesIO(value["bytes"]) if value.get("bytes") is not None else value["path"]
        with Image.open(src) as img:
            arr = np.asarray(img)
        if arr.dtype != np.uint8:
            raise ValueError(
                f"image frames of dtype {arr.dtype} (depth?) are not held in memory; use fast_data=false."
            )
        frames.append(arr[:, :, None] if arr.ndim == 2 else arr)  # (H, W, C)
    return torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2).contiguous()  # (N, C, H, W) uint8


@dataclass
class _Episodes:
    start: torch.Tensor  # (E,) absolute index of each episode's first frame
    end: torch.Tensor  # (E,) absolute index one past each episode's last frame


class InMemoryWindows:
    """A LeRobotDataset held as tensors, gathering LeRobotDataset-identical items in batches.

    Numeric columns are held as they are; ``image`` columns as uint8 ``(N, C, H, W)``, converted per batch to
    LeRobot's float32 ``(C, H, W)`` in [0, 1] (what ``ToTensor`` gives, bit for bit).

    Args:
        dataset: a LeRobotDataset (optionally episode-filtered) with ``delta_indices`` set as lerobot-train sets
            them (from the policy's ``observation_delta_indices`` / ``action_delta_indices``).
        action_plan: the name of a per-frame (Hp, A) float32 column holding a plan of the next Hp actions from
            that frame's state (DAgger's ``expert_plan``), or None. When given, the ``action`` window's entries at
            deltas d >= 0 are ``plan[d]`` of the sampled frame and never padded (``action_is_pad`` False there);
            entries at d < 0 (past actions, e.g. LeRobot's ``diffusion``) stay LeRobot's window; the plan column
            itself is left out of the batch. Everything else (other keys, normalization statistics) is unchanged.

    Raises:
        ValueError: if the dataset has video features, image augmentation, or more camera frames than
            :data:`MAX_IMAGE_BYTES` (:func:`in_memory_blockers`; use LeRobot's own DataLoader for those); with
            ``action_plan``: the column is missing, the policy has no action window, or the window reaches past
            the plan.
    """

    def __init__(self, dataset, *, action_plan: str | None = None):
        features = dataset.meta.features
        reasons = in_memory_blockers(features, dataset.num_frames)
        if getattr(dataset, "image_transforms", None) is not None:
            reasons.append("image augmentation (image_transforms)")
        if reasons:
            raise ValueError(
                f"InMemoryWindows cannot hold {dataset.repo_id}: {'; '.join(reasons)}. "
                f"Train it with LeRobot's own data path (fast_data=false)."
            )
        self.images = {k for k, ft in features.items() if ft["dtype"] == "image"}
        import pyarrow as pa

        hf = dataset.hf_dataset
        from lerobot.datasets.feature_utils import get_delta_indices

        delta_ts = dataset.delta_timestamps
        self.delta_indices: dict[str, list[int]] = (
            dict(get_delta_indices(delta_ts, dataset.fps)) if delta_ts is not None else {}
        )
        self.columns: dict[str, torch.Tensor] = {}
        table = hf.with_format(None).data  # pyarrow table: one column read, no per-row Python objects
        for name in table.column_names:
            if features.get(name, {}).get("dtype") == "string":
                continue
            col = table.column(name).combine_chunks()
            if name in self.images:
                self.columns[name] = _decode_images(col)  # (N, C, H, W) uint8
                continue
            n_rows = len(col)
            if isinstance(col, pa.ExtensionArray):  # Array2D/3D features (e.g. DAgger's (H, A) expert_plan)
                col = col.storage
            depth = 0
            while (
                pa.types.is_list(col.type)
                or pa.types.is_fixed_size_list(col.type)
                or pa.types.is_large_list(col.type)
            ):
                col, depth = col.flatten(), depth + 1
            values = col.to_numpy(zero_copy_only=False)  # (N * prod(shape),) dtype kept, or (N,)
            if depth == 1:
                values = values.reshape(n_rows, -1)  # (N, D)
            elif depth > 1:
                values = values.reshape(n_rows, *features[name]["shape"])  # (N, *shape), e.g. (N, H, A)
            self.columns[name] = torch.from_numpy(np.array(values, copy=True))  # own, writable memory
        self.tasks: list[str] = [str(t) for t in dataset.meta.tasks.index]
        self.task_order = dataset.meta.tasks["task_index"].to_numpy()
        index = self.columns["index"].long()
        self._abs_to_rel = torch.full((int(index.max()) + 1,), -1, dtype=torch.long)
        self._abs_to_rel[index] = torch.arange(len(index))
        eps = dataset.meta.episodes
        self._episodes = _Episodes(
            torch.as_tensor(np.asarray(eps["dataset_from_index"]), dtype=torch.long),
            torch.as_tensor(np.asarray(eps["dataset_to_index"]), dtype=torch.long),
        )
        self._task_names = {int(i): name for name, i in zip(self.tasks, self.task_order)}
        self.action_plan = action_plan
        if action_plan is not None:
            _check_action_plan(self.columns, self.delta_indices, action_plan)

    def __len__(self) -> int:
        return len(self.columns["index"])

    def batch(self, rel_indices) -> dict:
        """The collated batch for relative indices (B,), equal to ``default_collate([dataset[i] for i in ...])``.

        Returns:
            ``{key: (B, T, D) windows for delta keys, (B, D) or (B,) otherwise, key_is_pad: (B, T) bool, task: list}``.
        """
        idx = torch.as_tensor(rel_indices, dtype=torch.long)  # (B,)
        # keys with windows are gathered once, below (not as single frames first: for images that is a copy)
        out: dict = {name: col[idx] for name, col in self.columns.items() if name not in self.delta_indices}
        abs_idx = self.columns["index"][idx].long()  # (B,)
        ep = self.columns["episode_index"][idx].long()  # (B,)
        start = self._episodes.start[ep][:, None]  # (B, 1)
        end = self._episodes.end[ep][:, None]  # (B, 1)
        for key, deltas in self.delta_indices.items():
            q = abs_idx[:, None] + torch.as_tensor(deltas, dtype=torch.long)[None, :]  # (B, T)
            out[f"{key}_is_pad"] = (q < start) | (q >= end)
            clamped = torch.maximum(torch.minimum(q, end - 1), start)
            out[key] = self.columns[key][self._abs_to_rel[clamped]]  # (B, T, D) or (B, T, C, H, W)
        for key in self.images:
            out[key] = out[key].float().div_(255)  # (B, C, H, W) or (B, T, C, H, W), as ToTensor
        if self.action_plan is not None:
            plan = out.pop(self.action_plan)  # (B, Hp, A): the plan from each sampled frame's state
            deltas = torch.as_tensor(self.delta_indices[ACTION], dtype=torch.long)  # (T,)
            future = deltas >= 0  # (T,): window steps at or after the sampled frame
            out[ACTION][:, future] = plan[:, deltas[future]].to(out[ACTION].dtype)  # (B, T_future, A)
            out[f"{ACTION}_is_pad"][:, future] = False  # a plan has all its Hp steps
        out["task"] = [self._task_names[int(t)] for t in self.columns["task_index"][idx]]
        return out


def _check_action_plan(
    columns: dict[str, torch.Tensor], delta_indices: dict[str, list[int]], name: str
) -> None:
    """Refuse an ``action_plan`` column that cannot stand in for the action window (see :class:`InMemoryWindows`)."""
    if name not in columns or columns[name].ndim != 3:
        have = tuple(columns[name].shape[1:]) if name in columns else None
        raise ValueError(
            f"action_plan={name!r} needs a per-frame (H, A) column in the dataset, found {have}: record it with "
            "DAgger's labels=expert_plan, or train with labels=window."
        )
    if ACTION not in delta_indices:
        raise ValueError(
            f"action_plan={name!r} replaces the action window, but this policy reads a single action "
            "(no action_delta_indices): use a chunked learner (horizon / chunk_size > 1), or labels=window."
        )
    horizon = int(columns[name].shape[1])
    reach = max(delta_indices[ACTION]) + 1
    if reach > horizon:
        raise ValueError(
            f"the policy's action window reaches {reach} steps ahead but the stored {name!r} plans have {horizon}: "
            f"collect with the learner's horizon ({reach}), or lower the learner's horizon to {horizon}."
        )
    if columns[name].shape[2] != columns[ACTION].shape[-1]:
        raise ValueError(
            f"{name!r} has action dim {columns[name].shape[2]}, the dataset's action has "
            f"{columns[ACTION].shape[-1]}: the plans were not recorded for this dataset's env."
        )


#: sha256 of ``inspect.getsource(lerobot.scripts.lerobot_train.train)`` in the LeRobot release that
#: :func:`fast_train` mirrors (0.6.1). When the installed LeRobot's ``train`` differs, the fast path is not used
#: (``fast_data=auto`` falls back to lerobot-train, saying why): re-read ``train`` against ``fast_train`` (processor
#: overrides, sampler, resume offsets, checkpoint writer), port what changed, then update this hash and
#: ``MIRRORED_LEROBOT``.
MIRRORED_TRAIN_SHA256 = "f2c2f33358951cede0ebc96604209c515d0daff26821867354feec81725bb4de"
MIRRORED_LEROBOT = "0.6.1"


def lerobot_train_sha256() -> str:
    """sha256 of the installed ``lerobot.scripts.lerobot_train.train``'s source."""
    import hashlib
    import inspect

    from lerobot.scripts import lerobot_train

    return hashlib.sha256(inspect.getsource(lerobot_train.train).encode()).hexdigest()


def fast_path_blockers(cfg) -> list[str]:
    """Reasons a TrainPipelineConfig cannot use the fast path (empty list = it can).

    Every config the fast path would not train exactly as lerobot-train does is refused here, with its reason.
    """
    reasons = []
    if lerobot_train_sha256() != MIRRORED_TRAIN_SHA256:
        reasons.append(
            f"the installed LeRobot's train() is not the {MIRRORED_LEROBOT} one the fast path mirrors"
        )
    policy = getattr(cfg, "policy", None)
    if getattr(policy, "use_relative_actions", False):
        reasons.append(
            "relative actions (policy.use_relative_actions: lerobot-train's relative/absolute processors)"
        )
    if getattr(cfg, "is_reward_model_training", False):
        reasons.append("reward-model training")
    if cfg.dataset.streaming:
        reasons.append("a streaming dataset")
    if (
        cfg.dataset.image_transforms.enable
    ):  # rh_diffusion / mlp shift images in the policy (image_random_shift)
        reasons.append("image augmentation (dataset.image_transforms.enable=true)")
    if cfg.peft is not None:
        reasons.append("PEFT")
    # lerobot-train evaluates at steps that are multiples of env_eval_freq: none happens when it exceeds `steps`
    if cfg.env is not None and 0 < cfg.env_eval_freq <= cfg.steps:
        reasons.append(
            f"in-training env evaluation (env_eval_freq={cfg.env_eval_freq} <= steps with env set)"
        )
    if cfg.wandb.enable:
        reasons.append("wandb logging")
    if getattr(cfg, "sample_weighting", None) is not None:
        reasons.append("sample weighting")
    if getattr(cfg.job, "is_remote", False):
        reasons.append("a remote job")
    if getattr(cfg, "eval_split", 0) or getattr(cfg, "eval_steps", 0):
        reasons.append("a held-out eval split")
    return reasons


def fast_train(cfg, *, keep_pretrained_stats: bool = False, action_plan: str | None = None) -> list[float]:
    """Train like ``lerobot.scripts.lerobot_train.train`` (single process) with in-memory batches.

    Same config, seeding, policy/processor/optimizer construction, sample order (EpisodeAwareSampler), training
    step (``update_policy``), metrics logging, checkpoint layout and resume as lerobot-train.

    ``keep_pretrained_stats``: fine-tuning from ``policy.pretrained_path`` keeps the checkpoint's normalization
    statistics (as lerobot-train does on resume) instead of installing the dataset's under weights trained on the
    old ones (DAgger's ``warm_start_stats=fixed``).

    ``action_plan``: train on a stored per-frame plan instead of LeRobot's action window (DAgger's
    ``labels=expert_plan``; see :class:`InMemoryWindows`). The normalization statistics stay the dataset's
    ``action`` statistics (the executed-state labels), so the policy's processors are the same either way.

    Returns the training loss of every step, in order.
    """
    from accelerate import Accelerator
    from lerobot.common.train_utils import (
        get_step_checkpoint_dir,
        load_training_state,
        save_checkpoint,
        should_save_checkpoint,
        update_last_checkpoint,
    )
    from lerobot.datasets import EpisodeAwareSampler, compute_sampler_state
    from lerobot.datasets.factory import make_train_eval_datasets
    from lerobot.optim.factory import make_optimizer_and_scheduler
    from lerobot.policies import make_policy, make_pre_post_processors
    from lerobot.scripts.lerobot_train import update_policy
    from lerobot.utils.logging_utils import AverageMeter, MetricsTracker
    from lerobot.utils.random_utils import set_seed
    from lerobot.utils.utils import init_logging
    from tqdm import tqdm

    cfg.validate()
    blockers = fast_path_blockers(cfg)
    if blockers:
        raise ValueError(f"fast_data=true cannot train with {', '.join(blockers)}; use fast_data=false.")
    accelerator = Accelerator(step_scheduler_with_optimizer=False, cpu=cfg.policy.device == "cpu")
    init_logging(accelerator=accelerator)
    logging.info("lerobot-embodied fast data path: in-memory windows, LeRobot's training step")
    if cfg.seed is not None:
        set_seed(cfg.seed, accelerator=accelerator)
    device = accelerator.device

    dataset, _ = make_train_eval_datasets(cfg)
    policy = make_policy(cfg=cfg.policy, ds_meta=dataset.meta, rename_map=cfg.rename_map)
    active_cfg = cfg.trainable_config
    pretrained = active_cfg.pretrained_path
    processor_kwargs: dict = {}
    keep = bool(pretrained) and (cfg.resume or keep_pretrained_stats)
    if not keep:
        processor_kwargs["dataset_stats"] = dataset.meta.stats
    if pretrained is not None:
        pre_over = {
            "device_processor": {"device": device.type},
            "normalizer_processor": {
                "features": {**policy.config.input_features, **policy.config.output_features},
                "norm_map": policy.config.normalization_mapping,
            },
            "rename_observations_processor": {"rename_map": cfg.rename_map},
        }
        post_over = {
            "unnormalizer_processor": {
                "features": policy.config.output_features,
                "norm_map": policy.config.normalization_mapping,
            }
        }
        if not keep:
            pre_over["normalizer_processor"]["stats"] = dataset.meta.stats
            post_over["unnormalizer_processor"]["stats"] = dataset.meta.stats
        processor_kwargs["preprocessor_overrides"] = pre_over
        processor_kwargs["postprocessor_overrides"] = post_over
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg=cfg.policy,
        pretrained_path=pretrained,
        pretrained_revision=getattr(cfg.policy, "pretrained_revision", None),
        **processor_kwargs,
    )
    optimizer, lr_scheduler = make_optimizer_and_scheduler(cfg, policy)
    step = 0
    if cfg.resume:
        step, optimizer, lr_scheduler = load_training_state(cfg.checkpoint_path, optimizer, lr_scheduler)

    sampler = EpisodeAwareSampler(
        dataset.meta.episodes["dataset_from_index"],
        dataset.meta.episodes["dataset_to_index"],
        episode_indices_to_use=dataset.episodes,
        drop_n_last_frames=getattr(active_cfg, "drop_n_last_frames", 0),
        shuffle=True,
        seed=cfg.seed if cfg.seed is not None else 0,
        absolute_to_relative_idx=dataset.absolute_to_relative_idx,
    )
    if cfg.resume and step > 0:
        sampler.load_state_dict(compute_sampler_state(step, len(sampler), cfg.batch_size, 1))
    windows = InMemoryWindows(dataset, action_plan=action_plan)
    policy, optimizer, lr_scheduler = accelerator.prepare(policy, optimizer, lr_scheduler)

    def batches():
        while True:
            # torch's DataLoader draws one base seed from the global RNG per epoch; doing the same keeps the
            # global RNG stream (diffusion noise, dropout) identical to lerobot-train's for a given seed.
            torch.empty((), dtype=torch.int64).random_()
            buf: list[int] = []
            for i in sampler:
                buf.append(int(i))
                if len(buf) == cfg.batch_size:
                    yield windows.batch(buf)
                    buf = []
            if buf:
                yield windows.batch(buf)

    train_metrics = {
        "loss": AverageMeter("loss", ":.3f", reduction="mean"),
        "grad_norm": AverageMeter("grdn", ":.3f"),
        "lr": AverageMeter("lr", ":0.1e"),
        "update_s": AverageMeter("updt_s", ":.3f", reduction="max"),
        "dataloading_s": AverageMeter("data_s", ":.3f", reduction="max"),
        "samples_per_s": AverageMeter("smp/s", ":.0f"),
    }
    tracker = MetricsTracker(
        cfg.batch_size, dataset.num_frames, dataset.num_episodes, train_metrics, initial_step=step,
        accelerator=accelerator,
    )  # fmt: skip
    logging.info(f"{cfg.steps=} {dataset.num_frames=} {dataset.num_episodes=} output_dir={cfg.output_dir}")
    policy.train()
    it = batches()
    losses: list[float] = []
    progbar = tqdm(total=cfg.steps - step, desc="Training (fast data)", unit="step")
    for _ in range(step, cfg.steps):
        t0 = time.perf_counter()
        batch = preprocessor(next(it))
        tracker.dataloading_s = time.perf_counter() - t0
        tracker, _ = update_policy(
            tracker, policy, batch, optimizer, cfg.optimizer.grad_clip_norm, accelerator=accelerator,
            lr_scheduler=lr_scheduler,
        )  # fmt: skip
        losses.append(float(tracker.loss.val))
        step += 1
        progbar.update(1)
        tracker.step()
        if cfg.log_freq > 0 and step % cfg.log_freq == 0:
            step_time = tracker.update_s.avg + tracker.dataloading_s.avg
            if step_time > 0:
                tracker.samples_per_s = cfg.batch_size / step_time
            logging.info(tracker)
            tracker.reset_averages()
        if cfg.save_checkpoint and should_save_checkpoint(step, cfg.save_freq, cfg.steps):
            logging.info(f"Checkpoint policy after step {step}")
            checkpoint_dir = get_step_checkpoint_dir(cfg.output_dir, cfg.steps, step)
            save_checkpoint(
                checkpoint_dir=checkpoint_dir, step=step, cfg=cfg, policy=accelerator.unwrap_model(policy),
                optimizer=optimizer, scheduler=lr_scheduler, preprocessor=preprocessor,
                postprocessor=postprocessor, num_processes=1, batch_size=cfg.batch_size,
            )  # fmt: skip
            update_last_checkpoint(checkpoint_dir)
    progbar.close()
    logging.info("End of training")
    accelerator.end_training()
    return losses
