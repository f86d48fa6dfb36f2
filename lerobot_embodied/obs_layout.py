"""Refuse to run a checkpoint on observations it was not trained on (e.g. Fetch's ``world`` vs ``relative``).

A Fetch ``environment_state`` has 15 entries in both layouts, so a layout mismatch gives no shape error: the policy
would silently read block Euler angles as block-to-gripper offsets. The entry names settle it. They come from:

- the env config (``feature_names``, for the env a command is about to build);
- a recorded dataset (``meta/info.json`` ``features[key]["names"]``; datasets recorded before the layouts were
  named carry generic ``environment_state_<i>`` names, which say nothing);
- a checkpoint's ``train_config.json``: its dataset's names when that dataset is on disk, else its ``env`` section
  (a Fetch env section written before ``obs_layout`` existed means the ``world`` layout).
"""

from __future__ import annotations

import json
from pathlib import Path

from lerobot_embodied.args import CliError

# Raw env keys whose entry names are compared, and their LeRobot keys.
_VECTOR_KEYS = {"agent_pos": "observation.state", "environment_state": "observation.environment_state"}


def _generic(names: list[str] | None) -> bool:
    return not names or all(n.rsplit("_", 1)[-1].isdigit() for n in names)


def env_names(env_cfg) -> dict[str, list[str]]:
    """LeRobot key -> entry names of the env config's vector observations (empty when the env names none)."""
    names = getattr(env_cfg, "feature_names", {}) or {}
    return {_VECTOR_KEYS[k]: list(v) for k, v in names.items() if k in _VECTOR_KEYS}


def dataset_names(root: str | Path) -> dict[str, list[str]]:
    """LeRobot key -> entry names recorded in the dataset at ``root`` (generic names left out)."""
    info = Path(root) / "meta" / "info.json"
    try:
        feats = json.loads(info.read_text())["features"]
    except (OSError, ValueError, KeyError):
        return {}
    out = {}
    for key in _VECTOR_KEYS.values():
        names = (feats.get(key) or {}).get("names")
        if isinstance(names, list) and not _generic(names):
            out[key] = [str(n) for n in names]
    return out


def checkpoint_names(policy_dir: str | Path) -> tuple[dict[str, list[str]], str]:
    """The entry names a checkpoint was trained on, and where they came from ("" when nothing says)."""
    cfg_path = Path(policy_dir) / "train_config.json"
    try:
        train_cfg = json.loads(cfg_path.read_text())
    except (OSError, ValueError):
        return {}, ""
    root = (train_cfg.get("dataset") or {}).get("root")
    if root:
        names = dataset_names(root)
        if names:
            return names, f"its training dataset {root}"
    env = train_cfg.get("env") or {}
    if env.get("type") == "fetch" and env.get("task"):
        from lerobot_env_embodied.configs import FetchEnv

        layout = env.get("obs_layout", "world")  # written before obs_layout existed: the world layout
        try:  # a padded environment_state (env.env_state_dim, a multi-task run) has generic names
            cfg = FetchEnv(task=env["task"], obs_layout=layout, env_state_dim=env.get("env_state_dim"))
        except ValueError:
            return {}, ""
        return env_names(cfg), f"its train_config.json (env.obs_layout={layout})"
    return {}, ""


def _describe(key: str, names: list[str]) -> str:
    if key == "observation.environment_state":
        from lerobot_env_embodied.fetch import fetch_layout_of

        layout = fetch_layout_of(names)
        if layout is not None:
            return f"the Fetch {layout!r} layout"
    shown = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
    return f"[{shown}] ({len(names)} entries)"


def check_same_observations(
    first: dict[str, list[str]], first_is: str, second: dict[str, list[str]], second_is: str, fix: str
) -> None:
    """Raise a CliError naming both layouts when a key both sides name has different entry names.

    ``first_is`` / ``second_is`` are phrases such as "the policy (trained on X) expects"; ``fix`` says what to do.
    """
    for key in sorted(set(first) & set(second)):
        if first[key] != second[key]:
            raise CliError(
                f"{key} layout mismatch: {first_is} {_describe(key, first[key])}, but {second_is} "
                f"{_describe(key, second[key])}. {fix}"
            )


def trained_env(policy_dir: str | Path | None) -> dict:
    """The ``env`` section of a checkpoint's ``train_config.json`` (``{}`` when there is none)."""
    if policy_dir is None:
        return {}
    try:
        env = json.loads((Path(policy_dir) / "train_config.json").read_text()).get("env")
    except (OSError, ValueError, AttributeError):
        return {}
    return env if isinstance(env, dict) else {}


def retrain_fix(policy_dir: str | Path | None, env_cfg) -> str:
    """What to do about a checkpoint that does not fit ``env_cfg``: its own env's arguments when they are known."""
    env = trained_env(policy_dir)
    if env.get("type") and env.get("task"):
        same = f"env={env['type']} env.task={env['task']}"
        layout = env.get("obs_layout") or (
            "world" if env["type"] == "fetch" else None
        )  # see checkpoint_names
        if layout:
            same += f" env.obs_layout={layout}"
        if env.get("env_state_dim"):  # a padded, multi-task environment_state
            same += f" env.env_state_dim={env['env_state_dim']}"
        return f"Evaluate it on the env it was trained on ({same}), or train a policy on {env_cfg.type}/{env_cfg.task}."
    return f"Evaluate it on the env it was trained on, or train a policy on {env_cfg.type}/{env_cfg.task}."


