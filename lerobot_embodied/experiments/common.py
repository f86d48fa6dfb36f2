"""Pieces every experiment shares (its ``key=value`` options parse with :func:`lerobot_embodied.args.parse_config`): demo data in memory, a seeded training loop, obstacle
evaluation, Wilson intervals, report writing.

All stochastic pieces take explicit seeds; nothing reads or changes global RNG state except the one documented
``torch.manual_seed`` used for weight initialisation inside :func:`make_rh_diffusion` / the experiments.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


# --------------------------------------------------------------------------------------------------------------
# Statistics
# --------------------------------------------------------------------------------------------------------------
def wilson(successes: int, trials: int) -> dict:
    """95% Wilson interval of ``successes / trials`` as ``{k, n, rate, low, high}`` (the eval harness's)."""
    from lerobot_embodied_eval.intervals import proportion_ci

    ci = proportion_ci(int(successes), int(trials), method="wilson")
    return {"k": int(successes), "n": int(trials), "rate": ci.estimate, "low": ci.low, "high": ci.high}


def fmt_ci(ci: dict) -> str:
    """``k/n = 0.850 [0.710, 0.930]``."""
    return f"{ci['k']}/{ci['n']} = {ci['rate']:.3f} [{ci['low']:.3f}, {ci['high']:.3f}]"


# --------------------------------------------------------------------------------------------------------------
# Data and training
# --------------------------------------------------------------------------------------------------------------
def record_obstacle(
    root: Path, episodes: int, seed: int, friction: tuple[float, float] | None = None
) -> Path:
    """Record ``episodes`` scripted obstacle demos (seeds ``seed..seed+episodes-1``) at ``root``; optional friction
    randomization ``[low, high]`` per episode. Returns ``root``."""
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied.plugins import register_plugins
    from lerobot_embodied.record import RecordDemosConfig, record_demos

    register_plugins()
    env_cfg = EnvConfig.get_choice_class("obstacle")()
    if friction is not None:
        env_cfg.randomize.friction = [float(friction[0]), float(friction[1])]
    record_demos(
        RecordDemosConfig(
            env=env_cfg, episodes=episodes, repo_id="local/experiment", root=str(root), seed=seed
        )
    )
    return root


def load_for_policy(cfg, root: Path) -> tuple[Any, dict, Any, Any]:
    """Hold the dataset at ``root`` in memory, windowed for policy config ``cfg`` and normalized.

    Returns:
        (meta, full, pre, post): the dataset metadata, ``full`` = every training item as tensors
        (``observation.*``: (N, To, D), ``action``: (N, H, A), normalized by ``pre``), and the pre/post processors.
    """
    import torch
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_embodied.fast_data import InMemoryWindows

    meta_ds = LeRobotDataset("local/experiment", root=root)
    ds = LeRobotDataset(
        "local/experiment", root=root, delta_timestamps=resolve_delta_timestamps(cfg, meta_ds.meta)
    )
    pre, post = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    windows = InMemoryWindows(ds)
    batch = windows.batch(torch.arange(len(windows)))
    full = {k: v for k, v in pre(batch).items() if isinstance(v, torch.Tensor)}
    return ds.meta, full, pre, post


def rh_config(**overrides):
    """An ``rh_diffusion`` config on CPU (lr 1e-3 as the obstacle learning test uses), fields overridable."""
    from lerobot.policies.factory import make_policy_config

    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    kw = {"device": "cpu", "push_to_hub": False, "optimizer_lr": 1e-3, **overrides}
    return make_policy_config("rh_diffusion", **kw)


def fit(
    model,
    params,
    loss_fn: Callable,
    full: dict,
    *,
    steps: int,
    lr: float,
    batch_size: int = 64,
    seed: int = 0,
    after_step: Callable | None = None,
    desc: str = "train",
    progress: bool = True,
) -> float:
    """AdamW, 100-step warm-up then cosine, grad-norm clip 10, batches drawn from ``full`` by a seeded generator.

    Args:
        model: the nn.Module (switched to train, then eval mode).
        params: what the optimizer updates.
        loss_fn: ``loss_fn(batch, generator) -> scalar tensor``.
        full: ``{key: (N, ...) tensor}`` training items.
        after_step: called after each optimizer step (e.g. the EMA update).
        progress: show a tqdm bar (experiments with many short runs show their own instead).

    Returns:
        training wall time in seconds.
    """
    import torch
    from tqdm import tqdm

    g = torch.Generator().manual_seed(seed)
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-6)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / 100) * 0.5 * (1 + math.cos(math.pi * s / steps))
    )
    n = next(iter(full.values())).shape[0]
    model.train()
    t0 = time.perf_counter()
    bar = tqdm(range(steps), desc=desc, unit="step", mininterval=2.0, disable=not progress)
    for step in bar:
        idx = torch.randint(0, n, (batch_size,), generator=g)
        loss = loss_fn({k: v[idx] for k, v in full.items()}, g)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        opt.step()
        opt.zero_grad()
        sched.step()
        if after_step is not None:
            after_step()
        if step % 100 == 0:
            bar.set_postfix(loss=f"{loss.item():.4f}")
    model.eval()
    return time.perf_counter() - t0


