"""``lerobot experiment ensembling``: the temporal-ensembling decay m trades reaction lag against smoothness.

With ``execution_mode=temporal_ensemble`` ``rh_diffusion`` plans a chunk every step and executes the weighted mean of
the overlapping predictions for the current step, weights ``exp(-m * age)``. A small m averages in plans made up to
H - 1 steps ago: smooth, but a plan made before a surprise keeps pulling the action the old way. A large m trusts
only the newest plan: it reacts at once, and every step's fresh sample shows through as jitter.

One ``rh_diffusion`` policy is trained on scripted ``Obstacle-v0`` demos, then run on the same seeded episodes at each
m (and, as a reference, in plain receding-horizon mode). The disturbance: when the puck first passes
``push_y`` (it is then past the block, on its way to the goal) it is moved ``push_dx`` metres sideways towards the
centre line, which turns the expert's heading to the goal. Measured per episode:

- reaction lag: the number of steps after the push until the executed action's heading is closer to the expert's
  post-push heading than to its pre-push heading (0 = the first action after the push already turned halfway;
  episodes that end first, or do not turn within ``lag_window`` steps, count as censored and are reported apart);
- smoothness: mean ``|a_t - a_{t-1}|`` (Euclidean, m/s) over the steps before the push, and over the whole episode.

Both with 95% intervals over episodes (normal approximation), plus success with Wilson intervals.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_embodied.args import CliError
from lerobot_embodied.experiments import common


@dataclass
class EnsemblingConfig:
    """Options of ``lerobot experiment ensembling``."""

    # Scripted bimodal demos (episode seeds seed..seed+demos-1) and rh_diffusion training steps (batch 64, lr 1e-3).
    demos: int = 50
    train_steps: int = 1500
    # Decays m of the ensembling weights exp(-m * age) to compare.
    decays: tuple[float, ...] = (0.0, 0.1, 0.3, 1.0, 3.0)
    # Evaluation episodes per setting (the same seeds eval_seed.. for every m).
    eval_episodes: int = 20
    seed: int = 0
    eval_seed: int = 20_000
    # The push: when the puck first reaches y >= push_y, move it push_dx metres sideways towards x = 0.
    push_y: float = 0.3
    push_dx: float = 0.3
    # Steps after the push within which the heading must turn (else the episode's lag is censored).
    lag_window: int = 20
    # Output folder (report.md, report.json, ensembling.png).
    out: str = "experiment_out/ensembling"

    def __post_init__(self):
        self.decays = tuple(float(m) for m in self.decays)
        if not self.decays or any(not math.isfinite(m) or m < 0 for m in self.decays):
            raise CliError(f"decays={list(self.decays)!r}: give one or more m >= 0, e.g. decays=[0,0.1,1].")
        for name in ("demos", "train_steps", "eval_episodes", "lag_window"):
            if int(getattr(self, name)) < 1:
                raise CliError(f"{name}={getattr(self, name)!r}: must be >= 1.")
        if not 0.0 < self.push_dx < 1.0:
            raise CliError(f"push_dx={self.push_dx!r}: must be in (0, 1) metres (e.g. push_dx=0.3).")


class Push:
    """``on_step`` hook: pushes the puck once per episode and records the expert headings around the push."""

    def __init__(self, push_y: float, push_dx: float):
        self.push_y, self.push_dx = push_y, push_dx
        self.records: list[dict] = []

    def __call__(self, env, t: int, action) -> dict | None:
        if t == 0:
            self.records.append({"push_step": None})
        rec = self.records[-1]
        d = env.data
        if rec["push_step"] is not None or d.qpos[1] < self.push_y or getattr(env, "_collided", False):
            return None
        before = env.expert_action()  # (2,) heading the expert wanted just before the push
        d.qpos[0] -= math.copysign(self.push_dx, d.qpos[0])
        import mujoco

        mujoco.mj_forward(env.model, d)
        after = env.expert_action()
        rec.update(push_step=t, theta_before=_angle(before), theta_after=_angle(after))
        return common.obstacle_obs(env)


def _angle(v) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def reaction_lag(actions: np.ndarray, rec: dict, window: int) -> int | None:
    """Steps after the push until the executed heading is nearer the post-push expert heading; None = censored.

    Args:
        actions: (T, 2) executed actions; ``actions[push_step + 1]`` is the first one chosen after the push.
    """
    start = rec["push_step"] + 1
    for j, a in enumerate(actions[start : start + window]):
        phi = _angle(a)
        if abs(_wrap(phi - rec["theta_after"])) < abs(_wrap(phi - rec["theta_before"])):
            return j
    return None


def mean_ci(values) -> dict | None:
    """Mean with a normal-approximation 95% interval over episodes (None for no values)."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) == 0:
        return None
    se = float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else float("nan")
    return {"mean": float(v.mean()), "low": float(v.mean() - 1.96 * se), "high": float(v.mean() + 1.96 * se),
            "n": len(v)}  # fmt: skip


