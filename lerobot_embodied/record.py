"""``lerobot record-demos``: roll out a task's scripted expert and write a LeRobotDataset (v3, LeRobot's writer).

Usage::

    lerobot record-demos env=fetch env.task=FetchPush-v4 episodes=100 repo_id=local/fetch_push root=DIR seed=0 \
        [action_noise=0.1] [obs_type=pixels_agent_pos] [video=false] [overwrite=false]

Each frame holds the observation in LeRobot's keys (``observation.state``, ``observation.environment_state``,
``observation.image`` with pixels, or one ``observation.images.<name>`` per camera with ``env.cameras=[...]``), the
clean expert label as ``action``, the action actually executed as
``executed_action`` (differs only with ``action_noise``: DART-style noise injected into execution while the clean
label is recorded), ``next.reward`` / ``next.success`` / ``next.done``, the task string, and ``episode_seed`` (episode
``j`` is reset with seed ``seed + j``).

The dataset is written into a hidden sibling folder and moved into ``root`` in one rename once complete, so an
interrupted recording never leaves a half-written dataset at ``root`` (and ``overwrite=true`` keeps the old one until
the new one is complete).
"""

from __future__ import annotations

import os
import shutil
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

from lerobot_embodied.args import CliError
from lerobot_embodied.durable import check_replaceable, remove_abandoned, swap_in, work_name
from lerobot_embodied.hub import validate_repo_id


@dataclass
class RecordDemosConfig:
    """Options of ``lerobot record-demos`` (``env`` is any registered env type with an ``expert_action()``)."""

    # The task: env=fetch env.task=FetchPush-v4 (any registered env whose envs have expert_action()).
    env: EnvConfig | None = None
    # Number of expert episodes to record.
    episodes: int = 50
    # Dataset repo id (org/name); also the default folder name under $HF_LEROBOT_HOME.
    repo_id: str = "local/demos"
    # Where to write the dataset (default $HF_LEROBOT_HOME/<repo_id>); must not exist unless overwrite=true.
    root: str | None = None
    # Episode j is reset with seed + j; the injected action noise is seeded from it too.
    seed: int = 0
    # Std of Gaussian noise added to the EXECUTED action (in action units, clipped to the action space);
    # the clean expert label is what `action` records.
    action_noise: float = 0.0
    # Store camera frames as MP4 video (true) or as images in the parquet files (false).
    video: bool = False
    # Replace an existing dataset at root (the old one is kept until the new one is complete); a folder that is
    # not a LeRobotDataset is refused, never deleted.
    overwrite: bool = False


#: Written beside LeRobot's ``meta/info.json``: how the dataset was recorded (env settings the features do not show).
RECORDING_META = "meta/recording.json"


def write_recording_meta(root: Path, cfg: RecordDemosConfig, successes: list[bool]) -> None:
    """``root/meta/recording.json``: the env config as ``--env.*`` would give it (type, task, obs_type, image size,
    render settings such as Meta-World's ``render_quality``, randomization), seeds and the expert's success, so a
    dataset says how its frames were rendered and which seeds made it."""
    import draccus

    from lerobot_embodied.durable import atomic_write_json

    env = {"type": cfg.env.type, **draccus.encode(cfg.env)}
    for key in ("features", "features_map"):  # LeRobot's info.json holds the features
        env.pop(key, None)
    atomic_write_json(
        Path(root) / RECORDING_META,
        {"env": env, "episodes": cfg.episodes, "seed": cfg.seed, "episode_seeds": [cfg.seed, cfg.seed + cfg.episodes - 1],
         "action_noise": cfg.action_noise, "expert_successes": int(sum(successes))},
    )  # fmt: skip


@dataclass
class EnvOnly:
    """Just an env choice, for parsing ``--env.*`` flags on their own."""

    env: EnvConfig


