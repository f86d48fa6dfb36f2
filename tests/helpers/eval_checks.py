"""Checks of a ``lerobot-eval`` ``eval_info.json`` beyond its length: the outcome is the env's, on the seeds asked.

Fetch's reward is sparse (0 within the goal threshold, -1 outside), so an episode succeeded at some step exactly when
its largest reward is 0, and its summed reward lies in [-T, 0]; an eval that reports a success the env did not
give, or ran another task or episode length, fails :func:`check_fetch_metrics`. :func:`replay` runs the same
checkpoint in this process through LeRobot's own ``rollout`` on the same seeds: a deterministic policy must give
the same successes and rewards, so a front door that evaluated another checkpoint, env or seed fails it.
"""

from __future__ import annotations

import json
from pathlib import Path


def metrics(eval_dir: Path) -> dict:
    """``per_task[0].metrics`` of ``eval_dir/eval_info.json``."""
    return json.loads((Path(eval_dir) / "eval_info.json").read_text())["per_task"][0]["metrics"]


def check_fetch_metrics(m: dict, *, n: int, episode_length: int = 50) -> None:
    """``n`` episodes whose success, largest reward and summed reward agree with Fetch's sparse reward."""
    succ, sums, maxes = m["successes"], m["sum_rewards"], m["max_rewards"]
    assert len(succ) == len(sums) == len(maxes) == n
    for s, total, top in zip(succ, sums, maxes, strict=True):
        assert -episode_length <= total <= 0 and top in (-1.0, 0.0), (s, total, top)
        assert bool(s) == (top == 0.0), f"success {s} but the largest reward was {top}"


def replay(checkpoint: Path, env_cfg, seeds: list[int]) -> list[dict]:
    """In-process episodes of ``checkpoint`` on ``seeds`` (``lerobot_embodied.rollouts.episodes.run_episode``)."""
    from lerobot.utils.import_utils import register_third_party_plugins

    from lerobot_embodied.loading import load_policy
    from lerobot_embodied.rollouts.episodes import make_rollout_env, run_episode

    register_third_party_plugins()  # the suite's policy types, as lerobot-eval registers them
    bundle = load_policy(str(checkpoint), env_cfg, device="cpu")
    env = make_rollout_env(env_cfg)
    try:
        return [run_episode(env, bundle, s) for s in seeds]
    finally:
        env.close()