def train_rh_diffusion(cfg, meta, full: dict, *, steps: int, seed: int, desc: str = "rh_diffusion"):
    """Train an ``rh_diffusion`` policy in process on ``full`` (weights initialised from ``seed``).

    Returns:
        (policy, train_seconds).
    """
    import torch
    from lerobot.policies.factory import make_policy

    torch.manual_seed(seed)  # weight init (LeRobot's modules draw from the global generator)
    policy = make_policy(cfg, ds_meta=meta)
    seconds = fit(
        policy,
        policy.get_optim_params(),
        lambda b, g: policy.forward(b, generator=g)[0],
        full,
        steps=steps,
        lr=cfg.optimizer_lr,
        seed=seed,
        after_step=policy.update,
        desc=desc,
    )
    return policy, seconds


# --------------------------------------------------------------------------------------------------------------
# Obstacle rollouts
# --------------------------------------------------------------------------------------------------------------
def reset_policy(policy, seed: int) -> None:
    """Reset a policy for a new episode; LeRobot-style policies with a sampler get the episode's seed."""
    if hasattr(policy, "config"):
        policy.reset(seed=seed)
    else:
        policy.reset()


def obstacle_rollouts(
    policy,
    pre,
    post,
    *,
    episodes: int,
    seed: int,
    friction: float | None = None,
    desc: str = "eval",
    on_step: Callable | None = None,
) -> list[dict]:
    """Run ``policy`` on ``Obstacle-v0`` for seeds ``seed..seed+episodes-1``.

    Args:
        policy: anything with ``reset`` and ``select_action(batch) -> (1, A)`` on normalized observations.
        pre, post: the policy's processors (normalize observations, unnormalize actions).
        friction: fixed floor/puck friction for every episode (None = nominal).
        on_step: ``on_step(env, t, action) -> obs | None`` hook after each step (disturbances, logging); a hook
            that changes the simulator state returns the new observation (see :func:`obstacle_obs`).

    Returns:
        one dict per episode: ``success``, ``collision``, ``detour_side`` (``left``/``right``/None), ``steps``,
        ``actions`` ((T, 2) list).
    """
    import torch
    from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE
    from lerobot_env_embodied.obstacle import DEFAULT_EPISODE_LENGTH, ObstacleTaskEnv
    from tqdm import tqdm

    randomize = None if friction is None else {"friction": [float(friction), float(friction)]}
    env = ObstacleTaskEnv(randomize=randomize)
    out = []
    try:
        for ep in tqdm(range(episodes), desc=desc, unit="ep", mininterval=2.0):
            obs, info = env.reset(seed=seed + ep)
            reset_policy(policy, seed + ep)
            actions = []
            for t in range(DEFAULT_EPISODE_LENGTH):
                raw = {
                    OBS_STATE: torch.from_numpy(obs["agent_pos"]),
                    OBS_ENV_STATE: torch.from_numpy(obs["environment_state"]),
                }
                batch = pre(raw)
                action = post(policy.select_action({k: batch[k] for k in raw}))[0].numpy()  # (A,)
                obs, _, terminated, _, info = env.step(action)
                actions.append(action.tolist())
                if on_step is not None:
                    changed = on_step(env, t, action)
                    if changed is not None:  # the hook moved the state: observe the new one
                        obs = changed
                if terminated:
                    break
            out.append(
                {
                    "success": bool(info["is_success"]),
                    "collision": bool(info["collision"]),
                    "detour_side": info["detour_side"],
                    "steps": len(actions),
                    "actions": actions,
                }
            )
    finally:
        env.close()
    return out


def obstacle_obs(env) -> dict:
    """The observation of an ``ObstacleTaskEnv`` in its current simulator state (after a hook moved it)."""
    d = env.data
    agent = np.array([d.qpos[0], d.qpos[1], d.qvel[0], d.qvel[1]], dtype=np.float32)
    return {"agent_pos": agent, "environment_state": np.asarray(env.goal, dtype=np.float32)}


def summarize_obstacle(episodes: list[dict]) -> dict:
    """Counts and Wilson intervals: success, collision, and the left share among episodes that detoured."""
    n = len(episodes)
    succ = sum(e["success"] for e in episodes)
    coll = sum(e["collision"] for e in episodes)
    left = sum(e["detour_side"] == "left" for e in episodes)
    right = sum(e["detour_side"] == "right" for e in episodes)
    return {
        "episodes": n,
        "success": wilson(succ, n),
        "collision": wilson(coll, n),
        "left": left,
        "right": right,
        "left_share": wilson(left, left + right) if left + right else None,
    }


# --------------------------------------------------------------------------------------------------------------
# Reports
# --------------------------------------------------------------------------------------------------------------
def write_report(out: Path, name: str, markdown: str, data: dict) -> dict[str, str]:
    """Write ``out/report.md`` and ``out/report.json`` (``data`` plus the experiment name); return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(markdown)
    (out / "report.json").write_text(
        json.dumps({"experiment": name, **data}, indent=2, default=_json_default)
    )
    return {"report_md": str(out / "report.md"), "report_json": str(out / "report.json")}


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if dataclasses.is_dataclass(o):
        return dataclasses.asdict(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def pyplot():
    """matplotlib's pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
