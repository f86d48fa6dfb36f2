"""Diagnostic probe (not part of ``make bench``): is FetchPush's scripted expert learnable, and does DAgger help?

    python bench/dagger_probe_mlp.py [--features minimal|full] [--rounds 8] [--episodes-per-round 10]
        [--steps 3000] [--eval-episodes 50] [--mode dagger|bc] [--seed 0]

A deterministic per-step learner, the simplest one DAgger is defined for: a 2x256 ReLU MLP regressing the expert's
(3,) displacement action with MSE (Adam 1e-3, batch 256, ``--steps`` steps, retrained from scratch each round on
everything collected so far; inputs standardized by the data's mean/std). No LeRobot policy is this small and
deterministic, hence the hand-written net; it is a probe of the task and the expert, not a product policy.

Round 0: ``--episodes-per-round`` expert episodes. Round i >= 1: ``dagger`` rolls out the mixture (expert action
with probability 0.5^i per step, else the MLP's) and labels every visited state with the expert; ``bc`` records
expert episodes instead; ``hg`` (HG-DAgger, as ``variant=hg_dagger``) lets the learner drive and the expert take over,
and label, only at steps where the two actions differ by more than ``--hg-threshold`` (L2). All use the same seeds,
steps and evaluation (learner alone, eval seeds 1_000_000 + j,
success at any step, 95% Wilson intervals from the suite's harness).

``--features minimal`` feeds only what the expert uses (gripper xyz, block xyz, goal xy; 8 numbers);
``full`` feeds agent_pos (10) + environment_state (15), as every learner in bench/dagger.py sees.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _features(agent_pos: np.ndarray, env_state: np.ndarray, kind: str) -> np.ndarray:
    """(..., F) learner input: ``full`` (..., 25) or ``minimal`` (..., 8)."""
    if kind == "full":
        return np.concatenate([agent_pos, env_state], -1)
    return np.concatenate([agent_pos[..., :3], env_state[..., 0:3], env_state[..., 12:14]], -1)


def _train(x: np.ndarray, a: np.ndarray, steps: int, seed: int):
    """Fit the MLP on (N, F) inputs and (N, 3) labels; returns a numpy policy (B, F) -> (B, 3) in [-1, 1]."""
    import torch

    torch.manual_seed(seed)
    mu, sd = x.mean(0), x.std(0) + 1e-3
    net = torch.nn.Sequential(
        torch.nn.Linear(x.shape[1], 256), torch.nn.ReLU(), torch.nn.Linear(256, 256), torch.nn.ReLU(),
        torch.nn.Linear(256, a.shape[1]),
    )  # fmt: skip
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    xt = torch.tensor((x - mu) / sd, dtype=torch.float32)
    at = torch.tensor(a, dtype=torch.float32)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        idx = torch.randint(0, len(xt), (256,), generator=gen)
        loss = ((net(xt[idx]) - at[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    def policy(inp: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return np.clip(net(torch.tensor((inp - mu) / sd, dtype=torch.float32)).numpy(), -1.0, 1.0)

    return policy


def _episode(
    env, seed: int, policy, beta: float, rng: np.random.Generator, kind: str, hg: float | None = None
):
    """One 50-step episode; returns (inputs (T, F), expert labels (T, 3), success).

    With ``hg`` (HG-DAgger), only the steps where the expert took over (||learner - expert|| > hg) are returned.
    """
    obs, _ = env.reset(seed=seed)
    xs, labels, success = [], [], False
    expert = env.get_wrapper_attr("expert_action")
    for _ in range(50):
        x = _features(obs["agent_pos"], obs["environment_state"], kind)
        label = expert()[:3]
        if hg is not None and policy is not None:
            act = policy(x[None])[0]
            if np.linalg.norm(act - label) > hg:  # the expert takes over this step and labels it
                act = label
                xs.append(x)
                labels.append(label)
        else:
            xs.append(x)
            labels.append(label)
            act = label if policy is None or rng.random() < beta else policy(x[None])[0]
        obs, _, terminated, truncated, info = env.step(np.concatenate([act, [0.0]]).astype(np.float32))
        success = success or bool(info.get("is_success", False))
        if terminated or truncated:
            break
    return xs, labels, success


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="FetchPush-v4")
    ap.add_argument("--features", choices=["minimal", "full"], default="minimal")
    ap.add_argument("--mode", choices=["dagger", "bc", "hg"], default="dagger")
    ap.add_argument(
        "--hg-threshold", type=float, default=0.5, help="hg: takeover when ||learner - expert|| > this"
    )
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--episodes-per-round", type=int, default=10)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.task != "FetchPush-v4":
        raise SystemExit(f"--task {args.task!r}: the minimal features are FetchPush's; use FetchPush-v4.")

    import torch
    from lerobot_embodied_eval.intervals import wilson_bounds
    from lerobot_env_embodied import FetchEnv
    from lerobot_policy_dagger.loop import _make_envs

    torch.set_num_threads(1)
    env = _make_envs(FetchEnv(task=args.task), 1)[0]
    rng = np.random.default_rng(args.seed)
    xs: list[np.ndarray] = []
    labels: list[np.ndarray] = []
    policy, seed = None, args.seed
    for r in range(args.rounds + 1):
        beta = 1.0 if r == 0 or args.mode == "bc" else 0.0 if args.mode == "hg" else 0.5**r
        for _ in range(args.episodes_per_round):
            hg = args.hg_threshold if args.mode == "hg" and r > 0 else None
            x, a, _ = _episode(env, seed, policy, beta, rng, args.features, hg)
            xs += x
            labels += a
            seed += 1
        policy = _train(np.array(xs), np.array(labels), args.steps, args.seed + r)
        wins = sum(
            _episode(env, 1_000_000 + j, policy, 0.0, rng, args.features)[2]
            for j in range(args.eval_episodes)
        )
        lo, hi = wilson_bounds(wins, args.eval_episodes)
        print(
            f"{args.mode} {args.features} round {r} beta {beta:.3f} labels {len(xs)} success {wins}/"
            f"{args.eval_episodes} [{lo:.2f}, {hi:.2f}]",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