def dataset_features(env_cfg) -> dict[str, dict]:
    """LeRobotDataset features for an env config's observations and actions, plus provenance columns.

    Returns:
        ``{key: {"dtype", "shape", "names"}}`` with keys in LeRobot's names (``observation.state`` (Ds,),
        ``observation.environment_state`` (De,), ``observation.image`` (H, W, 3), ``action`` (A,)), and
        ``executed_action`` (A,), ``next.reward`` (1,), ``next.success`` (1,), ``next.done`` (1,), ``episode_seed`` (1,).
    """
    from lerobot.configs import FeatureType
    from lerobot.utils.constants import ACTION

    feats: dict[str, dict] = {}
    for raw_key, ft in env_cfg.features.items():
        key = env_cfg.features_map[raw_key]
        shape = tuple(int(s) for s in ft.shape)
        if ft.type is FeatureType.VISUAL:
            feats[key] = {"dtype": "image", "shape": shape, "names": ["height", "width", "channels"]}
        else:
            stem = key.split(".")[-1]
            # the env's own entry names (e.g. Fetch's observation layout), else generic ones
            names = getattr(env_cfg, "feature_names", {}).get(raw_key) or [
                f"{stem}_{i}" for i in range(shape[0])
            ]
            feats[key] = {"dtype": "float32", "shape": shape, "names": list(names)}
    if ACTION not in feats:
        raise CliError(f"env {env_cfg.type!r} declares no {ACTION!r} feature; cannot record demonstrations.")
    feats["executed_action"] = {**feats[ACTION], "names": list(feats[ACTION]["names"])}
    feats["next.reward"] = {"dtype": "float32", "shape": (1,), "names": None}
    feats["next.success"] = {"dtype": "bool", "shape": (1,), "names": None}
    feats["next.done"] = {"dtype": "bool", "shape": (1,), "names": None}
    feats["episode_seed"] = {"dtype": "int64", "shape": (1,), "names": None}
    return feats


#: LeRobot's own names for raw env keys (``envs/utils.py::preprocess_observation``), used where a config's
#: ``features_map`` does not name the key its env returns.
LEROBOT_RAW_KEYS: dict[str, str] = {
    "pixels": OBS_IMAGE,
    "agent_pos": OBS_STATE,
    "environment_state": OBS_ENV_STATE,
}


def build_env(env_cfg):
    """One env of ``env_cfg`` with its expert (:func:`lerobot_env_embodied.single_env.make_single_env`), or a
    one-line CliError when the env cannot be built here."""
    from lerobot_env_embodied.single_env import make_single_env

    try:
        return make_single_env(env_cfg)
    except ValueError as e:
        raise CliError(str(e)) from e


def frame_from_obs(obs: dict, env_cfg, feats: dict[str, dict]) -> dict:
    """Map one raw env observation to dataset keys (numpy arrays; images (Hi, Wi, 3) uint8).

    Args:
        obs: the env's raw observation dict (``agent_pos`` (Ds,), ``environment_state`` (De,), ``pixels``: one
            frame, or ``{camera: frame}`` recorded as ``observation.images.<camera>``).
        env_cfg: its EnvConfig (for ``features_map``).
        feats: the dataset features (from :func:`dataset_features`); keys not in it are dropped.
    """
    frame = {}
    flat = {}
    # a dict of cameras under "pixels" -> "pixels/<cam>", as LeRobot's configs
    for raw_key, value in obs.items():
        if isinstance(value, dict):
            flat.update({f"{raw_key}/{k}": v for k, v in value.items()})
        else:
            flat[raw_key] = value
    for raw_key, value in flat.items():
        # an env config that maps only its own names (LeRobot's metaworld: "pixels/top") gets LeRobot's defaults
        key = env_cfg.features_map.get(raw_key) or LEROBOT_RAW_KEYS.get(raw_key)
        if key is None or key not in feats:
            continue
        frame[key] = np.asarray(value, dtype=np.uint8 if feats[key]["dtype"] == "image" else np.float32)
    return frame


def task_string(env) -> str:
    """The env's language instruction (``task_description`` or ``task`` through its wrappers), or ""."""
    for name in ("task_description", "task"):
        try:
            value = env.get_wrapper_attr(name)
        except AttributeError:
            continue
        if isinstance(value, str) and value:
            return value
    return ""


