"""Helpers of the rollout-backend tests: tiny untrained stochastic checkpoints saved like lerobot-train's."""

from lerobot_policy_rh_diffusion import RhDiffusionConfig
from tiny import TINY_RH_DIFFUSION, save_untrained

#: `lerobot compare` keys of the fake-episode tests: two arms on the obstacle task, a sequential design that can stop
#: before its 60 trials.
SEQUENTIAL_COMPARE_ARGS = (
    "policy_a=ckptA",
    "policy_b=ckptB",
    "env=obstacle",
    "trials=60",
    "sequential=true",
    "max_discordant=40",
)


def save_tiny_rh_diffusion(out, env_cfg, *, num_inference_steps: int = 3):
    """The tests' tiny rh_diffusion, untrained (stochastic: every plan draws noise), as a ``pretrained_model`` folder
    for ``env_cfg``, with identity normalization statistics."""
    fields = {**TINY_RH_DIFFUSION, "num_inference_steps": num_inference_steps}
    return str(save_untrained(RhDiffusionConfig(**fields, device="cpu", push_to_hub=False), env_cfg, out))
