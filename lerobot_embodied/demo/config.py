"""The options of ``lerobot demo`` (:class:`DemoConfig`) and their checks."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot_embodied.args import CliError, given_keys, parse_config

#: The embedded default task every step runs on.
DEFAULT_TASK = "FetchPush-v4"

#: Settings of ``tiny=true`` (explicit options override them).
TINY = {
    "demos": 2,
    "rounds": 1,
    "episodes_per_round": 2,
    "steps_per_round": 20,
    "trials": 4,
    "eval_episodes": 4,
    "dagger_eval_episodes": 2,
}


@dataclass(kw_only=True)
class DemoConfig:
    """Options of ``lerobot demo`` (``key=value``)."""

    # Output folder (must be empty or absent unless overwrite=true).
    out: str = "demo_out"
    # Seed of every step: demos, training, DAgger, comparison order.
    seed: int = 0
    # Shrink every setting to a smoke test (explicit options win).
    tiny: bool = False
    # Delete an existing, non-empty `out` first (only one an earlier `lerobot demo` wrote: it carries a marker).
    overwrite: bool = False
    # The Fetch task.
    task: str = DEFAULT_TASK
    # DAgger's round-0 expert demonstrations.
    demos: int = 10
    # DAgger mixture rounds after round 0.
    rounds: int = 2
    # Episodes rolled out (and expert-labelled) per DAgger round.
    episodes_per_round: int = 15
    # Training steps per DAgger round (BC trains (rounds + 1) * this from scratch).
    steps_per_round: int = 700
    # Paired comparison blocks (each: one episode per policy on the same seed).
    trials: int = 80
    # Episodes of the fresh-process evaluation of the pushed policy.
    eval_episodes: int = 50
    # Episodes of DAgger's per-round evaluation (the learning curve).
    dagger_eval_episodes: int = 20
    # Where the better policy goes in the local Hub cache ($HF_HOME/hub).
    hub_id: str = "demo/fetch_push_rh_diffusion"
    # Training batch size (both arms).
    batch_size: int = 64

    @property
    def bc_episodes(self) -> int:
        """BC's demonstrations: as many episodes as DAgger's aggregate holds (equal expert labels)."""
        return self.demos + self.rounds * self.episodes_per_round

    @property
    def bc_steps(self) -> int:
        """BC's training steps: DAgger's total over its rounds."""
        return (self.rounds + 1) * self.steps_per_round


def parse_demo_args(tokens: list[str]) -> DemoConfig:
    """``key=value`` tokens -> :class:`DemoConfig`; raises :class:`CliError` naming the bad token and the fix.

    ``tiny=true`` starts from :data:`TINY`'s settings; options given explicitly override them.
    """
    cfg = parse_config(DemoConfig, tokens, command="demo")
    if cfg.tiny:
        explicit = {key: getattr(cfg, key) for key in given_keys(tokens)}
        cfg = DemoConfig(**{**TINY, **explicit})
    _validate(cfg)
    return cfg


def _validate(cfg: DemoConfig) -> None:
    from lerobot_embodied.hub import validate_repo_id

    minimum = {
        "demos": 1,
        "rounds": 1,
        "episodes_per_round": 1,
        "steps_per_round": 1,
        "trials": 1,
        "eval_episodes": 1,
        "dagger_eval_episodes": 1,
        "batch_size": 1,
        "seed": 0,
    }
    for name, low in minimum.items():
        if getattr(cfg, name) < low:
            raise CliError(f"{name} must be >= {low}, got {getattr(cfg, name)}.")
    validate_repo_id(cfg.hub_id)  # HubError (a CliError) names the bad id and an example
    # The fetch config's own check names the valid tasks; importing just the env package keeps this process light
    # (register_plugins would import every policy plugin, transformers included).
    from lerobot_env_embodied import FetchEnv

    try:
        FetchEnv(task=cfg.task)
    except ValueError as e:
        raise CliError(f"task={cfg.task!r}: {e}") from None
