"""``DaggerPolicy``: delegates training, inference and saving to the wrapped learner policy.

Data contract (the learner's): ``select_action(batch) -> (B, A)``, ``predict_action_chunk(batch) -> (B, T, A)``,
``forward(batch) -> (loss, dict | None)``. Weights are saved under the ``learner.`` prefix in one safetensors file.
"""

# No `from __future__ import annotations`: LeRobot's contract test reads the `config` annotation of `__init__`
# as a class (`issubclass(cfg_cls, annotation)`).
from pathlib import Path

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor

from .configuration_dagger import DaggerConfig


class DaggerPolicy(PreTrainedPolicy):
    """A ``dagger`` policy: a thin wrapper whose ``learner`` is any registered LeRobot policy."""

    config_class = DaggerConfig
    name = "dagger"

    def __init__(self, config: DaggerConfig, **kwargs):
        super().__init__(config)
        from lerobot.policies.factory import get_policy_class

        config.sync_learner()
        self.config = config
        learner_cls = get_policy_class(config.learner.type)
        self.learner = learner_cls(config.learner, **kwargs)

    def get_optim_params(self):
        return self.learner.get_optim_params()

    def reset(self) -> None:
        self.learner.reset()

    def forward(self, batch: dict[str, Tensor], *args, **kwargs):
        return self.learner.forward(batch, *args, **kwargs)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], *args, **kwargs) -> Tensor:
        return self.learner.select_action(batch, *args, **kwargs)  # (B, A)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], *args, **kwargs) -> Tensor:
        return self.learner.predict_action_chunk(batch, *args, **kwargs)  # (B, T, A)

    def planned_actions(self) -> Tensor | None:
        """The learner's current plan ahead, (B, H', A) (its ``planned_actions()``), or None.

        None too when the learner offers no ``planned_actions()`` (LeRobot's built-in policies do not).
        """
        planned = getattr(self.learner, "planned_actions", None)
        return planned() if callable(planned) else None

    def planned_tokens(self) -> Tensor | None:
        """The learner's action tokens of the current plan, (B, K) (its ``planned_tokens()``), or None."""
        planned = getattr(self.learner, "planned_tokens", None)
        return planned() if callable(planned) else None

    def update(self) -> None:
        """Forward LeRobot's post-optimizer-step hook (e.g. EMA) to the learner when it has one."""
        update = getattr(self.learner, "update", None)
        if callable(update):
            update()

    def export_learner(self, save_directory: str | Path) -> Path:
        """Write the bare learner (its own config type and weights) to ``save_directory``; returns it.

        Processors are not part of a policy's ``save_pretrained``: copy ``policy_preprocessor*`` /
        ``policy_postprocessor*`` from the dagger checkpoint beside it (they are the learner's own).
        """
        save_directory = Path(save_directory)
        self.learner.save_pretrained(save_directory)
        return save_directory