def evaluate_setting(policy, pre, post, cfg: EnsemblingConfig, mode: str, m: float | None) -> dict:
    """Run the pushed episodes with ``execution_mode=mode`` (and decay ``m``); lag, smoothness, success."""
    policy.config.execution_mode = mode
    if m is not None:
        policy.config.temporal_ensemble_coeff = m
    hook = Push(cfg.push_y, cfg.push_dx)
    label = f"m={m:g}" if m is not None else mode
    eps = common.obstacle_rollouts(policy, pre, post, episodes=cfg.eval_episodes, seed=cfg.eval_seed,
                                   desc=f"eval {label}", on_step=hook)  # fmt: skip
    lags, censored, jerk_pre, jerk_all, pushed = [], 0, [], [], 0
    for ep, rec in zip(eps, hook.records, strict=True):
        a = np.asarray(ep["actions"])  # (T, 2)
        da = np.linalg.norm(np.diff(a, axis=0), axis=1)  # (T - 1,)
        if len(da):
            jerk_all.append(float(da.mean()))
        if rec["push_step"] is None:
            continue
        pushed += 1
        if rec["push_step"] >= 1:
            jerk_pre.append(float(da[: rec["push_step"]].mean()))
        lag = reaction_lag(a, rec, cfg.lag_window)
        if lag is None:
            censored += 1
        else:
            lags.append(lag)
    summary = common.summarize_obstacle(eps)
    return {
        "label": label,
        "execution_mode": mode,
        "m": m,
        "pushed": pushed,
        "censored": censored,
        "lag_steps": mean_ci(lags),
        "lags": lags,
        "smoothness_before_push": mean_ci(jerk_pre),
        "smoothness_episode": mean_ci(jerk_all),
        "success": summary["success"],
        "collision": summary["collision"],
    }


def run(cfg: EnsemblingConfig) -> dict:
    """Run the experiment; write the report, JSON and plot under ``cfg.out``; return the report dict."""
    out = Path(cfg.out)
    with tempfile.TemporaryDirectory(prefix="exp_ensembling_") as tmp:
        root = common.record_obstacle(Path(tmp) / "demos", cfg.demos, cfg.seed)
        pcfg = common.rh_config()
        meta, full, pre, post = common.load_for_policy(pcfg, root)
    policy, train_s = common.train_rh_diffusion(pcfg, meta, full, steps=cfg.train_steps, seed=cfg.seed)
    settings = [evaluate_setting(policy, pre, post, cfg, "temporal_ensemble", m) for m in cfg.decays]
    reference = evaluate_setting(policy, pre, post, cfg, "receding_horizon", None)
    data = {
        "config": dataclasses.asdict(cfg),
        "train_seconds": train_s,
        "settings": settings,
        "receding_horizon": reference,
    }
    data["verdict"] = [
        f"{s['label']}: lag {_fmt(s['lag_steps'], 2)} steps, mean |da| {_fmt(s['smoothness_before_push'], 4)}"
        for s in [*settings, reference]
    ]
    out.mkdir(parents=True, exist_ok=True)
    png = out / "ensembling.png"
    plot(data, png)
    data["plot"] = str(png)
    data.update(common.write_report(out, "ensembling", _markdown(cfg, data), data))
    return data


def _fmt(ci: dict | None, digits: int) -> str:
    if ci is None:
        return "-"
    return f"{ci['mean']:.{digits}f} [{ci['low']:.{digits}f}, {ci['high']:.{digits}f}]"


def plot(d: dict, path: Path) -> None:
    """Two panels against m: reaction lag and mean |delta a|, with 95% intervals; receding horizon as a line."""
    plt = common.pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    s = d["settings"]
    xs = np.arange(len(s))
    for ax, key, ylabel in ((ax1, "lag_steps", "reaction lag (steps)"),
                            (ax2, "smoothness_before_push", "mean |a_t - a_(t-1)| before the push")):  # fmt: skip
        y = [np.nan if c[key] is None else c[key]["mean"] for c in s]
        lo = [0 if c[key] is None else c[key]["mean"] - c[key]["low"] for c in s]
        hi = [0 if c[key] is None else c[key]["high"] - c[key]["mean"] for c in s]
        ax.errorbar(xs, y, yerr=[lo, hi], fmt="o-", capsize=4, color="tab:blue", label="temporal ensemble")
        ref = d["receding_horizon"][key]
        if ref is not None:
            ax.axhline(ref["mean"], color="tab:gray", ls="--", label="receding horizon (Ta=8)")
        ax.set_xticks(xs, [f"{c['m']:g}" for c in s])
        ax.set_xlabel("decay m (weights exp(-m * age))")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    ax1.set_title("reaction to a sideways push")
    ax2.set_title("smoothness")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(cfg: EnsemblingConfig, d: dict) -> str:
    rows = []
    for s in [*d["settings"], d["receding_horizon"]]:
        rows.append(
            f"| {s['label']} | {_fmt(s['lag_steps'], 2)} | {s['censored']} / {s['pushed']} | "
            f"{_fmt(s['smoothness_before_push'], 4)} | {_fmt(s['smoothness_episode'], 4)} | "
            f"{common.fmt_ci(s['success'])} |"
        )
    return "\n".join(
        [
            "# Experiment: temporal ensembling (Obstacle-v0, sideways push)",
            "",
            f"One rh_diffusion policy ({cfg.demos} demos, {cfg.train_steps} steps, trained in "
            f"{d['train_seconds']:.0f} s), {cfg.eval_episodes} episodes per setting (seeds {cfg.eval_seed}..). "
            f"Push: at the first step with y >= {cfg.push_y} the puck moves {cfg.push_dx} m towards x = 0.",
            "",
            "| setting | reaction lag, steps (95% CI) | censored / pushed | mean abs(da) before push | "
            "mean abs(da) episode | success (Wilson) |",
            "|---|---|---|---|---|---|",
            *rows,
            "",
            "Lag: steps after the push until the executed heading is nearer the expert's new heading than its old one. "
            "abs(da): mean Euclidean change of the action between consecutive steps (m/s).",
            "",
            "![ensembling](ensembling.png)",
            "",
        ]
    )
