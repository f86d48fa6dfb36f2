"""One loader for "a policy and its processors, for rollouts on an env": used by `lerobot compare`, the DAgger loop
and the Rerun rollout recorder.

LeRobot builds the four pieces a rollout needs separately (``make_policy``, ``make_pre_post_processors`` from the
checkpoint's saved pipelines, ``make_env_pre_post_processors``); :func:`load_policy` builds them once, the way
``lerobot-eval`` does, and returns them typed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass
class LoadedPolicy:
    """A pretrained policy in eval mode with the processors ``lerobot-eval``'s rollout applies around it.

    ``bundle["policy"]`` style access is kept (``__getitem__``) for callers that treat it as a mapping.
    """

    policy: Any  # a lerobot PreTrainedPolicy
    pre: Any  # the checkpoint's saved preprocessor pipeline (normalization, device)
    post: Any  # its postprocessor (unnormalization)
    env_pre: Any  # LeRobot's env-side pre / post processors for this env and policy
    env_post: Any

    def __getitem__(self, key: str) -> Any:
        return getattr(self, key)


def _available(device: str) -> str:
    """``device``, or the device LeRobot picks when it is not available here (warned, as ``PreTrainedConfig`` does
    for a config's own device: ``lerobot eval policy.device=cuda`` on a CPU machine falls back the same way)."""
    import logging

    from lerobot.utils.device_utils import auto_select_torch_device, is_torch_device_available

    try:
        ok = is_torch_device_available(device)
    except ValueError as e:  # an unknown device name
        from lerobot_embodied.args import CliError

        raise CliError(f"policy.device={device!r}: {e}") from e
    if ok:
        return device
    auto = auto_select_torch_device().type
    logging.getLogger(__name__).warning(f"Device {device!r} is not available. Switching to {auto!r}.")
    return auto


def check_policy_folder(path: str | None) -> None:
    """Refuse a local policy folder whose ``config.json`` does not parse as its own ``type`` (a folder mixing two
    policies' files: lerobot-eval's draccus would print its complaint and exit 1); other paths are left to LeRobot.

    Raises:
        CliError: one line naming the folder, its type and draccus' reason.
    """
    import json

    import draccus.utils
    from lerobot.configs.policies import PreTrainedConfig

    from lerobot_embodied.args import CliError

    if path is None or not (Path(path) / "config.json").is_file():
        return
    try:
        kind = json.loads((Path(path) / "config.json").read_text()).get("type")
    except (OSError, ValueError, AttributeError):
        return  # the front door's handler names malformed JSON itself
    try:
        PreTrainedConfig.from_pretrained(path)
    except draccus.utils.DraccusException as e:
        raise CliError(
            f"policy.path={path}: its config.json is not a valid {kind!r} config ({' '.join(str(e).split())}); "
            "the folder mixes files of two policies: save or push the checkpoint again, or give its own folder."
        ) from e


def load_policy(path: str, env_cfg, *, device: str | None = None) -> LoadedPolicy:
    """Load a pretrained policy (a ``pretrained_model`` folder or a Hub id in the cache) for rollouts on ``env_cfg``.

    Args:
        path: the checkpoint folder or Hub id (``PreTrainedConfig.from_pretrained`` resolves either).
        env_cfg: the LeRobot ``EnvConfig`` the rollouts run on (features and env processors come from it).
        device: where to run it (``None``: the device the checkpoint's config names).

    Raises whatever ``PreTrainedConfig.from_pretrained`` raises for a missing or malformed checkpoint (callers
    turn that into their own one-line error), and a one-line ``CliError`` when the checkpoint's features do not fit
    ``env_cfg`` (:func:`~lerobot_embodied.obs_layout.check_features_on_env`).
    """
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.factory import make_env_pre_post_processors
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from lerobot_embodied.obs_layout import check_features_on_env, retrain_fix

    cfg = PreTrainedConfig.from_pretrained(path)
    cfg.pretrained_path = path
    local = path if Path(path).is_dir() else None
    check_features_on_env(  # before make_policy loads weights of another shape (a size-mismatch traceback)
        {**cfg.input_features, **cfg.output_features},
        env_cfg,
        f"the policy {path}",
        retrain_fix(local, env_cfg),
    )
    if device:
        cfg.device = _available(device)
    policy = make_policy(cfg=cfg, env_cfg=env_cfg)
    policy.eval()
    pre, post = make_pre_post_processors(
        policy_cfg=cfg,
        pretrained_path=path,
        preprocessor_overrides={"device_processor": {"device": str(policy.config.device)}},
    )
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=cfg)
    return LoadedPolicy(policy=policy, pre=pre, post=post, env_pre=env_pre, env_post=env_post)