def record_demos(cfg: RecordDemosConfig) -> tuple[Path, dict]:
    """Record ``cfg.episodes`` expert episodes into a LeRobotDataset at ``cfg.root``.

    Returns:
        (root, summary) where summary has ``episodes``, ``frames``, ``expert_success_rate`` and the per-episode
        ``seeds`` and ``successes``.

    Raises:
        CliError: on bad options (an invalid ``repo_id``, episodes < 1, negative noise, an existing root without
            overwrite=true, overwrite=true on a root that is not a dataset, an env without ``expert_action()``).
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.utils.constants import ACTION, HF_LEROBOT_HOME
    from tqdm import tqdm

    if cfg.env is None:
        raise CliError(
            "record-demos needs an env, e.g. env=fetch env.task=FetchPush-v4 (`lerobot info` lists envs)."
        )
    if cfg.episodes < 1:
        raise CliError(f"episodes must be >= 1, got {cfg.episodes}.")
    if cfg.seed < 0:  # numpy's generators and gymnasium's reset take non-negative seeds only
        raise CliError(f"seed must be >= 0 (episode j is reset with seed + j), got {cfg.seed}. E.g. seed=0.")
    if not cfg.action_noise >= 0:
        raise CliError(f"action_noise must be >= 0 (std of executed-action noise), got {cfg.action_noise}.")
    validate_repo_id(cfg.repo_id)  # also keeps the default root inside $HF_LEROBOT_HOME
    root = Path(cfg.root) if cfg.root else Path(HF_LEROBOT_HOME) / cfg.repo_id
    if root.exists() and not cfg.overwrite:
        raise CliError(f"root {str(root)!r} already exists; choose another root or pass overwrite=true.")
    if cfg.overwrite:
        check_replaceable(root, "dataset")  # before any work: only a dataset (or an empty folder) is replaced
    parent = next(p for p in root.absolute().parents if p.exists())
    if not os.access(parent, os.W_OK):  # before any episode: the dataset is written beside root, then renamed
        raise CliError(f"root={root}: {parent} is not writable; give a root you can write to.")
    root.parent.mkdir(parents=True, exist_ok=True)
    # What a killed recording of this root left behind: its unfinished copy, and the replaced dataset once the new
    # one is in place (while root is missing, .old-* is the only copy: it stays).
    remove_abandoned(root.parent, f".{root.name}.partial-")
    if root.exists():
        remove_abandoned(root.parent, f".{root.name}.old-")
    partial = root.parent / f".{root.name}.{work_name('partial')}{uuid.uuid4().hex[:8]}"

    env_cfg = cfg.env
    feats = dataset_features(env_cfg)
    env = build_env(env_cfg)
    try:
        expert = env.get_wrapper_attr("expert_action")
    except AttributeError as e:
        env.close()
        raise CliError(
            f"env {env_cfg.type!r} task {env_cfg.task!r} has no expert_action(); cannot record."
        ) from e
    low, high = env.action_space.low, env.action_space.high
    task = task_string(env)

    ds = LeRobotDataset.create(
        repo_id=cfg.repo_id, fps=env_cfg.fps, features=feats, root=partial, use_videos=cfg.video
    )
    seeds, successes, frames = [], [], 0
    try:
        for ep in tqdm(range(cfg.episodes), desc=f"record-demos {env_cfg.type}/{env_cfg.task}", unit="ep"):
            ep_seed = cfg.seed + ep
            noise_rng = np.random.default_rng([cfg.seed, ep])
            obs, info = env.reset(seed=ep_seed)
            success = False
            while True:
                label = np.asarray(expert(), dtype=np.float32)  # (A,)
                executed = label
                if cfg.action_noise > 0:
                    executed = label + cfg.action_noise * noise_rng.standard_normal(label.shape)
                    executed = np.clip(executed, low, high).astype(np.float32)
                frame = frame_from_obs(obs, env_cfg, feats)
                obs, reward, terminated, truncated, info = env.step(executed)
                step_success = bool(info.get("is_success", False))
                success = success or step_success
                done = bool(terminated or truncated)
                frame.update(
                    {
                        ACTION: label,
                        "executed_action": np.asarray(executed, dtype=np.float32),
                        "next.reward": np.array([reward], dtype=np.float32),
                        "next.success": np.array([step_success]),
                        "next.done": np.array([done]),
                        "episode_seed": np.array([ep_seed], dtype=np.int64),
                        "task": task,
                    }
                )
                ds.add_frame(frame)
                frames += 1
                if done:
                    break
            ds.save_episode()
            seeds.append(ep_seed)
            successes.append(success)
        ds.finalize()
        write_recording_meta(partial, cfg, successes)
    except BaseException:
        env.close()
        shutil.rmtree(partial, ignore_errors=True)
        raise
    env.close()

    if root.exists():  # overwrite=true: swap in the complete new dataset, then drop the old one
        try:
            check_replaceable(root, "dataset")  # again: it may have changed while recording
        except CliError:
            shutil.rmtree(partial, ignore_errors=True)  # our own unfinished copy
            raise
    old = root.parent / f".{root.name}.{work_name('old')}{uuid.uuid4().hex[:8]}"
    swap_in(partial, root, old=old)  # overwrite=true: the complete new dataset replaces the old one at once
    summary = {
        "episodes": cfg.episodes,
        "frames": frames,
        "expert_success_rate": float(np.mean(successes)),
        "seeds": seeds,
        "successes": successes,
    }
    return root, summary