def _entries(shape) -> str:
    shape = [int(s) for s in shape]
    return f"{shape[0]} entries" if len(shape) == 1 else f"shape {shape}"


def check_features_on_env(features: dict, env_cfg, policy: str, fix: str) -> None:
    """Refuse a policy whose input/output features do not fit the env's, before any weights are loaded.

    Args:
        features: the policy config's ``{**input_features, **output_features}`` (``PolicyFeature`` or the
            ``{"type", "shape"}`` dicts of a ``config.json``).
        env_cfg: the LeRobot ``EnvConfig``; its features become policy keys as ``make_policy`` maps them
            (``env_to_policy_features``: images channel-first).
        policy: how to name the policy in the message (e.g. "the policy DIR").
        fix: the sentence that says what to do.

    Raises:
        CliError: one line naming every key whose shape differs (``observation.environment_state: 6 entries
            trained, 15 given``) or that the env does not give at all.
    """
    from lerobot.envs.utils import env_to_policy_features

    given = {k: tuple(int(s) for s in ft.shape) for k, ft in env_to_policy_features(env_cfg).items()}
    problems = []
    for key in sorted(features):
        ft = features[key]
        want = tuple(int(s) for s in (ft["shape"] if isinstance(ft, dict) else ft.shape))
        if key not in given:
            problems.append(f"{key}: {_entries(want)} trained, none given")
        elif given[key] != want:
            got = _entries(given[key]).removesuffix(" entries") if len(want) == 1 else _entries(given[key])
            problems.append(f"{key}: {_entries(want)} trained, {got} given")
    if problems:
        raise CliError(
            f"{policy} does not fit the env {env_cfg.type}/{env_cfg.task} ({'; '.join(problems)}). {fix}"
        )


def _config_features(policy_dir: Path) -> dict:
    """``{**input_features, **output_features}`` of a checkpoint's ``config.json`` (``{}`` when unreadable)."""
    try:
        cfg = json.loads((policy_dir / "config.json").read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(cfg, dict):
        return {}
    feats = {**(cfg.get("input_features") or {}), **(cfg.get("output_features") or {})}
    return {k: v for k, v in feats.items() if isinstance(v, dict) and isinstance(v.get("shape"), list)}


def env_cameras(env_cfg) -> list[str]:
    """The LeRobot camera keys an env config's observations carry (``observation.image`` / ``.images.<name>``)."""
    from lerobot.configs import FeatureType

    return sorted(
        env_cfg.features_map[k] for k, ft in env_cfg.features.items() if ft.type is FeatureType.VISUAL
    )


def checkpoint_cameras(policy_dir: str | Path) -> list[str] | None:
    """The camera keys a checkpoint's policy reads (its ``config.json`` VISUAL input features), None if unknown."""
    try:
        feats = json.loads((Path(policy_dir) / "config.json").read_text())["input_features"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return sorted(k for k, ft in feats.items() if isinstance(ft, dict) and ft.get("type") == "VISUAL")


def check_policy_on_env(policy_dir: str | Path | None, env_cfg) -> None:
    """Refuse a local checkpoint whose cameras, features' shapes or training observations' entry names differ from
    ``env_cfg``'s (no-op when unknown): a policy that reads cameras runs only on an env that renders exactly those
    cameras (the message names both sets); the shapes say another task or env (FetchReach's 6
    ``environment_state`` entries against FetchPush's 15); the names another layout of the same task."""
    if policy_dir is None or not Path(policy_dir).is_dir():
        return
    cams = checkpoint_cameras(policy_dir)
    if cams and cams != env_cameras(env_cfg):
        raise CliError(
            f"camera mismatch: the policy {policy_dir} reads the cameras {cams}, but the env "
            f"{env_cfg.type}/{env_cfg.task} gives {env_cameras(env_cfg)}. Evaluate it with the cameras it was "
            "trained on (env.obs_type=pixels_agent_pos env.cameras=[...], or no env.cameras for "
            "observation.image), or retrain."
        )
    fix = retrain_fix(policy_dir, env_cfg)
    feats = _config_features(Path(policy_dir))
    if feats:
        check_features_on_env(feats, env_cfg, f"the policy {policy_dir}", fix)
    trained, source = checkpoint_names(policy_dir)
    if trained:
        from lerobot_env_embodied.fetch import fetch_layout_of

        layout = fetch_layout_of(trained.get("observation.environment_state"))
        if layout is not None:  # same shapes, other entry names: the layout is what differs
            fix = f"Evaluate it on the layout it was trained on (env.obs_layout={layout}), or retrain on this one."
        check_same_observations(
            trained, f"the policy {policy_dir} (from {source}) expects", env_names(env_cfg),
            f"the env {env_cfg.type}/{env_cfg.task} gives", fix,
        )  # fmt: skip


def check_dataset_on_env(root: str | Path | None, env_cfg) -> None:
    """Refuse training on a dataset whose observation layout differs from the env the run names."""
    if root is None:
        return
    recorded = dataset_names(root)
    if recorded:
        check_same_observations(
            recorded, f"the dataset {root} holds", env_names(env_cfg),
            f"the env {env_cfg.type}/{env_cfg.task} gives",
            "Pass the dataset's layout (e.g. env.obs_layout=world), or record the demos again in this one.",
        )  # fmt: skip
