"""``lerobot experiment randomization``: does training under randomized friction trade peak success for a bounded
worst case? The suite's own run (``docs/notes/bench-findings.md``, randomization) does not reproduce that claim.

Two ``rh_diffusion`` policies are trained on scripted ``Obstacle-v0`` demos that differ only in the floor/puck
friction of the demo episodes: ``nominal`` (the model's own coefficient, 1.0) and ``randomized`` (the env's
``randomize.friction=[low, high]``, a coefficient drawn per episode from the reset seed, the same as
``--env.randomize.friction=[low,high]`` on the command line). Friction changes how fast the velocity-servoed puck
actually moves for a commanded velocity (the scripted expert, closed-loop, solves every coefficient in the default
sweep), so a policy that learned the nominal speed meets states it has not seen.

Both are evaluated on the same seeded episodes at each coefficient of a sweep. Reported per policy and coefficient:
success with Wilson intervals; per policy the peak (best coefficient) and the worst case (lowest success, and the
upper end of its interval) over the sweep.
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
class RandomizationExperimentConfig:
    """Options of ``lerobot experiment randomization``."""

    # Scripted demos per policy (episode seeds seed..seed+demos-1) and training steps (batch 64, lr 1e-3).
    demos: int = 50
    train_steps: int = 1500
    # Friction range [low, high] of the randomized policy's demos.
    train_friction: tuple[float, ...] = (0.1, 8.0)
    # Friction coefficients of the evaluation sweep.
    eval_frictions: tuple[float, ...] = (0.05, 0.2, 1.0, 3.0, 6.0, 10.0)
    # Evaluation episodes per policy and coefficient (the same seeds eval_seed.. everywhere).
    eval_episodes: int = 20
    seed: int = 0
    eval_seed: int = 30_000
    # Output folder (report.md, report.json, randomization.png).
    out: str = "experiment_out/randomization"

    def __post_init__(self):
        self.train_friction = tuple(float(f) for f in self.train_friction)
        self.eval_frictions = tuple(float(f) for f in self.eval_frictions)
        lo_hi = self.train_friction
        if len(lo_hi) != 2 or not all(math.isfinite(f) for f in lo_hi) or not 0 < lo_hi[0] <= lo_hi[1]:
            raise CliError(
                f"train_friction={list(self.train_friction)!r}: give [low, high] with 0 < low <= high, "
                "e.g. train_friction=[0.1,8]."
            )
        if not self.eval_frictions or any(not math.isfinite(f) or f <= 0 for f in self.eval_frictions):
            raise CliError(
                f"eval_frictions={list(self.eval_frictions)!r}: give one or more coefficients > 0, "
                "e.g. eval_frictions=[0.1,1,5]."
            )
        for name in ("demos", "train_steps", "eval_episodes"):
            if int(getattr(self, name)) < 1:
                raise CliError(f"{name}={getattr(self, name)!r}: must be >= 1.")


def expert_sweep(cfg: RandomizationExperimentConfig) -> list[dict]:
    """The scripted (closed-loop, privileged) expert on the same seeds at every coefficient: is each solvable?"""
    from lerobot_env_embodied.obstacle import DEFAULT_EPISODE_LENGTH, ObstacleTaskEnv

    out = []
    for f in cfg.eval_frictions:
        env = ObstacleTaskEnv(randomize={"friction": [f, f]})
        wins = 0
        try:
            for ep in range(cfg.eval_episodes):
                env.reset(seed=cfg.eval_seed + ep)
                for _ in range(DEFAULT_EPISODE_LENGTH):
                    _, _, terminated, _, info = env.step(env.expert_action())
                    if terminated:
                        break
                wins += bool(info["is_success"])
        finally:
            env.close()
        out.append({"friction": f, "success": common.wilson(wins, cfg.eval_episodes)})
    return out


def run(cfg: RandomizationExperimentConfig) -> dict:
    """Run the experiment; write the report, JSON and plot under ``cfg.out``; return the report dict."""
    out = Path(cfg.out)
    arms: dict[str, dict] = {}
    for name, friction in (("nominal", None), ("randomized", cfg.train_friction)):
        with tempfile.TemporaryDirectory(prefix=f"exp_randomization_{name}_") as tmp:
            root = common.record_obstacle(Path(tmp) / "demos", cfg.demos, cfg.seed, friction=friction)
            pcfg = common.rh_config()
            meta, full, pre, post = common.load_for_policy(pcfg, root)
        policy, train_s = common.train_rh_diffusion(pcfg, meta, full, steps=cfg.train_steps, seed=cfg.seed,
                                                    desc=f"rh_diffusion {name}")  # fmt: skip
        sweep = []
        for f in cfg.eval_frictions:
            eps = common.obstacle_rollouts(policy, pre, post, episodes=cfg.eval_episodes, seed=cfg.eval_seed,
                                           friction=f, desc=f"eval {name} friction={f:g}")  # fmt: skip
            s = common.summarize_obstacle(eps)
            sweep.append({"friction": f, "success": s["success"], "collision": s["collision"],
                          "mean_steps": float(np.mean([e["steps"] for e in eps]))})  # fmt: skip
        rates = [p["success"]["rate"] for p in sweep]
        best, worst = int(np.argmax(rates)), int(np.argmin(rates))
        arms[name] = {
            "train_friction": None if friction is None else list(friction),
            "train_seconds": train_s,
            "sweep": sweep,
            "peak": {"friction": sweep[best]["friction"], **sweep[best]["success"]},
            "worst": {"friction": sweep[worst]["friction"], **sweep[worst]["success"]},
            "mean_success": float(np.mean(rates)),
        }
    data = {"config": dataclasses.asdict(cfg), "arms": arms, "expert": expert_sweep(cfg)}
    data["verdict"] = [
        f"{name}: peak {common.fmt_ci(a['peak'])} at friction {a['peak']['friction']:g}, "
        f"worst {common.fmt_ci(a['worst'])} at friction {a['worst']['friction']:g}"
        for name, a in arms.items()
    ]
    out.mkdir(parents=True, exist_ok=True)
    png = out / "randomization.png"
    plot(data, png)
    data["plot"] = str(png)
    data.update(common.write_report(out, "randomization", _markdown(cfg, data), data))
    return data


def plot(d: dict, path: Path) -> None:
    """Success against friction (log x) with Wilson intervals, one line per policy; the training range shaded."""
    plt = common.pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    lo, hi = d["config"]["train_friction"]
    ax.axvspan(lo, hi, color="tab:orange", alpha=0.08, label="randomized training range")
    ax.axvline(1.0, color="tab:blue", ls=":", alpha=0.6, label="nominal friction")
    for j, (name, color) in enumerate((("nominal", "tab:blue"), ("randomized", "tab:orange"))):
        sweep = d["arms"][name]["sweep"]
        f = np.array([p["friction"] for p in sweep]) * (1.0 + 0.03 * (j - 0.5))  # small offset: bars visible
        r = np.array([p["success"]["rate"] for p in sweep])
        err = [
            r - np.array([p["success"]["low"] for p in sweep]),
            np.array([p["success"]["high"] for p in sweep]) - r,
        ]
        ax.errorbar(f, r, yerr=err, fmt="o-", capsize=3, color=color, label=f"trained {name}")
    ef = [p["friction"] for p in d["expert"]]
    ax.plot(
        ef,
        [p["success"]["rate"] for p in d["expert"]],
        "s--",
        color="tab:gray",
        ms=4,
        label="scripted expert",
    )
    ax.set_xscale("log")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("friction coefficient at evaluation")
    ax.set_ylabel("success (95% Wilson)")
    ax.set_title("friction sweep: nominal vs randomized training")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(cfg: RandomizationExperimentConfig, d: dict) -> str:
    header = "| friction | " + " | ".join(f"{n} success (Wilson)" for n in d["arms"]) + " | scripted expert |"
    rows = []
    for i, f in enumerate(cfg.eval_frictions):
        cells = [common.fmt_ci(a["sweep"][i]["success"]) for a in d["arms"].values()]
        cells.append(common.fmt_ci(d["expert"][i]["success"]))
        rows.append(f"| {f:g} | " + " | ".join(cells) + " |")
    summary = []
    for name, a in d["arms"].items():
        summary.append(
            f"| {name} | {'nominal (1.0)' if a['train_friction'] is None else a['train_friction']} | "
            f"{common.fmt_ci(a['peak'])} at {a['peak']['friction']:g} | "
            f"{common.fmt_ci(a['worst'])} at {a['worst']['friction']:g} | {a['mean_success']:.3f} |"
        )
    return "\n".join(
        [
            "# Experiment: friction randomization (Obstacle-v0)",
            "",
            f"Two rh_diffusion policies, {cfg.demos} demos and {cfg.train_steps} steps each; "
            f"{cfg.eval_episodes} episodes per policy and coefficient (seeds {cfg.eval_seed}..).",
            "",
            header,
            "|---|" + "---|" * (len(d["arms"]) + 1),
            *rows,
            "",
            "| policy | training friction | peak | worst case | mean over the sweep |",
            "|---|---|---|---|---|",
            *summary,
            "",
            "![randomization](randomization.png)",
            "",
        ]
    )
