"""One seeded episode as a unit of work, the worker that runs such units, and the serial backend.

An :class:`EpisodeTask` names everything an episode depends on: its key (unique in a run: ``episodes.jsonl`` is
keyed by it), its reset seed and the policy that acts. A :class:`RolloutWorker` keeps an env and the policies it
loaded (each once) and turns a task into a record by the task's runner, :func:`eval_task` unless the task names
another (DAgger's beta-mixed episodes). Both backends call :meth:`RolloutWorker.run`, so an episode's record does
not depend on which backend, worker or order ran it: the env is reset with the task's seed, and LeRobot's
``set_seed(seed)`` runs before the episode so a stochastic policy's sampling restarts from the seed too
(rh_diffusion and mlp draw their per-episode generator seed from torch's RNG at ``reset()``).

Only torch / lerobot inside functions: importing this module is cheap.
"""

from __future__ import annotations

import hashlib
import importlib
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The runner of plain evaluation episodes (``module:function``, called as ``function(worker, task)``).
EVAL_RUNNER = "lerobot_embodied.rollouts.episodes:eval_task"


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run.

    Attributes:
        key: unique within a run (``"1003"``, ``"block=3/arm=a"``); the driver keeps one record per key.
        seed: the env's reset seed (and LeRobot's ``set_seed`` before the episode).
        policy: the acting policy: a ``pretrained_model`` folder or a Hub-style cache id (``None``: no policy,
            e.g. DAgger's pure-expert demonstrations).
        runner: ``module:function`` turning ``(worker, task)`` into a record of plain values (default
            :func:`eval_task`, whose records are JSON; DAgger's carry the episode's frames).
        options: what else the runner needs (plain values; DAgger's beta, round, provenance).
    """

    key: str
    seed: int
    policy: str | None
    runner: str = EVAL_RUNNER
    options: dict = field(default_factory=dict)


def _records(data: dict) -> list[dict]:
    """Per-env records of a LeRobot ``rollout`` result (B, T) tensors: each env's steps up to its first done."""
    import torch
    from lerobot.utils.constants import ACTION

    out = []
    for b in range(data["done"].shape[0]):
        done = data["done"][b].to(torch.int64)  # (T,)
        n = done.numel()
        end = int(torch.argmax(done).item()) if bool(done.any()) else n - 1
        mask = torch.arange(n) <= end
        actions = data[ACTION][b, : end + 1].to(torch.float32).contiguous().numpy()  # (T, A)
        out.append(
            {
                "success": bool((data["success"][b] & mask).any().item()),
                "return": float((data["reward"][b] * mask).sum().item()),
                "length": end + 1,
                "actions_sha1": hashlib.sha1(actions.tobytes()).hexdigest(),
            }
        )
    return out


def run_episode(env, bundle, seed: int) -> dict:
    """One episode with LeRobot's own ``rollout`` (``lerobot-eval``'s loop) from reset seed ``seed``.

    Args:
        env: a one-env gymnasium vector env (``make_env(..., n_envs=1)``).
        bundle: a :class:`lerobot_embodied.loading.LoadedPolicy` (policy and its four processors).
        seed: the reset seed; ``set_seed(seed)`` runs first, so the policy's own sampling is seeded by it too.

    Returns:
        ``{"success", "return", "length", "actions_sha1"}``: success at any step, summed reward, steps until the
        episode ended, and the SHA-1 of the executed (T, A) float32 actions (equal digests: the same actions;
        Fetch's sparse rewards alone cannot tell two rollouts apart).
    """
    import torch
    from lerobot.scripts.lerobot_eval import rollout
    from lerobot.utils.random_utils import set_seed

    set_seed(seed)
    with torch.no_grad():
        data = rollout(
            env=env,
            policy=bundle["policy"],
            env_preprocessor=bundle["env_pre"],
            env_postprocessor=bundle["env_post"],
            preprocessor=bundle["pre"],
            postprocessor=bundle["post"],
            seeds=[seed],
        )
    return _records(data)[0]


def _row_seeded(policy):
    """The part of ``policy`` that seeds batch rows: the policy itself, or the learner of the suite's ``dagger``
    wrapper (whose ``reset()`` and ``select_action`` delegate to it); None when neither can."""
    learner = getattr(policy, "learner", None) if getattr(policy, "name", None) == "dagger" else None
    for part in (policy, learner):
        seeds_rows = getattr(part, "supports_row_seeds", False) and callable(
            getattr(part, "episode_seed", None)
        )
        if seeds_rows and not getattr(getattr(part, "config", None), "image_features", None):
            return part
    return None


def supports_batched_episodes(policy) -> bool:
    """Whether :func:`run_episodes` reproduces ``policy``'s batch-1 episodes exactly: a policy that seeds each batch
    row on its own and computes rows independently of the batch size (``supports_row_seeds``, ``episode_seed()``,
    ``reset(seed=[...])``: rh_diffusion on state observations). Others (LeRobot's policies, mlp: a BLAS product of
    1-3 rows rounds differently from the same row in a larger batch) run one episode at a time. The suite's
    ``dagger`` wrapper counts as its learner."""
    return _row_seeded(policy) is not None


def _with_row_seeds(policy, row_seeds: list[int]):
    """``policy`` behind an ``nn.Module`` whose ``reset()`` (LeRobot's rollout calls it with no argument) seeds every
    batch row with its own episode seed (on :func:`_row_seeded`'s part of it)."""
    from torch import nn

    seeded = _row_seeded(policy)

    class RowSeeded(nn.Module):
        def __init__(self):
            super().__init__()
            self.inner = policy

        def reset(self):
            self.inner.reset()  # whatever else the policy clears (a wrapper's own state)
            seeded.reset(seed=list(row_seeds))

        def select_action(self, batch, **kwargs):
            return self.inner.select_action(batch, **kwargs)

    return RowSeeded()


def run_episodes(env, bundle, seeds: list[int]) -> list[dict]:
    """``len(seeds)`` episodes at once, one per sub-env of ``env``, each record equal to :func:`run_episode`'s.

    LeRobot's own ``rollout`` steps all sub-envs together and calls the policy once per step on the (B, ...) batch.
    Row b is exactly the serial episode of ``seeds[b]``: the env resets sub-env b with ``seeds[b]``, and the policy's
    sampling for row b starts from what ``set_seed(seeds[b])`` + ``reset()`` gives a serial episode (the policy
    must pass :func:`supports_batched_episodes`; its rows are computed independently of each other).

    Args:
        env: a synchronous vector env with ``len(seeds)`` sub-envs (:func:`make_rollout_env` ``n_envs``).
        bundle: a :class:`lerobot_embodied.loading.LoadedPolicy`.
        seeds: (B,) reset seeds.

    Returns:
        (B,) records ``{"success", "return", "length", "actions_sha1"}``, in the order of ``seeds``.
    """
    import torch
    from lerobot.scripts.lerobot_eval import rollout
    from lerobot.utils.random_utils import set_seed

    if env.num_envs != len(seeds):
        raise ValueError(
            f"{len(seeds)} seeds for a vector env of {env.num_envs} sub-envs: give one per sub-env."
        )
    policy = bundle["policy"]
    if not supports_batched_episodes(policy):
        raise ValueError(
            f"{type(policy).__name__} cannot run batched episodes equal to its serial ones (no per-row seeding): "
            "run it one episode at a time (batch_size=1)."
        )
    row_seeds = []
    for seed in seeds:  # what set_seed(seed) then reset() draws in a serial episode
        set_seed(seed)
        row_seeds.append(_row_seeded(policy).episode_seed())
    with torch.no_grad():
        data = rollout(
            env=env,
            policy=_with_row_seeds(policy, row_seeds),
            env_preprocessor=bundle["env_pre"],
            env_postprocessor=bundle["env_post"],
            preprocessor=bundle["pre"],
            postprocessor=bundle["post"],
            seeds=list(seeds),
        )
    return _records(data)


def make_rollout_env(env_cfg, n_envs: int = 1):
    """A synchronous vector env of ``n_envs`` sub-envs of ``env_cfg`` (the first task group's), as ``lerobot compare``
    builds it."""
    from lerobot.envs.factory import make_env

    envs = make_env(env_cfg, n_envs=n_envs, use_async_envs=False)
    groups = [e for d in envs.values() for e in d.values()]
    for extra in groups[1:]:
        extra.close()
    return groups[0]


def materialize(files: dict[str, bytes]) -> str:
    """Write a shipped checkpoint (``{file name: bytes}``) into a fresh temporary folder; return its path."""
    out = Path(tempfile.mkdtemp(prefix="lerobot_embodied_policy_")) / "pretrained_model"
    out.mkdir()
    for name, blob in files.items():
        if Path(name).name != name:
            raise ValueError(f"a shipped checkpoint file must be a plain name, got {name!r}.")
        (out / name).write_bytes(blob)
    return str(out)


class RolloutWorker:
    """An env and the policies loaded on it: what one worker (this process, or a Ray actor) keeps between episodes.

    Args:
        env_cfg: the LeRobot ``EnvConfig`` every episode runs on (the env is built on first use and kept).
        device: torch device of the policies (``None``: each checkpoint's own).
        threads: torch intra-op threads of this worker (None: leave torch's setting).
    """

    def __init__(self, env_cfg, *, device: str | None = None, threads: int | None = 1) -> None:
        from lerobot_embodied.plugins import register_plugins

        register_plugins()  # the suite's policy / env types, for from_pretrained and make_env
        if threads is not None:
            import torch

            torch.set_num_threads(threads)
        self.env_cfg = env_cfg
        self.device = device
        self._env = None
        self._policies: dict[str, Any] = {}
        self._gym_envs: list | None = None

    @property
    def env(self):
        """The worker's one-env vector env (built once)."""
        if self._env is None:
            self._env = make_rollout_env(self.env_cfg)
        return self._env

    def gym_envs(self, n: int = 1) -> list:
        """``n`` plain gym envs of the worker's config (built once; DAgger's mixture rollouts step these)."""
        from lerobot_env_embodied.single_env import make_single_env

        if self._gym_envs is None:
            self._gym_envs = []
        while len(self._gym_envs) < n:
            self._gym_envs.append(make_single_env(self.env_cfg))
        return self._gym_envs[:n]

    def policy(self, spec: str, files: dict[str, bytes] | None = None):
        """The loaded policy ``spec`` (loaded on first use, then kept); ``files``: its checkpoint shipped as bytes
        (a worker that cannot see the driver's folder loads that copy)."""
        if spec not in self._policies:
            from lerobot_embodied.loading import load_policy

            if files is None:
                self._policies[spec] = load_policy(spec, self.env_cfg, device=self.device)
            else:
                path = materialize(files)
                try:  # the policy and its processors hold everything once built: the copy can go
                    self._policies[spec] = load_policy(path, self.env_cfg, device=self.device)
                finally:
                    shutil.rmtree(Path(path).parent, ignore_errors=True)
        return self._policies[spec]

    def has_policy(self, spec: str) -> bool:
        """Whether policy ``spec`` is loaded on this worker already."""
        return spec in self._policies

    def run(self, task: EpisodeTask, files: dict[str, bytes] | None = None) -> dict:
        """The record of ``task`` (its runner's output); ``files``: the acting policy's shipped checkpoint."""
        module, func = task.runner.split(":")
        fn = getattr(importlib.import_module(module), func)
        if task.policy is not None:
            self.policy(task.policy, files)
        return fn(self, task)

    def close(self) -> None:
        """Close the envs."""
        if self._env is not None:
            self._env.close()
            self._env = None
        for e in self._gym_envs or []:
            e.close()
        self._gym_envs = None


def eval_task(worker: RolloutWorker, task: EpisodeTask) -> dict:
    """The evaluation episode of ``task``: :func:`run_episode` of its policy from its seed."""
    return run_episode(worker.env, worker.policy(task.policy), task.seed)


def check_unique(tasks: list[EpisodeTask]) -> None:
    """Refuse tasks whose keys repeat (a key is a record's identity in ``episodes.jsonl``)."""
    seen: set[str] = set()
    for t in tasks:
        if t.key in seen:
            raise ValueError(
                f"episode key {t.key!r} appears twice: every episode of a run needs its own key."
            )
        seen.add(t.key)


class SerialRollouts:
    """``backend=serial``: one :class:`RolloutWorker` in this process, episodes in the order given.

    Args:
        env_cfg: the ``EnvConfig`` of every episode.
        device: torch device of the policies (``None``: each checkpoint's own).
    """

    workers = 1

    def __init__(self, env_cfg, *, device: str | None = None) -> None:
        self.worker = RolloutWorker(env_cfg, device=device, threads=None)

    def prepare(self, specs: Iterable[str]) -> None:
        """Load the policies ``specs`` and build the env now, so a bad checkpoint fails before any episode runs
        (and the episodes' time is theirs alone)."""
        for spec in specs:
            self.worker.policy(spec)
        self.worker.env  # noqa: B018 - built on first use

    def map(self, tasks: Iterable[EpisodeTask]) -> Iterator[tuple[EpisodeTask, dict]]:
        """``(task, record)`` for each task, in order (a generator: closing it stops before the next episode)."""
        tasks = list(tasks)
        check_unique(tasks)
        for task in tasks:
            yield task, self.worker.run(task)

    def close(self) -> None:
        """Close the worker's envs."""
        self.worker.close()

    def __enter__(self) -> SerialRollouts:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
