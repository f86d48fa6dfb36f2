"""``lerobot experiment compounding``: behaviour cloning's excess cost grows ~T^2 with the horizon, DAgger's ~T.

Ross & Bagnell's argument: a learner that errs with probability eps per step on the expert's state distribution
leaves that distribution, and behaviour cloning (BC), trained only there, does not know how to come back, so it pays
for the rest of the episode: O(eps T^2). DAgger trains on the states the learner itself visits, labelled by the
expert, so it learns the way back and pays O(eps T).

The task (``Lane``, vectorized numpy; its horizon T is a parameter): a lane-keeping chain. At each step a drift
``d_t`` in {-1, 0, +1} (probabilities 1/4, 1/2, 1/4) pushes the lateral offset ``k`` (an integer in [-3, 3]):
``k_{t+1} = clip(k_t + a_t + d_t)``. The expert sees ``d_t`` and steers ``a* = clip(-d_t - k_t, -1, 1)``: it never
leaves the lane and, from off the lane, steers back. The learner sees ``(k_t, z_t)`` with ``z_t = d_t + N(0,
obs_noise^2)``, so even a perfect learner errs with a small probability eps (the Bayes error of reading the drift
from ``z``). The cost is the number of steps spent off the lane (``k != 0``); the expert's cost is 0, and the
excess cost is the learner's cost minus the expert's on the same seeds.

The learner is a small MLP classifier over the three actions (cross-entropy). For each horizon T:

- BC is trained on ``(rounds + 1) * labels_per_round`` expert-labelled states from expert episodes of length T;
- DAgger (in process, the ``lerobot_embodied.dagger`` beta schedule and mixing): round 0 is ``labels_per_round``
  expert states; each round i rolls out the beta_i mixture of expert and learner for ``labels_per_round`` states,
  labels every visited state with the expert, aggregates and retrains from scratch. Same label budget as BC.

Both are evaluated on ``eval_episodes`` seeded episodes of length T. A least-squares fit of log(mean excess cost)
against log(T) gives each method's slope; its 95% interval comes from a bootstrap over evaluation episodes (it holds
the trained learners fixed, so it covers evaluation noise, not training noise). Theory: slope ~2 for BC while
eps*T << 1 (it bends towards 1 as eps*T nears 1, when BC is off the lane most of the time), slope ~1 for DAgger.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from lerobot_embodied.args import CliError
from lerobot_embodied.experiments import common

ACTIONS = np.array([-1, 0, 1], dtype=np.int64)  # class index -> steering action
MAX_OFFSET = 3
DRIFT_PROBS = (0.25, 0.5, 0.25)  # P(d = -1), P(d = 0), P(d = +1)
WOBBLE = 0.25  # the observed lateral position is y = k + U(-WOBBLE, WOBBLE)


@dataclass
class CompoundingConfig:
    """Options of ``lerobot experiment compounding``."""

    # Horizons T (at least 3, increasing); the log-log fit runs over all of them.
    horizons: tuple[int, ...] = (5, 10, 20, 40, 80)
    # Std of the noise on the drift reading z (sets the learner's per-step error eps; 0.18 gives eps ~ 0.004).
    obs_noise: float = 0.18
    # DAgger mixture rounds after round 0 (BC gets the same total number of labels).
    rounds: int = 4
    # Expert labels (visited states) per round.
    labels_per_round: int = 10_000
    # DAgger beta schedule (lerobot_embodied.dagger.schedules spec).
    beta: str = "exp:0.5"
    # Optimizer steps per training run (batch 512, Adam lr 3e-3, cosine) and hidden width of the 2-layer MLP.
    train_steps: int = 1000
    width: int = 64
    # Evaluation episodes per method and horizon; bootstrap resamples for the slope intervals.
    eval_episodes: int = 20_000
    bootstrap: int = 2000
    seed: int = 0
    # Output folder (report.md, report.json, compounding.png).
    out: str = "experiment_out/compounding"

    def __post_init__(self):
        hs = tuple(int(h) for h in self.horizons)
        if len(hs) < 3 or any(h < 1 for h in hs) or list(hs) != sorted(set(hs)):
            raise CliError(
                f"horizons={list(self.horizons)!r}: give at least 3 increasing positive horizons, "
                "e.g. horizons=[5,10,20,40,80]."
            )
        self.horizons = hs
        if not (math.isfinite(self.obs_noise) and self.obs_noise > 0):
            raise CliError(f"obs_noise={self.obs_noise!r}: must be > 0 (e.g. obs_noise=0.18).")
        for name in ("rounds", "labels_per_round", "train_steps", "width", "eval_episodes", "bootstrap"):
            if int(getattr(self, name)) < 1:
                raise CliError(f"{name}={getattr(self, name)!r}: must be >= 1.")
        from lerobot_embodied.dagger.schedules import ScheduleError, parse_schedule

        try:
            parse_schedule(self.beta, rounds=self.rounds).betas(self.rounds)
        except ScheduleError as e:
            raise CliError(f"beta={self.beta!r}: {e}") from None


# --------------------------------------------------------------------------------------------------------------
# The task
# --------------------------------------------------------------------------------------------------------------
def expert_action(k: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The privileged expert: (N,) offsets and (N,) true drifts -> (N,) actions in {-1, 0, 1}."""
    return np.clip(-d - k, -1, 1)


