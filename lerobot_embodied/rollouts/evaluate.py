"""``lerobot eval backend=serial|ray [workers=N] [ray_address=...]``: evaluation as seeded, independent episodes.

Without ``backend=`` ``lerobot eval`` is LeRobot's ``lerobot-eval``, unchanged. With it, episode ``j`` is reset with
``seed + j`` (lerobot-eval's seeds at ``eval.batch_size=1``), runs through LeRobot's own ``rollout`` after
``set_seed(seed + j)`` (so each episode's record depends on its seed only: the same on every backend and worker),
and the driver writes, in ``output_dir``:

    eval_config.json   what was evaluated (policy, env, seeds); a rerun into the same folder must match it
    episodes.jsonl     one record per episode, appended and fsynced as it arrives (in completion order):
                       {"episode", "seed", "success", "return", "length", "actions_sha1"}
    summary.json       success k/N with its 95% Wilson interval, the do-nothing floor of the same seeds (the
                       suite's env types), wall-clock seconds and episodes/s

A rerun into the same ``output_dir`` skips the seeds already recorded (resume after a crash).
"""

from __future__ import annotations

import time
from pathlib import Path

from lerobot_embodied.durable import EpisodeLog, atomic_write_json

from .backends import BackendError, BackendOptions, open_backend
from .episodes import EpisodeTask

#: lerobot-eval flags the episode backends use; any other is refused (it would be silently ignored).
SUPPORTED = ("policy.path", "policy.device", "eval.n_episodes", "seed", "output_dir", "eval.use_async_envs")


def eval_tasks(policy: str, seed: int, n_episodes: int) -> list[EpisodeTask]:
    """The manifest: episode ``j < n_episodes`` with reset seed ``seed + j``, keyed by its seed."""
    return [EpisodeTask(key=str(seed + j), seed=seed + j, policy=policy) for j in range(n_episodes)]


def run_eval(
    policy: str,
    env_cfg,
    *,
    backend: BackendOptions,
    n_episodes: int,
    seed: int,
    out: Path,
    device: str | None = None,
    env_flags: list[str] | None = None,
    log=print,
) -> dict:
    """Evaluate ``policy`` on ``n_episodes`` seeded episodes of ``env_cfg``; write ``out``; return the summary.

    Args:
        policy: a ``pretrained_model`` folder or a Hub-style cache id.
        env_cfg: the LeRobot ``EnvConfig``.
        backend: which backend runs the episodes (``serial`` or ``ray``).
        n_episodes: N; episode j uses reset seed ``seed + j``.
        seed: the first seed.
        out: the output folder (created).
        device: torch device of the policy (None: the checkpoint's).
        env_flags: the ``--env.*`` flags as given (recorded in ``eval_config.json`` to refuse a mismatched resume).

    Returns:
        ``summary.json``'s content.
    """
    from lerobot_embodied_eval.intervals import proportion_ci

    from lerobot_embodied import floors
    from lerobot_embodied.durable import check_output_folder

    check_output_folder(out, "eval", hint="output_dir=NEW_DIR")  # never over a user's summary.json
    out.mkdir(parents=True, exist_ok=True)
    identity = {"policy": policy, "env": env_flags or [], "seed": seed, "n_episodes": n_episodes}
    episode_log = EpisodeLog(out, "eval_config.json", command="eval")

    def refuse(old: dict) -> BackendError | None:
        if old == identity:
            return None
        diff = sorted(k for k in identity if old.get(k) != identity[k])
        return BackendError(
            f"{out} holds another evaluation (differs in {', '.join(diff)}); give a new output_dir= or the "
            "recorded values."
        )

    episode_log.check_identity(refuse)
    ep_path = episode_log.path
    records = {r["seed"]: r for r in episode_log.repair()}
    todo = [t for t in eval_tasks(policy, seed, n_episodes) if t.seed not in records]
    if records:
        log(f"resuming: {len(records)} episodes already in {ep_path}")
    startup = run_s = 0.0
    if todo:
        t0 = time.perf_counter()
        pool = open_backend(backend, env_cfg, device=device)
        try:
            pool.prepare([policy])
            episode_log.claim(identity)  # only now: a typo in the policy must not claim the folder
            startup = time.perf_counter() - t0
            t1 = time.perf_counter()
            with episode_log.appender() as append:
                for task, res in pool.map(todo):
                    rec = {"episode": task.seed - seed, "seed": task.seed, **res}
                    append(rec)
                    records[task.seed] = rec
            run_s = time.perf_counter() - t1
        finally:
            pool.close()
    seeds = [seed + j for j in range(n_episodes)]
    successes = [bool(records[s]["success"]) for s in seeds]
    k = sum(successes)
    ci = proportion_ci(k, n_episodes)
    summary = {
        "policy": policy,
        "backend": backend.kind,
        "workers": backend.workers,
        "n_episodes": n_episodes,
        "n_success": k,
        "pc_success": 100.0 * k / n_episodes,
        "ci_low": ci.low,
        "ci_high": ci.high,
        "ci_method": "wilson 0.95",
        "seeds": [seed, seed + n_episodes - 1],
        "startup_s": round(startup, 3),
        "run_s": round(run_s, 3),
        "episodes_run": len(todo),
        "episodes_per_s": round(len(todo) / run_s, 4) if run_s > 0 else None,
    }
    line = f"success {k}/{n_episodes} = {k / n_episodes:.2f} [{ci.low:.2f}, {ci.high:.2f}] (95% Wilson)"
    if env_cfg.type in floors.SUITE_ENV_TYPES:
        from lerobot_env_embodied import do_nothing_floor

        floor = do_nothing_floor(env_cfg, seeds)
        summary["floor"] = sum(floor)
        summary["beyond_floor"] = sum(1 for s, z in zip(successes, floor) if s and not z)
        line = floors.floor_summary(successes, floor)
    atomic_write_json(out / "summary.json", summary)
    log(line)
    log(
        f"{backend.kind} backend, {backend.workers} worker(s): {len(todo)} episodes in {run_s:.1f} s "
        f"(start-up {startup:.1f} s) -> {out}"
    )
    return summary
