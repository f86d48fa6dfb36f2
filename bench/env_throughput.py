"""Step throughput of the suite's state-only tasks against the raw simulators, in the same run.

    python bench/env_throughput.py [--steps 3000] [--rounds 5] [--json PATH]

For each Fetch task: ``gym.make("lerobot_env_embodied/<task>", **FetchEnv(task).gym_kwargs)`` against
gymnasium-robotics' own ``gym.make("<task>")``. For ``Obstacle-v0`` (no gymnasium-robotics counterpart): the env
against a bare ``mujoco.mj_step`` loop on the same model with the same substeps. Both sides step the same uniform
random actions (resetting at episode end), measurements alternate between the two sides for ``--rounds`` rounds,
and the ratio reported is raw steps/s over suite steps/s (median over rounds; target <= 1.5).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import gymnasium_robotics
import lerobot_env_embodied as le
import mujoco
import numpy as np
from lerobot_env_embodied import obstacle as obstacle_mod

gym.register_envs(gymnasium_robotics)


def _steps_per_s(env: gym.Env, actions: np.ndarray, seed: int) -> float:
    """Steps/s of ``env`` over ``actions`` (N, A), resetting when an episode ends."""
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - t0)


class _BareObstacle:
    """The obstacle model stepped with nothing around it: ctrl, 5 x mj_step, read qpos/qvel."""

    def __init__(self):
        self.model = mujoco.MjModel.from_xml_string(obstacle_mod.OBSTACLE_XML)
        self.data = mujoco.MjData(self.model)
        self.t = 0

    def reset(self, seed=None):
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:2] = obstacle_mod.START_CENTRE
        mujoco.mj_forward(self.model, self.data)
        self.t = 0

    def step(self, a):
        self.data.ctrl[:] = a
        mujoco.mj_step(self.model, self.data, nstep=obstacle_mod.N_SUBSTEPS)
        self.t += 1
        _ = np.concatenate([self.data.qpos[:2], self.data.qvel[:2]])
        return None, 0.0, False, self.t >= obstacle_mod.DEFAULT_EPISODE_LENGTH, {}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=3000, help="steps per measurement")
    parser.add_argument("--rounds", type=int, default=5, help="alternating measurements per side")
    parser.add_argument("--json", help="also write the rows to this JSON file (for bench/run_all.py)")
    args = parser.parse_args()

    rows = []
    for env_type, tasks in le.TASKS.items():
        for task in tasks:
            cfg = le.FetchEnv(task=task) if env_type == "fetch" else le.ObstacleEnv(task=task)
            ours = gym.make(cfg.gym_id, disable_env_checker=cfg.disable_env_checker, **cfg.gym_kwargs)
            raw = gym.make(task) if env_type == "fetch" else _BareObstacle()
            baseline = "gymnasium-robotics gym.make" if env_type == "fetch" else "bare mujoco.mj_step loop"
            rng = np.random.default_rng(0)
            actions = rng.uniform(-1, 1, (args.steps, *ours.action_space.shape)).astype(np.float32)
            _steps_per_s(ours, actions[:200], 0)  # warm-up
            _steps_per_s(raw, actions[:200], 0)
            r_ours, r_raw = [], []
            for k in range(args.rounds):
                r_raw.append(_steps_per_s(raw, actions, k))
                r_ours.append(_steps_per_s(ours, actions, k))
            ratios = [a / b for a, b in zip(r_raw, r_ours)]
            rows.append(
                (
                    task,
                    statistics.median(r_ours),
                    statistics.median(r_raw),
                    statistics.median(ratios),
                    baseline,
                )
            )
            ours.close()
            if env_type == "fetch":
                raw.close()

    print(f"{'task':<22} {'suite steps/s':>14} {'raw steps/s':>12} {'raw/suite':>10}  baseline")
    for task, ours_sps, raw_sps, ratio, baseline in rows:
        flag = "" if ratio <= 1.5 else "  (> 1.5x!)"
        print(f"{task:<22} {ours_sps:>14.0f} {raw_sps:>12.0f} {ratio:>9.2f}x  {baseline}{flag}")
    if args.json:
        keys = ("task", "suite_steps_per_s", "raw_steps_per_s", "raw_over_suite", "baseline")
        doc = {"steps": args.steps, "rounds": args.rounds, "rows": [dict(zip(keys, row)) for row in rows]}
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=2)


if __name__ == "__main__":
    main()
