"""The front door's rollout-backend keys, ``backend=serial|ray workers=N ray_address=HOST:PORT``, one parser for
``lerobot eval``, ``lerobot compare`` and ``lerobot dagger``.

:func:`split_backend_args` takes the keys out of a command's tokens (the command's own parser never sees them) and
:func:`open_backend` builds the backend they name: :class:`~.episodes.SerialRollouts` in this process, or
:class:`~.ray_backend.RayRollouts` (a local ``ray.init(num_cpus=workers)``, or the cluster at ``ray_address``).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot_embodied.args import CliError

BACKENDS = ("serial", "ray")
RAY_EXTRA_HINT = "install the extra: pip install 'lerobot_embodied[ray]' (in a checkout: uv sync --all-packages --extra ray)"


class BackendError(CliError):
    """A ``backend=`` / ``workers=`` / ``ray_address=`` value the rollouts cannot use; the message says the fix."""


@dataclass(frozen=True)
class BackendOptions:
    """Parsed backend keys.

    Attributes:
        kind: ``serial`` or ``ray``; ``None`` when ``backend=`` was not given (the command's default path).
        workers: Ray actors (one CPU each); 1 for serial.
        address: an existing Ray cluster (``ray_address=``); None starts a local one.
    """

    kind: str | None = None
    workers: int = 1
    address: str | None = None

    @property
    def is_ray(self) -> bool:
        """Whether episodes run on Ray."""
        return self.kind == "ray"


def split_backend_args(tokens: list[str]) -> tuple[list[str], BackendOptions]:
    """Take ``backend=``, ``workers=`` and ``ray_address=`` (``key=value`` or ``--key=value``) out of ``tokens``.

    Returns:
        (the other tokens in order, the :class:`BackendOptions`).

    Raises:
        BackendError: an unknown backend, a workers value that is not a positive integer, ``workers=`` /
            ``ray_address=`` without ``backend=ray``, or ``backend=ray`` without Ray installed.
    """
    from lerobot_embodied.args import split_own

    own, rest = split_own(BackendKeys, tokens, command="eval")
    kind, workers, address = own.backend, own.workers, own.ray_address
    if kind is not None and kind not in BACKENDS:
        raise BackendError(f"backend must be serial or ray; got {kind!r}. E.g. backend=ray workers=2.")
    if workers < 1:
        raise BackendError(
            f"workers must be a positive integer (Ray workers); got {workers}. E.g. workers=2."
        )
    given = {k.lstrip("-").split("=", 1)[0] for k in tokens if "=" in k}
    for key in ("workers", "ray_address"):
        if key in given and kind != "ray":
            raise BackendError(
                f"{key}={getattr(own, key)} needs backend=ray (add backend=ray, or drop {key}=)."
            )
    if "ray_address" in given and not address:
        raise BackendError(
            "ray_address= needs a value: the HOST:PORT that `ray start --head` printed, or auto."
        )
    if kind == "ray":
        require_ray()  # asked for without the extra: one line naming it, before anything loads
    return rest, BackendOptions(kind=kind, workers=workers, address=address)


@dataclass
class BackendKeys:
    """The rollouts' keys of ``lerobot eval`` / ``compare`` / ``dagger``, as the one parser reads them."""

    # serial or ray; unset: the command's default path (lerobot-eval, the in-process loops).
    backend: str | None = None
    # Ray workers (one CPU each).
    workers: int = 1
    # An existing Ray cluster's HOST:PORT (`ray start --head` prints it) or auto; unset: a local Ray.
    ray_address: str | None = None


def require_ray() -> None:
    """Raise :class:`BackendError` (one line naming the ``ray`` extra) when Ray is not installed."""
    try:
        import ray  # noqa: F401
    except ImportError as e:
        raise BackendError(
            f"backend=ray needs Ray, which is not installed ({e}): {RAY_EXTRA_HINT}."
        ) from None


def open_backend(opts: BackendOptions, env_cfg, *, device: str | None = None):
    """The backend ``opts`` names for episodes on ``env_cfg``: ``SerialRollouts`` or ``RayRollouts``."""
    if opts.is_ray:
        require_ray()
        from .ray_backend import RayRollouts

        return RayRollouts(env_cfg, workers=opts.workers, address=opts.address, device=device)
    from .episodes import SerialRollouts

    return SerialRollouts(env_cfg, device=device)
