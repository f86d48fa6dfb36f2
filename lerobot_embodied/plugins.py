"""Plugin discovery and type validation, through LeRobot's own registries."""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass

from lerobot_embodied.args import CliError


@dataclass(frozen=True)
class RegisteredType:
    """One registered LeRobot choice: a policy or env type and where it comes from."""

    kind: str  # "policy" or "env"
    name: str  # the type, e.g. "rh_diffusion"
    module: str  # the module that defines its config class
    distribution: str  # the installed distribution providing it ("lerobot" for built-ins)
    version: str


def register_plugins() -> None:
    """Import every installed LeRobot plugin distribution, exactly as lerobot-train does."""
    import lerobot.envs.configs  # registers the built-in env types
    import lerobot.policies  # noqa: F401  (registers the built-in policy types)
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()


def _distribution_of(module: str) -> tuple[str, str]:
    top = module.split(".", 1)[0]
    dists = importlib.metadata.packages_distributions().get(top, [])
    name = dists[0] if dists else top
    try:
        version = importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    return name, version


def registered_types(include_builtin: bool = False) -> list[RegisteredType]:
    """Every registered policy and env type (plugins only unless ``include_builtin``), sorted by kind and name."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.configs import EnvConfig

    register_plugins()
    out: list[RegisteredType] = []
    for kind, registry in (("policy", PreTrainedConfig), ("env", EnvConfig)):
        for name, cls in registry.get_known_choices().items():
            dist, version = _distribution_of(cls.__module__)
            if dist == "lerobot" and not include_builtin:
                continue
            out.append(RegisteredType(kind, name, cls.__module__, dist, version))
    return sorted(out, key=lambda t: (t.kind, t.name))


def known_types(kind: str) -> list[str]:
    """Names of every registered type of ``kind`` ("policy" or "env"), built-ins included."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.configs import EnvConfig

    registry = {"policy": PreTrainedConfig, "env": EnvConfig}[kind]
    return sorted(registry.get_known_choices())


def validate_choice(kind: str, name: str) -> None:
    """Raise CliError naming the available types when ``name`` is not a registered ``kind`` type."""
    available = known_types(kind)
    if name not in available:
        raise CliError(
            f"Unknown {kind} type {name!r}. Available {kind} types: {', '.join(available)}. "
            f"(Plugin types need their distribution installed; `lerobot info` lists them.)"
        )


def validate_env_task(env_type: str, task: str) -> None:
    """Raise CliError naming the valid tasks when the env config rejects ``task``.

    Builds the env config with only ``task`` set, so its own ``__post_init__`` check decides.
    """
    from lerobot.envs.configs import EnvConfig

    cls = EnvConfig.get_choice_class(env_type)
    try:
        cls(task=task)
    except ValueError as e:
        raise CliError(f"env {env_type!r}: {e}") from e
