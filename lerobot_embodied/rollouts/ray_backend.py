"""``backend=ray``: seeded episodes on Ray actors, each a :class:`~.episodes.RolloutWorker` that keeps its env and
loads each policy once.

    pool = RayRollouts(env_cfg, workers=2)              # local ray.init(num_cpus=2), or address="HOST:PORT"
    pool.prepare([policy_path])                         # ship the checkpoint, load it on every worker
    for task, record in pool.map(tasks): ...            # in completion order; the driver writes the records
    pool.close()

Scheduling: each actor holds one task at a time and gets the next when it returns, so a slow episode never holds
others back and the results arrive in completion order (callers that need an order, such as the sequential test
of ``lerobot compare``, decide on the completed prefix of theirs).

Faults are Ray's own: actors are created with ``max_restarts`` and ``max_task_retries``, so when a worker process
dies mid-episode Ray starts a fresh process for that actor (it loads the policy again from the shipped copy) and
runs the interrupted episode there from its seed; the episode's record is the same as an uninterrupted run's.
The driver keeps one record per task key and yields each key once. Exceptions raised by an episode itself (a bad
observation, an expert error) are not retried: they reach the caller.

Checkpoints: a ``pretrained_model`` folder that exists on the driver is read into Ray's object store and shipped
(workers on other machines need not see the driver's disk); anything else is taken as a Hub-style id resolved by
each worker from its own cache (``$HF_HOME``).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from pathlib import Path

import ray

from .episodes import EpisodeTask, RolloutWorker, check_unique

#: Restarts of one actor (and retries of the task it was running) before its death is the caller's error.
MAX_RESTARTS = 3
#: Niceness of a local Ray's workers (Ray's default is 15; a cluster keeps its own: RAY_worker_niceness=0 ray start).
WORKER_NICENESS = 0
#: Environment variables every worker gets on a cluster (a local cluster inherits the driver's environment).
WORKER_ENV = ("HF_HUB_OFFLINE", "MUJOCO_GL", "OMP_NUM_THREADS", "WANDB_MODE", "TOKENIZERS_PARALLELISM")


class RayWorkerError(RuntimeError):
    """A Ray worker could not start or died more often than it may restart; the message names the cause."""


class _Actor:
    """The Ray actor around :class:`RolloutWorker` (its methods return plain values)."""

    def __init__(self, env_cfg, device: str | None) -> None:
        self.worker = RolloutWorker(env_cfg, device=device, threads=1)

    def pid(self) -> int:
        """This worker's process id (a restart gives a new one)."""
        return os.getpid()

    def load(self, spec: str, shipped: list) -> int:
        """Load policy ``spec`` and build the env now (``shipped``: ``[ObjectRef of {file: bytes}]`` or ``[]``);
        returns the pid."""
        self.worker.policy(spec, ray.get(shipped[0]) if shipped else None)
        self.worker.env  # noqa: B018 - built on first use
        return os.getpid()

    def run(self, task: EpisodeTask, shipped: list) -> tuple[dict, int]:
        """``(record, pid)`` of ``task``; ``shipped`` as in :meth:`load`, fetched only when the policy is not loaded
        yet (after a restart)."""
        files = None
        if task.policy is not None and not self.worker.has_policy(task.policy) and shipped:
            files = ray.get(shipped[0])
        return self.worker.run(task, files), os.getpid()