def rollout(
    act,
    horizon: int,
    n: int,
    rng: np.random.Generator,
    obs_noise: float,
    *,
    beta: float = 0.0,
) -> dict[str, np.ndarray]:
    """Run ``n`` Lane episodes of length ``horizon``; the expert acts with probability ``beta`` per step.

    Args:
        act: ``act(obs (N, 2) float32) -> (N,) actions`` (the learner), or None for the pure expert.
        beta: probability that the expert's action is executed at a step (``mix_actions``), else the learner's.

    Returns:
        ``obs`` (N, T, 2) float32 (offset k, drift reading z), ``label`` (N, T) expert actions, ``cost`` (N,)
        steps off the lane.
    """
    from lerobot_embodied.dagger.mixing import mix_actions

    k = np.zeros(n, dtype=np.int64)
    obs = np.empty((n, horizon, 2), dtype=np.float32)
    label = np.empty((n, horizon), dtype=np.int64)
    cost = np.zeros(n, dtype=np.int64)
    for t in range(horizon):
        d = rng.choice(ACTIONS, size=n, p=DRIFT_PROBS)  # (N,)
        z = d + obs_noise * rng.standard_normal(n)
        obs[:, t, 0] = k + rng.uniform(-WOBBLE, WOBBLE, n)  # lateral position y
        obs[:, t, 1] = z
        label[:, t] = expert_action(k, d)
        if act is None or beta >= 1.0:
            a = label[:, t]
        else:
            learner = act(obs[:, t])
            if beta > 0.0:
                a, _ = mix_actions(label[:, t, None], learner[:, None], beta, rng=rng)
                a = a[:, 0].astype(np.int64)
            else:
                a = learner
        k = np.clip(k + a + d, -MAX_OFFSET, MAX_OFFSET)
        cost += k != 0
    return {"obs": obs, "label": label, "cost": cost}


