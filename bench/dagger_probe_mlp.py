"""Diagnostic probe (not part of ``make bench``): is FetchPush's scripted expert learnable, and does DAgger help?

    python bench/dagger_probe_mlp.py [--features minimal|full] [--rounds 8] [--episodes-per-round 10]
        [--steps 3000] [--eval-episodes 50] [--mode dagger|bc|hg|expert] [--seed 0]
        [--expert scripted|smooth] [--smooth-width 0.002]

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

``--expert smooth`` replaces the env's scripted expert, as labeller and as driver, by :func:`smooth_push_expert`
(the same strategy with sigmoid-gated branches, continuous in the state); ``--mode expert`` only evaluates the
chosen expert alone on the evaluation seeds.

``--features minimal`` feeds only what the expert uses (gripper xyz, block xyz, goal xy; 8 numbers);
``full`` feeds agent_pos (10) + environment_state (15), as every learner in bench/dagger.py sees.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

SMOOTH_WIDTH = 0.002  # metres: gate width of the smooth expert (see smooth_push_expert)


def _features(agent_pos: np.ndarray, env_state: np.ndarray, kind: str) -> np.ndarray:
    """(..., F) learner input: ``full`` (..., 25) or ``minimal`` (..., 8)."""
    if kind == "full":
        return np.concatenate([agent_pos, env_state], -1)
    return np.concatenate([agent_pos[..., :3], env_state[..., 0:3], env_state[..., 12:14]], -1)


def _gate(margin: np.ndarray | float, width: float) -> np.ndarray | float:
    """Sigmoid of ``margin / width`` (1 well inside a condition, 0 well outside), written with tanh so it never overflows."""
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(margin) / width))


def smooth_push_expert(
    grip: np.ndarray,
    obj: np.ndarray,
    goal: np.ndarray,
    width: float = SMOOTH_WIDTH,
    hold_width: float = SMOOTH_WIDTH,
) -> np.ndarray:
    """(3,) displacement: FetchPush's scripted expert (``_push_expert`` in lerobot_env_embodied/fetch.py) with its
    hard if/else replaced by sigmoid gates of the same threshold margins, so the action is continuous in the state.

    The same behaviours and targets: push along the block->goal line, descend behind the block, lift when low, travel
    at hover height to the pre-push point, hold still once the block is within 2 cm of the goal. Each condition
    ``margin > 0`` of the scripted expert becomes ``_gate(margin, width)`` (``hold_width`` for the 2 cm hold), and
    the branches are mixed with the weights the if/else chain would give to 0/1 conditions:
    w_push = aligned * low, w_descend = (1 - w_push) * (aligned OR near), w_lift = rest * lift-needed,
    w_travel = the remainder (soft OR: 1 - (1 - a)(1 - b)). Far (several widths) from every threshold it equals the
    scripted expert up to ``exp(-margin / width)``.

    Args:
        grip: (3,) gripper position; obj: (3,) block position; goal: (3,) goal position (metres).
        width: gate width in metres for the alignment, pre-push proximity and height thresholds.
        hold_width: gate width in metres for the 2 cm "hold still" radius.
    """
    from lerobot_env_embodied.fetch import _to_target

    grip, obj, goal = (np.asarray(v, dtype=np.float64) for v in (grip, obj, goal))
    to_goal = goal[:2] - obj[:2]
    dist = float(np.linalg.norm(to_goal))
    if dist < 1e-9:  # block exactly on the goal: the hold gate is 1 there anyway
        return np.zeros(3)
    d = to_goal / dist
    perp = np.array([-d[1], d[0]])
    rel = grip[:2] - obj[:2]
    along, lateral = float(rel @ d), float(rel @ perp)
    behind = obj[:2] - d * 0.055
    g_aligned = _gate(0.015 - abs(lateral), width) * _gate(along + 0.09, width) * _gate(-0.03 - along, width)
    g_low = _gate(obj[2] + 0.02 - grip[2], width)
    g_near = _gate(0.012 - float(np.linalg.norm(grip[:2] - behind)), width)
    g_lift = _gate(obj[2] + 0.035 - grip[2], width)

    tgt_xy = goal[:2] - d * 0.05 - perp * lateral * 0.5
    step = tgt_xy - grip[:2]
    n = np.linalg.norm(step)
    if n > 0.04:
        step = step / n * 0.04
    push = _to_target(grip, np.array([grip[0] + step[0], grip[1] + step[1], obj[2]]))
    descend = _to_target(grip, np.array([behind[0], behind[1], obj[2]]))
    hover_z = obj[2] + 0.06
    lift = _to_target(grip, np.array([grip[0], grip[1], hover_z]))
    travel = _to_target(grip, np.array([behind[0], behind[1], hover_z]))

    w_push = g_aligned * g_low
    w_descend = (1.0 - w_push) * (1.0 - (1.0 - g_aligned) * (1.0 - g_near))
    w_rest = 1.0 - w_push - w_descend
    action = w_push * push + w_descend * descend + w_rest * (g_lift * lift + (1.0 - g_lift) * travel)
    return np.clip((1.0 - _gate(0.02 - dist, hold_width)) * action, -1.0, 1.0)


def _expert_label(env, obs: dict, expert: str, width: float = SMOOTH_WIDTH) -> np.ndarray:
    """(3,) label of the driving expert for the current state: ``scripted`` (the env's) or ``smooth``."""
    if expert == "scripted":
        return env.get_wrapper_attr("expert_action")()[:3]
    agent, state = obs["agent_pos"], obs["environment_state"]
    return smooth_push_expert(agent[:3], state[0:3], state[12:15], width, width).astype(np.float32)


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
    env,
    seed: int,
    policy,
    beta: float,
    rng: np.random.Generator,
    kind: str,
    hg: float | None = None,
    expert: str = "scripted",
    width: float = SMOOTH_WIDTH,
):
    """One 50-step episode; returns (inputs (T, F), expert labels (T, 3), success).

    With ``hg`` (HG-DAgger), only the steps where the expert took over (||learner - expert|| > hg) are returned.
    """
    obs, _ = env.reset(seed=seed)
    xs, labels, success = [], [], False
    for _ in range(50):
        x = _features(obs["agent_pos"], obs["environment_state"], kind)
        label = _expert_label(env, obs, expert, width)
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
    ap.add_argument("--mode", choices=["dagger", "bc", "hg", "expert"], default="dagger")
    ap.add_argument(
        "--expert",
        choices=["scripted", "smooth"],
        default="scripted",
        help="who labels and drives: the env's scripted expert or the probe's smooth_push_expert",
    )
    ap.add_argument(
        "--hg-threshold", type=float, default=0.5, help="hg: takeover when ||learner - expert|| > this"
    )
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--episodes-per-round", type=int, default=10)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--smooth-width",
        type=float,
        default=SMOOTH_WIDTH,
        help="smooth: gate width in metres (all gates, the 2 cm hold included)",
    )
    args = ap.parse_args(argv)
    if not args.smooth_width > 0:
        raise SystemExit(f"--smooth-width {args.smooth_width}: must be > 0 (metres, e.g. 0.002).")
    if args.task != "FetchPush-v4":
        raise SystemExit(f"--task {args.task!r}: the minimal features are FetchPush's; use FetchPush-v4.")

    import torch
    from lerobot_embodied_eval.intervals import wilson_bounds
    from lerobot_env_embodied import FetchEnv

    from lerobot_embodied.dagger.loop import _make_envs

    torch.set_num_threads(1)
    env = _make_envs(FetchEnv(task=args.task), 1)[0]
    rng = np.random.default_rng(args.seed)
    if args.mode == "expert":  # the driving expert alone on the evaluation seeds
        wins = sum(
            _episode(
                env, 1_000_000 + j, None, 1.0, rng, args.features, expert=args.expert, width=args.smooth_width
            )[2]
            for j in range(args.eval_episodes)
        )
        lo, hi = wilson_bounds(wins, args.eval_episodes)
        tag = f" width {args.smooth_width}" if args.expert == "smooth" else ""
        print(
            f"expert {args.expert}{tag} success {wins}/{args.eval_episodes} [{lo:.2f}, {hi:.2f}]", flush=True
        )
        return 0
    xs: list[np.ndarray] = []
    labels: list[np.ndarray] = []
    policy, seed = None, args.seed
    for r in range(args.rounds + 1):
        beta = 1.0 if r == 0 or args.mode == "bc" else 0.0 if args.mode == "hg" else 0.5**r
        for _ in range(args.episodes_per_round):
            hg = args.hg_threshold if args.mode == "hg" and r > 0 else None
            x, a, _ = _episode(
                env, seed, policy, beta, rng, args.features, hg, args.expert, args.smooth_width
            )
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
            f"{args.mode} {args.features}{' smooth' if args.expert == 'smooth' else ''} round {r} beta {beta:.3f} labels {len(xs)} success {wins}/"
            f"{args.eval_episodes} [{lo:.2f}, {hi:.2f}]",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