class RayRollouts:
    """A pool of ``workers`` Ray actors running :class:`EpisodeTask` s.

    Args:
        env_cfg: the ``EnvConfig`` of every episode (pickled to the workers).
        workers: number of actors (one CPU each).
        address: an existing cluster's address (``ray start --head`` prints it; ``auto`` finds a local one); None
            starts a local Ray with ``num_cpus=workers`` for the pool's lifetime.
        device: torch device of the policies on the workers (``None``: each checkpoint's own).
        max_restarts: restarts per actor (and retries of its interrupted episode) before the pool gives up.

    Raises:
        RayWorkerError: a worker failed to start (the cause, e.g. an import error on the cluster, is named).
    """

    def __init__(
        self,
        env_cfg,
        *,
        workers: int,
        address: str | None = None,
        device: str | None = None,
        max_restarts: int = MAX_RESTARTS,
    ) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1 (Ray actors, one CPU each); got {workers}.")
        from lerobot_embodied.runenv import apply_run_env

        apply_run_env()  # a local cluster's workers inherit this environment
        self.workers = workers
        self._owns_ray = not ray.is_initialized()
        if self._owns_ray:
            ray.init(
                address=address,
                num_cpus=workers if address is None else None,
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
                # Ray nices its workers to 15 by default; these workers do the job's work (what the serial backend
                # does at the driver's priority), and niced they get almost no CPU on a host that is busy.
                _system_config={"worker_niceness": WORKER_NICENESS} if address is None else None,
            )
        options: dict = {"num_cpus": 1, "max_restarts": max_restarts, "max_task_retries": max_restarts}
        if address is not None:  # a cluster's nodes have their own environment: give them the suite's
            options["runtime_env"] = {"env_vars": {k: os.environ[k] for k in WORKER_ENV if k in os.environ}}
        remote = ray.remote(_Actor)
        self._actors = [remote.options(**options).remote(env_cfg, device) for _ in range(workers)]
        self._shipped: dict[str, list] = {}
        #: pid of the process that produced each key's record (after a restart: the new process).
        self.ran_by: dict[str, int] = {}
        #: keys whose episode was interrupted by a worker's death and rerun on the restarted worker.
        self.retried: list[str] = []
        try:
            self._pids = self._get([a.pid.remote() for a in self._actors])
        except BaseException:
            self.close()
            raise

    def _get(self, refs):
        try:
            return ray.get(refs)
        except ray.exceptions.RayActorError as e:
            raise RayWorkerError(
                f"a Ray worker died or could not start ({' '.join(str(e).split())[:400]}); check that the suite is "
                "installed on every node and that the policy loads (rerun with backend=serial to see its error)."
            ) from e

    def worker_pids(self) -> list[int]:
        """The actors' current process ids (one per worker)."""
        self._pids = self._get([a.pid.remote() for a in self._actors])
        return list(self._pids)

    def prepare(self, specs: Iterable[str]) -> None:
        """Ship the policies ``specs`` (local folders as bytes, ids as they are) and load them (and the env) on every
        worker, so a bad checkpoint fails before any episode runs."""
        for spec in specs:
            if spec in self._shipped:
                continue
            folder = Path(spec)
            if folder.is_dir():
                files = {f.name: f.read_bytes() for f in sorted(folder.iterdir()) if f.is_file()}
                self._shipped[spec] = [ray.put(files)]
            else:
                self._shipped[spec] = []
            self._pids = self._get([a.load.remote(spec, self._shipped[spec]) for a in self._actors])

    def map(self, tasks: Iterable[EpisodeTask]) -> Iterator[tuple[EpisodeTask, dict]]:
        """``(task, record)`` for each task, in completion order, each key once.

        A generator: closing it (``break``) submits nothing more; episodes already running finish on their
        workers and are dropped. Policies not :meth:`prepare` d are prepared first.
        """
        tasks = list(tasks)
        check_unique(tasks)
        self.prepare(sorted({t.policy for t in tasks if t.policy is not None}))
        queue = list(reversed(tasks))
        inflight: dict = {}  # ObjectRef -> (task, actor index, pid it was sent to)
        done: set[str] = set()

        def submit(i: int) -> None:
            if queue:
                task = queue.pop()
                ref = self._actors[i].run.remote(task, self._shipped.get(task.policy, []))
                inflight[ref] = (task, i, self._pids[i])

        for i in range(len(self._actors)):
            submit(i)
        while inflight:
            [ref], _ = ray.wait(list(inflight), num_returns=1)
            task, i, sent_to = inflight.pop(ref)
            record, pid = self._get(ref)
            self._pids[i] = pid
            if pid != sent_to:
                self.retried.append(task.key)
            submit(i)
            if task.key in done:  # never twice, whatever the retries did
                continue
            done.add(task.key)
            self.ran_by[task.key] = pid
            yield task, record

    def close(self) -> None:
        """Stop the actors (and the local Ray this pool started)."""
        for a in getattr(self, "_actors", []):
            ray.kill(a, no_restart=True)
        self._actors = []
        if self._owns_ray and ray.is_initialized():
            ray.shutdown()

    def __enter__(self) -> RayRollouts:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
