"""Helpers of the dagger tests: a tiny rh_diffusion learner and tiny-run settings on FetchReach-v4."""

from __future__ import annotations

from tiny import TINY_RH_DIFFUSION, tokens

#: The tiny rh_diffusion of every test, with 3 sampling steps (a round samples every step of its episodes).
TINY_LEARNER_FIELDS: dict[str, object] = {**TINY_RH_DIFFUSION, "num_inference_steps": 3}

# The same learner as front-door tokens.
TINY_LEARNER_TOKENS: list[str] = [
    "policy.learner.type=rh_diffusion",
    *tokens("policy.learner", TINY_LEARNER_FIELDS),
]


def tiny_learner(**overrides):
    from lerobot_policy_rh_diffusion import RhDiffusionConfig

    kwargs = {**TINY_LEARNER_FIELDS, "device": "cpu", "push_to_hub": False, **overrides}
    return RhDiffusionConfig(**kwargs)


def tiny_run(out, **overrides):
    """A DaggerRunConfig on FetchReach-v4: 2 demo + 2 per round, 3 training steps, 2 eval episodes."""
    from lerobot_env_embodied import FetchEnv
    from lerobot_policy_dagger import DaggerConfig

    from lerobot_embodied.dagger.config import DaggerRunConfig

    kwargs = {
        "env": FetchEnv(task="FetchReach-v4"),
        "policy": DaggerConfig(learner=tiny_learner(), device="cpu"),
        "rounds": 2,
        "episodes_per_round": 2,
        "beta": "0.5,0.25",
        "steps_per_round": 3,
        "batch_size": 8,
        "eval_episodes": 2,
        "n_envs": 2,
        "out": str(out),
        "repo_id": "local/dagger_test",
    }
    kwargs.update(overrides)
    return DaggerRunConfig(**kwargs)


def spawn(args: list[str], pause: str | None = None):
    """Start ``python args...`` in its own process group, stdin/stdout piped (text), 1 torch thread; with ``pause``,
    the writer's ``LEROBOT_DAGGER_PAUSE`` hook stops it at that stage (see ``lerobot_embodied.durable.pause_point``)."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    env.pop("LEROBOT_DAGGER_PAUSE", None)
    if pause:
        env["LEROBOT_DAGGER_PAUSE"] = pause
    return subprocess.Popen(
        [sys.executable, *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        env=env,
        text=True,
        start_new_session=True,
    )


def lines_until_pause(proc) -> list[str]:
    """The child's stdout lines up to and including its ``paused:<stage>`` line (all of them if it never pauses)."""
    lines = []
    for line in proc.stdout:
        lines.append(line.strip())
        if line.startswith("paused:"):
            break
    return lines


def kill_group(proc) -> None:
    """SIGKILL the child's whole process group and reap it (no-op once it has ended)."""
    import os
    import signal

    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


def write_synthetic_episodes(root, n: int, repo_id: str = "local/crash_safety") -> None:
    """Append ``n`` 3-frame episodes (first action value ``e``) to ``root`` with the DAgger writer, printing
    ``wrote:<e>`` after each: the child of the crash-safety tests, and the in-process writer that follows a kill."""
    import numpy as np
    from lerobot_env_embodied import ObstacleEnv

    from lerobot_embodied.dagger.aggregate import AggregateWriter, dagger_features

    cfg = ObstacleEnv()
    writer = AggregateWriter(root=root, repo_id=repo_id, fps=cfg.fps, features=dagger_features(cfg))
    for e in range(n):
        frames = []
        for t in range(3):
            a = np.full(2, e + t / 10, dtype=np.float32)
            frames.append({
                "observation.state": np.full(4, e, dtype=np.float32),
                "observation.environment_state": np.zeros(2, dtype=np.float32),
                "action": a, "executed_action": a,
                "next.reward": np.zeros(1, dtype=np.float32), "next.success": np.array([t == 2]),
                "next.done": np.array([t == 2]), "episode_seed": np.array([e], dtype=np.int64),
                "round": np.array([e], dtype=np.int64), "beta": np.array([0.5], dtype=np.float32),
                "labeler": "scripted_expert", "intervention": np.array([False]), "task": "reach the goal",
            })  # fmt: skip
        writer.write_episode(frames)
        print(f"wrote:{e}", flush=True)
