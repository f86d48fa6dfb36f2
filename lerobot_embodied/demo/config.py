"""The options of ``lerobot demo`` (:class:`DemoConfig`) and their checks."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot_embodied import seeds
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
    # Seed of every step: demos, training, DAgger, comparison order; every step's env seeds come from this training
    # seed's disjoint ranges (lerobot_embodied.seeds: demos, DAgger rounds, evaluation, comparison, reload).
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

    @property
    def demo_seed(self) -> int:
        """The first seed of BC's demonstrations (``record-demos seed=``): the ``demos`` range of training seed
        ``seed``, where DAgger's round 0 records too (both arms start from the same expert episodes)."""
        return seeds.DEMOS.first(self.seed)

    @property
    def compare_seed(self) -> int:
        """The first env seed of the paired comparison (``compare seed=``): the ``comparison`` range."""
        return seeds.COMPARISON.first(self.seed)

    @property
    def reload_seed(self) -> int:
        """The first seed of the fresh-process evaluation of the pushed policy: the ``reload`` range."""
        return seeds.RELOAD.first(self.seed)

    def seed_ranges(self) -> dict[str, range]:
        """Every env-seed range the demo's steps use, by name (:mod:`lerobot_embodied.seeds`)."""
        dagger = seeds.dagger_ranges(self.seed, demos=self.demos, rounds=self.rounds,
                                     per_round=self.episodes_per_round, eval_episodes=self.dagger_eval_episodes)  # fmt: skip
        # BC's demos include DAgger's round-0 demos by design (the same expert episodes): one range for both.
        dagger.pop(next(k for k in dagger if k.startswith(seeds.DEMOS.name)))
        return {
            "demos (BC's, DAgger's round 0 their first ones)": seeds.DEMOS.seeds(self.seed, self.bc_episodes),
            **dagger,
            "compare": seeds.COMPARISON.seeds(self.seed, self.trials),
            "reload evaluation": seeds.RELOAD.seeds(self.seed, self.eval_episodes),
        }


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
    try:  # every step's env seeds in their own range, none shared between steps
        seeds.check_disjoint(cfg.seed_ranges())
    except seeds.SeedRangeError as e:
        raise CliError(f"seed={cfg.seed}: {e}") from None
    validate_repo_id(cfg.hub_id)  # HubError (a CliError) names the bad id and an example
    # The fetch config's own check names the valid tasks; importing just the env package keeps this process light
    # (register_plugins would import every policy plugin, transformers included).
    from lerobot_env_embodied import FetchEnv

    try:
        FetchEnv(task=cfg.task)
    except ValueError as e:
        raise CliError(f"task={cfg.task!r}: {e}") from None
