"""The one copy of the tests' tiny settings: a tiny rh_diffusion (as config fields and as front-door tokens), and the
record of demos the root conftest's ``recorded_demos`` fixture returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

#: A tiny rh_diffusion (H=8, Ta=4, To=2, a 2-level U-Net of 32/64 channels) that samples in a few ms.
TINY_RH_DIFFUSION: dict[str, object] = {
    "horizon": 8,
    "n_action_steps": 4,
    "n_obs_steps": 2,
    "down_dims": (32, 64),
    "state_encoder_dim": 32,
    "diffusion_step_embed_dim": 32,
    "num_inference_steps": 5,
}


#: The synthetic state-based policies' dimensions: state, environment state, action.
STATE_DIM, ENV_DIM, ACTION_DIM = 4, 3, 2


def state_features() -> tuple[dict, dict]:
    """``(input_features, output_features)`` of a state + env-state policy of the dimensions above."""
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

    inputs = {OBS_STATE: PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
              OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (ENV_DIM,))}  # fmt: skip
    return inputs, {ACTION: PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))}


def observation(batch_size: int = 2, seed: int = 0, history: int | None = None) -> dict:
    """Random normalized observation: (B, D) or, with `history`, (B, history, D)."""
    import torch
    from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE

    g = torch.Generator().manual_seed(seed)
    lead = (batch_size,) if history is None else (batch_size, history)
    return {
        OBS_STATE: torch.rand((*lead, STATE_DIM), generator=g) * 2 - 1,
        OBS_ENV_STATE: torch.rand((*lead, ENV_DIM), generator=g) * 2 - 1,
    }


def spell(value: object) -> str:
    """A config value as a front-door token spells it (``(32, 64)`` -> ``[32,64]``)."""
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(spell(v) for v in value) + "]"
    return str(value).lower() if isinstance(value, bool) else str(value)


def tokens(prefix: str, fields: dict[str, object]) -> list[str]:
    """``fields`` as front-door tokens under ``prefix`` (``tokens("policy.learner", {...})``)."""
    return [f"{prefix}.{key}={spell(value)}" for key, value in fields.items()]


@dataclass
class Demos:
    """Expert episodes recorded for a test: the LeRobotDataset's repo id and root, and the recorder's summary."""

    repo_id: str
    root: Path
    summary: dict = field(default_factory=dict)


@dataclass
class Trained:
    """A policy the root conftest's ``tiny_checkpoint`` trained: its ``output_dir``, steps and process output."""

    out: Path
    steps: int
    log: str

    @property
    def pretrained(self) -> Path:
        """The ``pretrained_model`` folder of the last step's checkpoint."""
        return self.out / "checkpoints" / f"{self.steps:06d}" / "pretrained_model"


def save_untrained(cfg, env_cfg, out) -> Path:
    """Write ``out`` as lerobot-train's ``pretrained_model`` for ``env_cfg``: config, weights (``torch.manual_seed(0)``
    init), processors with identity normalization statistics."""
    import torch
    from lerobot.configs.types import FeatureType
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    torch.manual_seed(0)  # weight init
    policy = make_policy(cfg, env_cfg=env_cfg)
    policy.save_pretrained(out)
    stats = {}
    for key, ft in {**cfg.input_features, **cfg.output_features}.items():
        if ft.type is not FeatureType.VISUAL:
            one = torch.ones(ft.shape)
            stats[key] = {"mean": 0 * one, "std": one, "min": -one, "max": one}
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return Path(out)
