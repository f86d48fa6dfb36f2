"""``--policy.type=dagger``: a policy config that holds any registered learner's config.

    lerobot-train --policy.type=dagger --policy.learner.type=rh_diffusion --policy.learner.horizon=16 ...

Training, saving and ``select_action`` delegate to the learner (see :mod:`.modeling_dagger`), so a ``dagger``
checkpoint is evaluated, pushed and loaded like any policy, and :meth:`DaggerPolicy.export_learner` writes the bare
learner. Delta indices, optimizer and scheduler presets and feature validation are the learner's.

Without ``--policy.learner.type`` the learner is ``rh_diffusion`` at its defaults (:data:`DEFAULT_LEARNER`), so
``DaggerConfig()`` and LeRobot's ``make_policy_config("dagger")`` build like every other policy type.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import NormalizationMode

# The learner type used when none is given: this suite's receding-horizon diffusion policy (its plugin,
# lerobot_policy_rh_diffusion, registers it; LeRobot's scripts import installed plugins before parsing).
DEFAULT_LEARNER = "rh_diffusion"


class LearnerConfig:
    """The choice type of ``policy.learner``: every registered policy type except ``dagger`` itself.

    A plain ``PreTrainedConfig`` field would make draccus expand ``dagger`` inside ``dagger`` without end; this
    structural choice type (draccus' ``ChoiceType`` protocol) offers the same registry minus the wrapper.
    """

    @classmethod
    def get_known_choices(cls) -> dict[str, type]:
        return {k: v for k, v in PreTrainedConfig.get_known_choices().items() if k != "dagger"}

    @classmethod
    def get_choice_class(cls, name: str) -> type:
        known = cls.get_known_choices()
        if name not in known:
            raise KeyError(
                f"Unknown learner type {name!r}. Registered: {', '.join(sorted(known))}. "
                "Pass --policy.learner.type=<one of these>."
            )
        return known[name]

    @classmethod
    def get_choice_name(cls, subcls: type) -> str:
        return PreTrainedConfig.get_choice_name(subcls)

    @classmethod
    def default_choice_name(cls) -> str | None:
        """:data:`DEFAULT_LEARNER` when it is registered (``--policy.learner.<field>=`` then configures it)."""
        return DEFAULT_LEARNER if DEFAULT_LEARNER in cls.get_known_choices() else None


def default_learner() -> PreTrainedConfig:
    """The learner of a ``dagger`` config given none: :data:`DEFAULT_LEARNER` at its defaults.

    Raises:
        ValueError: when that type is not registered (its plugin is not installed or not imported yet).
    """
    known = LearnerConfig.get_known_choices()
    if DEFAULT_LEARNER not in known:
        raise ValueError(
            f"`--policy.type=dagger` without a learner trains {DEFAULT_LEARNER}, which is not registered "
            f"(registered: {', '.join(sorted(known))}). Install and import lerobot_policy_{DEFAULT_LEARNER}, "
            "or add --policy.learner.type=<type>."
        )
    return known[DEFAULT_LEARNER]()


@PreTrainedConfig.register_subclass("dagger")
@dataclass
class DaggerConfig(PreTrainedConfig):
    """The ``dagger`` wrapper: ``learner`` is the wrapped policy's config (any registered type but dagger)."""

    # The wrapped learner: --policy.learner.type=<any registered policy type> --policy.learner.<field>=...
    # Default (None here, filled in at init): rh_diffusion with its defaults.
    learner: LearnerConfig = None  # type: ignore[assignment]  (draccus needs the bare choice type)
    # The learner's, mirrored by sync_learner (the learner's processors normalize): LeRobot reads the wrapper's when
    # it fine-tunes a checkpoint (`lerobot-train --policy.path=...`, DAgger's warm start) and installs it as the
    # normalizer's norm_map, so an empty mapping here would switch normalization off in those rounds.
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=dict)
    # Push to the Hub at the end of lerobot-train (needs --policy.repo_id); off by default for local rounds.
    push_to_hub: bool = False

    def __post_init__(self):
        super().__post_init__()
        if self.learner is None:
            self.learner = default_learner()
        if isinstance(self.learner, DaggerConfig):
            raise ValueError(
                "`policy.learner.type` cannot be dagger itself; pick the policy DAgger should train."
            )
        if not isinstance(self.learner, PreTrainedConfig):
            raise ValueError(
                f"`learner` must be a registered policy config, got {type(self.learner).__name__}; "
                "pass --policy.learner.type=<type>."
            )
        self.sync_learner()

    def sync_learner(self) -> None:
        """Copy the wrapper's features and device into the learner where the learner has none of its own.

        LeRobot's ``make_policy`` sets ``input_features`` / ``output_features`` on the config it is given (the
        wrapper); the learner must see the same ones before its model or processors are built.
        """
        if self.input_features:
            self.learner.input_features = dict(self.input_features)
        elif self.learner.input_features:
            self.input_features = dict(self.learner.input_features)
        if self.output_features:
            self.learner.output_features = dict(self.output_features)
        elif self.learner.output_features:
            self.output_features = dict(self.learner.output_features)
        self.n_obs_steps = getattr(self.learner, "n_obs_steps", self.n_obs_steps)  # mirrored, for readers
        self.normalization_mapping = dict(self.learner.normalization_mapping)  # mirrored, see the field
        if self.device is not None:
            self.learner.device = self.device
        self.learner.use_amp = self.use_amp

    @property
    def learner_type(self) -> str:
        """The registered type of the wrapped learner, e.g. ``rh_diffusion``."""
        return self.learner.type

    @property
    def observation_delta_indices(self) -> list | None:
        return self.learner.observation_delta_indices

    @property
    def action_delta_indices(self) -> list | None:
        return self.learner.action_delta_indices

    @property
    def reward_delta_indices(self) -> list | None:
        return self.learner.reward_delta_indices

    def get_optimizer_preset(self):
        return self.learner.get_optimizer_preset()

    def get_scheduler_preset(self):
        return self.learner.get_scheduler_preset()

    def validate_features(self) -> None:
        self.sync_learner()
        self.learner.validate_features()