# --------------------------------------------------------------------------------------------------------------
# The learner
# --------------------------------------------------------------------------------------------------------------
class MlpClassifier(nn.Module):
    """(N, 2) observations -> (N, 3) action logits; ``act`` gives the argmax action in {-1, 0, 1}."""

    def __init__(self, width: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(2, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU(),
                                 nn.Linear(width, 3))  # fmt: skip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """(N, 2) float32 -> (N,) int actions."""
        return ACTIONS[self.net(torch.from_numpy(obs)).argmax(-1).numpy()]


def train(obs: np.ndarray, label: np.ndarray, cfg: CompoundingConfig, seed: int, desc: str) -> MlpClassifier:
    """Fit a fresh classifier (weights from ``seed``) on (M, 2) observations and (M,) expert actions."""
    torch.manual_seed(seed)  # weight init
    model = MlpClassifier(cfg.width)
    full = {"obs": torch.from_numpy(obs), "y": torch.from_numpy(label + 1)}  # class index = action + 1
    common.fit(
        model,
        model.parameters(),
        lambda b, g: nn.functional.cross_entropy(model(b["obs"]), b["y"]),
        full,
        steps=cfg.train_steps,
        lr=3e-3,
        batch_size=512,
        seed=seed,
        desc=desc,
        progress=False,
    )
    return model


def _episodes(labels: int, horizon: int) -> int:
    return max(1, math.ceil(labels / horizon))


def run_horizon(cfg: CompoundingConfig, horizon: int, seed: int) -> dict:
    """Train BC and DAgger at one horizon and evaluate both (and the expert) on the same seeded episodes."""
    from lerobot_embodied.dagger.schedules import parse_schedule

    betas = parse_schedule(cfg.beta, rounds=cfg.rounds).betas(cfg.rounds)
    n_round = _episodes(cfg.labels_per_round, horizon)
    # BC: expert demos with the whole label budget.
    demos = rollout(None, horizon, n_round * (cfg.rounds + 1), np.random.default_rng([seed, horizon, 0]),
                    cfg.obs_noise)  # fmt: skip
    bc = train(demos["obs"].reshape(-1, 2), demos["label"].reshape(-1), cfg, seed, f"bc T={horizon}")
    # DAgger: round 0 expert demos, then beta-mixed rollouts labelled by the expert, aggregated.
    data_obs, data_lab = [demos["obs"][:n_round].reshape(-1, 2)], [demos["label"][:n_round].reshape(-1)]
    learner = train(data_obs[0], data_lab[0], cfg, seed, f"dagger T={horizon} r0")
    off_lane_labels = 0
    for i in range(1, cfg.rounds + 1):
        roll = rollout(learner.act, horizon, n_round, np.random.default_rng([seed, horizon, i]), cfg.obs_noise,
                       beta=betas[i])  # fmt: skip
        data_obs.append(roll["obs"].reshape(-1, 2))
        data_lab.append(roll["label"].reshape(-1))
        off_lane_labels += int((np.abs(data_obs[-1][:, 0]) > 0.5).sum())
        learner = train(
            np.concatenate(data_obs), np.concatenate(data_lab), cfg, seed, f"dagger T={horizon} r{i}"
        )
    # Evaluation on common seeds; eps measured on fresh expert states.
    eval_rng = [seed + 1_000_003, horizon]
    out = {
        "horizon": horizon,
        "labels": int(sum(len(x) for x in data_lab)),
        "dagger_off_lane_labels": off_lane_labels,
    }
    probe = rollout(
        None, horizon, _episodes(50_000, horizon), np.random.default_rng([*eval_rng, 99]), cfg.obs_noise
    )
    for name, act in (("expert", None), ("bc", bc.act), ("dagger", learner.act)):
        res = rollout(act, horizon, cfg.eval_episodes, np.random.default_rng(eval_rng), cfg.obs_noise)
        out[name] = {"cost": res["cost"]}
        if act is not None:
            o, y = probe["obs"].reshape(-1, 2), probe["label"].reshape(-1)
            out[name]["eps_on_expert_states"] = float((act(o) != y).mean())
    return out


# --------------------------------------------------------------------------------------------------------------
# Fit and bootstrap
# --------------------------------------------------------------------------------------------------------------
def loglog_fit(horizons, means) -> tuple[float, float]:
    """Least-squares ``log(mean) = slope * log(T) + intercept``; (nan, nan) if any mean is <= 0."""
    means = np.asarray(means, dtype=np.float64)
    if np.any(~np.isfinite(means)) or np.any(means <= 0):
        return float("nan"), float("nan")
    slope, intercept = np.polyfit(np.log(np.asarray(horizons, dtype=np.float64)), np.log(means), 1)
    return float(slope), float(intercept)


def bootstrap_slopes(horizons, costs: list[np.ndarray], b: int, rng: np.random.Generator) -> np.ndarray:
    """Slopes of ``b`` bootstrap fits, resampling the evaluation episodes of each horizon independently.

    Costs are small integers, so one resample of an episode set is a multinomial draw over its cost histogram.
    """
    means = np.empty((b, len(horizons)))
    for j, c in enumerate(costs):
        values, counts = np.unique(c, return_counts=True)
        draws = rng.multinomial(len(c), counts / counts.sum(), size=b)  # (b, V)
        means[:, j] = draws @ values / len(c)
    x = np.log(np.asarray(horizons, dtype=np.float64))
    ok = np.all(means > 0, axis=1)
    slopes = np.full(b, np.nan)
    if ok.any():
        y = np.log(means[ok])  # (b', J)
        xc = x - x.mean()
        slopes[ok] = (y - y.mean(1, keepdims=True)) @ xc / (xc @ xc)
    return slopes


def mean_ci(c: np.ndarray) -> dict:
    """Mean excess cost with a normal 95% interval (n is large)."""
    m, se = float(c.mean()), float(c.std(ddof=1) / math.sqrt(len(c))) if len(c) > 1 else 0.0
    return {"mean": m, "low": m - 1.96 * se, "high": m + 1.96 * se}


def run(cfg: CompoundingConfig) -> dict:
    """Run the experiment; write the report, JSON and plot under ``cfg.out``; return the report dict."""
    from tqdm import tqdm

    out = Path(cfg.out)
    per_h = [run_horizon(cfg, h, cfg.seed) for h in tqdm(cfg.horizons, desc="compounding horizons", unit="T")]
    rng = np.random.default_rng([cfg.seed, 7])
    methods = {}
    for name in ("bc", "dagger"):
        excess = [r[name]["cost"] - r["expert"]["cost"] for r in per_h]  # (n,) per horizon
        means = [float(e.mean()) for e in excess]
        slope, intercept = loglog_fit(cfg.horizons, means)
        boots = bootstrap_slopes(cfg.horizons, excess, cfg.bootstrap, rng)
        finite = boots[np.isfinite(boots)]
        ci = [float(np.percentile(finite, 2.5)), float(np.percentile(finite, 97.5))] if len(finite) else None
        methods[name] = {
            "slope": slope,
            "slope_ci95": ci,
            "bootstrap_valid": len(finite),
            "intercept": intercept,
            "excess_cost": [mean_ci(e) for e in excess],
            "eps_on_expert_states": [r[name]["eps_on_expert_states"] for r in per_h],
        }
    # What BC would pay if it never came back: an error at step t (1..T) costs steps t..T, T - t + 1 of them.
    methods["bc"]["no_recovery_prediction"] = [
        e * h * (h + 1) / 2 for e, h in zip(methods["bc"]["eps_on_expert_states"], cfg.horizons, strict=True)
    ]
    data = {
        "config": dataclasses.asdict(cfg),
        "horizons": list(cfg.horizons),
        "expert_cost": [float(r["expert"]["cost"].mean()) for r in per_h],
        "labels": [r["labels"] for r in per_h],
        "dagger_off_lane_labels": [r["dagger_off_lane_labels"] for r in per_h],
        "methods": methods,
    }
    data["verdict"] = [
        f"{name}: slope {m['slope']:.2f}"
        + (f" [{m['slope_ci95'][0]:.2f}, {m['slope_ci95'][1]:.2f}]" if m["slope_ci95"] else " [no interval]")
        + f" (theory {2 if name == 'bc' else 1})"
        for name, m in methods.items()
    ]
    out.mkdir(parents=True, exist_ok=True)
    png = out / "compounding.png"
    plot(data, png)
    data["plot"] = str(png)
    data.update(common.write_report(out, "compounding", _markdown(cfg, data), data))
    return data


def plot(d: dict, path: Path) -> None:
    """Log-log excess cost against T, with 95% intervals, the fitted lines and slope-1/slope-2 guides."""
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(5.6, 4.2))
    hs = np.asarray(d["horizons"], dtype=np.float64)
    for name, color in (("bc", "tab:red"), ("dagger", "tab:blue")):
        m = d["methods"][name]
        y = np.array([c["mean"] for c in m["excess_cost"]])
        lo = np.array([max(c["low"], 1e-9) for c in m["excess_cost"]])
        hi = np.array([c["high"] for c in m["excess_cost"]])
        label = f"{'BC' if name == 'bc' else 'DAgger'}: slope {m['slope']:.2f}"
        if m["slope_ci95"]:
            label += f" [{m['slope_ci95'][0]:.2f}, {m['slope_ci95'][1]:.2f}]"
        ax.errorbar(hs, np.maximum(y, 1e-9), yerr=[np.maximum(y, 1e-9) - lo, hi - y], fmt="o", color=color,
                    capsize=3, label=label)  # fmt: skip
        if math.isfinite(m["slope"]):
            ax.plot(hs, np.exp(m["intercept"]) * hs ** m["slope"], "-", color=color, alpha=0.7)
    for slope, style in ((1, ":"), (2, "--")):
        anchor = d["methods"]["dagger" if slope == 1 else "bc"]["excess_cost"][0]["mean"]
        if anchor > 0:
            ax.plot(hs, anchor * (hs / hs[0]) ** slope, style, color="gray", label=f"slope {slope} guide")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("horizon T (steps)")
    ax.set_ylabel("excess cost over the expert (steps off lane)")
    ax.set_title("compounding errors: BC vs DAgger")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(cfg: CompoundingConfig, d: dict) -> str:
    rows = []
    for j, h in enumerate(d["horizons"]):
        b, g = d["methods"]["bc"], d["methods"]["dagger"]
        rows.append(
            f"| {h} | {d['labels'][j]:,} | {d['expert_cost'][j]:.3f} | "
            f"{b['excess_cost'][j]['mean']:.4f} [{b['excess_cost'][j]['low']:.4f}, {b['excess_cost'][j]['high']:.4f}] | "
            f"{g['excess_cost'][j]['mean']:.4f} [{g['excess_cost'][j]['low']:.4f}, {g['excess_cost'][j]['high']:.4f}] | "
            f"{b['no_recovery_prediction'][j]:.4f} | "
            f"{b['eps_on_expert_states'][j]:.4f} / {g['eps_on_expert_states'][j]:.4f} | "
            f"{d['dagger_off_lane_labels'][j]:,} |"
        )
    fits = []
    for name, theory in (("bc", 2), ("dagger", 1)):
        m = d["methods"][name]
        ci = f"[{m['slope_ci95'][0]:.2f}, {m['slope_ci95'][1]:.2f}]" if m["slope_ci95"] else "(no interval)"
        fits.append(f"- {name}: slope **{m['slope']:.2f}**, 95% bootstrap interval {ci} (theory: {theory}).")
    return "\n".join(
        [
            "# Experiment: compounding errors (Lane task, horizon T)",
            "",
            f"MLP classifier (width {cfg.width}, {cfg.train_steps} steps), obs_noise {cfg.obs_noise}, "
            f"{cfg.rounds} DAgger rounds after round 0 (beta {cfg.beta}), {cfg.labels_per_round:,} labels per "
            f"round (BC gets the same total), {cfg.eval_episodes:,} evaluation episodes per method and T, "
            f"seed {cfg.seed}. Excess cost = steps off the lane minus the expert's on the same seeds (the expert's "
            "is 0).",
            "",
            "| T | labels | expert cost | BC excess (95% CI) | DAgger excess (95% CI) | BC, no recovery: "
            "eps T(T+1)/2 | eps on expert states BC / DAgger | DAgger off-lane labels |",
            "|---|---|---|---|---|---|---|---|",
            *rows,
            "",
            "Log-log least-squares fit of mean excess cost against T (interval: "
            f"{cfg.bootstrap} bootstrap resamples of the evaluation episodes, learners held fixed):",
            "",
            *fits,
            "",
            "![compounding](compounding.png)",
            "",
        ]
    )
