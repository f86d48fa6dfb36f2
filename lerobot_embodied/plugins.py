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


#: LeRobot's discovery (``register_third_party_plugins``) imports every distribution named with one of these.
PLUGIN_PREFIXES = ("lerobot_policy_", "lerobot_env_")
_REGISTRIES = {"PreTrainedConfig": "policy", "EnvConfig": "env"}


def declared_types() -> list[RegisteredType]:
    """The policy and env types installed plugins register, read from their source without importing them.

    LeRobot's discovery imports each ``lerobot_policy_*`` / ``lerobot_env_*`` distribution, whose config classes
    register with ``@PreTrainedConfig.register_subclass("name")`` / ``@EnvConfig.register_subclass("name")``;
    importing one imports LeRobot's whole policy stack (torchvision, diffusers, transformers: 10+ s of CPU). This
    finds the same decorators in the packages' files with ``ast``, so ``lerobot info`` answers in well under a
    second; a test checks it lists exactly what the registries hold after the imports.
    """
    import ast
    import importlib.util
    from pathlib import Path

    out: list[RegisteredType] = []
    seen: set[str] = set()
    for dist in importlib.metadata.distributions():
        name = dist.metadata.get("Name")
        if not name or not name.startswith(PLUGIN_PREFIXES) or name in seen:
            continue
        seen.add(name)
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            continue
        for base in spec.submodule_search_locations:
            for path in sorted(Path(base).rglob("*.py")):
                try:
                    tree = ast.parse(path.read_text(encoding="utf-8"))
                except (
                    OSError,
                    SyntaxError,
                    UnicodeDecodeError,
                ):  # not ours to judge; the import path reports it
                    continue
                module = ".".join([name, *path.relative_to(base).with_suffix("").parts]).removesuffix(
                    ".__init__"
                )
                for node in ast.walk(tree):
                    if not isinstance(node, ast.ClassDef):
                        continue
                    for dec in node.decorator_list:
                        if (isinstance(dec, ast.Call) and isinstance(dec.func, ast.Attribute)
                                and dec.func.attr == "register_subclass" and isinstance(dec.func.value, ast.Name)
                                and dec.func.value.id in _REGISTRIES and dec.args
                                and isinstance(dec.args[0], ast.Constant)):  # fmt: skip
                            out.append(RegisteredType(_REGISTRIES[dec.func.value.id], str(dec.args[0].value),
                                                      module, name, dist.version))  # fmt: skip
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
