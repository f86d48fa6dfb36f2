"""What a Meta-World pixel step costs: ``embodied_metaworld`` at its render settings against LeRobot's own env.

    python bench/metaworld_render.py [--task push-v3] [--seconds 3] [--rounds 3] [--json PATH]

Sides, measured in turn for ``--rounds`` rounds in one process (CPU seconds of this process, so other load on the
machine does not enter; the EGL software renderer's threads are counted): LeRobot's ``MetaworldEnv`` as
``--env.type=metaworld`` builds it (480x480 ``corner2`` image, its renderer settings), and ``embodied_metaworld`` at
96 px with ``render_quality`` ``lerobot`` and ``fast`` (shadows and anti-aliasing off), and from state (no image).
Each side steps zero actions (the scene's cost, not the policy's). Printed: steps per CPU-second (median over rounds)
and the ratio to LeRobot's env.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import lerobot_env_embodied as le
import numpy as np


def _sides(task: str) -> dict[str, object]:
    from lerobot.envs.metaworld import MetaworldEnv

    def ours(**kw):
        cfg = le.EmbodiedMetaworldEnv(task=task, **kw)
        return gym.make(cfg.gym_id, disable_env_checker=True, **cfg.gym_kwargs)

    return {
        "lerobot MetaworldEnv 480 px": lambda: MetaworldEnv(task=task, obs_type="pixels_agent_pos"),
        "ours 96 px, render_quality=lerobot": lambda: ours(
            obs_type="pixels_agent_pos", render_quality="lerobot"
        ),
        "ours 96 px, render_quality=fast": lambda: ours(obs_type="pixels_agent_pos", render_quality="fast"),
        "ours state": lambda: ours(obs_type="state"),
    }


def _steps_per_cpu_s(env, seconds: float) -> float:
    env.reset(seed=0)
    zero = np.zeros(4, dtype=np.float32)
    t0, n = time.process_time(), 0
    while time.process_time() - t0 < seconds:
        _, _, terminated, truncated, _ = env.step(zero)
        n += 1
        if terminated or truncated:
            env.reset(seed=n)
    return n / (time.process_time() - t0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="push-v3")
    p.add_argument("--seconds", type=float, default=3.0, help="CPU seconds per side and round")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    envs = {name: make() for name, make in _sides(args.task).items()}
    rates: dict[str, list[float]] = {name: [] for name in envs}
    try:
        for _ in range(args.rounds):
            for name, env in envs.items():
                rates[name].append(_steps_per_cpu_s(env, args.seconds))
    finally:
        for env in envs.values():
            env.close()
    ref = statistics.median(rates["lerobot MetaworldEnv 480 px"])
    load = os.getloadavg()[0]
    print(
        f"Meta-World {args.task}, zero actions, {args.rounds} rounds of {args.seconds} CPU-s, 1-min load {load:.1f}"
    )
    rows = []
    for name, r in rates.items():
        med = statistics.median(r)
        rows.append({"side": name, "steps_per_cpu_s": med, "ratio_to_lerobot": med / ref})
        print(f"  {name:38s} {med:8.1f} steps/CPU-s  x{med / ref:5.1f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"task": args.task, "load": load, "rows": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
