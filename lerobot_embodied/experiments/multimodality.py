"""``lerobot experiment multimodality``: an MSE policy averages the two detours into a collision; rh_diffusion
samples one of them.

On ``Obstacle-v0`` the scripted expert goes around the block on the left or the right (1/2 each, per episode), so
the demonstrations are bimodal and the mean of the two modes drives into the block. Both policies are trained in
process on the same demos, with the same batches, steps and optimizer:

- ``rh_diffusion`` (the suite's policy, default config: To=2, H=16, Ta=8);
- an MSE baseline of similar size: an MLP from the flattened (To, Ds + De) observation history to the (H, A) chunk,
  executed the same way (Ta actions, then re-plan).

Both run on the same seeded evaluation episodes. Reported: collision and success rates with Wilson intervals, the
share of left detours among episodes that passed the block, Fisher's exact test on collisions.
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass
from pathlib import Path

import torch
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE
from torch import nn

from lerobot_embodied.experiments import common


@dataclass
class MultimodalityConfig:
    """Options of ``lerobot experiment multimodality``."""

    # Scripted bimodal demos (episode seeds seed..seed+demos-1).
    demos: int = 50
    # Optimizer steps for each policy (batch 64, lr 1e-3, AdamW, cosine).
    train_steps: int = 2000
    # Evaluation episodes per policy (seeds eval_seed..).
    eval_episodes: int = 50
    seed: int = 0
    eval_seed: int = 10_000
    # Hidden width of the MSE baseline's 3 hidden layers (384 ~ rh_diffusion's parameter count).
    mse_width: int = 384
    # Output folder (report.md, report.json, multimodality.png).
    out: str = "experiment_out/multimodality"


class MseChunkPolicy(nn.Module):
    """MSE baseline: MLP on the flattened (To, Ds + De) history -> (H, A) chunk; executes Ta actions, re-plans.

    Args:
        cfg: the rh_diffusion config whose ``n_obs_steps`` (To), ``horizon`` (H), ``n_action_steps`` (Ta) it uses.
        in_dim: Ds + De, the per-step observation width.
        action_dim: A.
        width: hidden width of the 3 hidden layers.
    """

    def __init__(self, cfg, in_dim: int, action_dim: int, width: int = 384):
        super().__init__()
        self.cfg, self.action_dim = cfg, action_dim
        self.net = nn.Sequential(
            nn.Linear(in_dim * cfg.n_obs_steps, width), nn.Mish(), nn.Linear(width, width), nn.Mish(),
            nn.Linear(width, width), nn.Mish(), nn.Linear(width, cfg.horizon * action_dim),
        )  # fmt: skip
        self.reset()

    def reset(self) -> None:
        """Clear the observation history and the action queue."""
        self.history: list[torch.Tensor] = []
        self.queue: list[torch.Tensor] = []

    def chunk(self, obs: torch.Tensor) -> torch.Tensor:
        """(B, To, D) normalized observations -> (B, H, A) normalized actions."""
        return self.net(obs.flatten(1)).view(obs.shape[0], self.cfg.horizon, self.action_dim)

    @torch.no_grad()
    def select_action(self, batch: dict) -> torch.Tensor:
        """One (B, A) action from (B, D) observations; re-plans every Ta steps like receding horizon."""
        x = torch.cat([batch[OBS_STATE], batch[OBS_ENV_STATE]], dim=-1)  # (B, D)
        self.history = [*(self.history or [x] * self.cfg.n_obs_steps)[1:], x]
        if not self.queue:
            plan = self.chunk(torch.stack(self.history, dim=1))  # (B, H, A)
            self.queue = list(plan[:, : self.cfg.n_action_steps].unbind(1))
        return self.queue.pop(0)


def train_mse(cfg, full: dict, *, width: int, steps: int, seed: int):
    """Train the MSE chunk baseline on ``full`` (same batches and schedule as rh_diffusion); (policy, seconds)."""
    torch.manual_seed(seed)  # weight init
    in_dim = full[OBS_STATE].shape[-1] + full[OBS_ENV_STATE].shape[-1]
    mse = MseChunkPolicy(cfg, in_dim, full[ACTION].shape[-1], width)

    def loss(b, g):
        obs = torch.cat([b[OBS_STATE], b[OBS_ENV_STATE]], dim=-1)  # (B, To, D)
        return nn.functional.mse_loss(mse.chunk(obs), b[ACTION])

    seconds = common.fit(mse, mse.parameters(), loss, full, steps=steps, lr=1e-3, seed=seed, desc="mse")
    return mse, seconds


def run(cfg: MultimodalityConfig) -> dict:
    """Run the experiment; write the report, JSON and plot under ``cfg.out``; return the report dict."""
    from lerobot_embodied_eval.two_arm import fisher_test

    out = Path(cfg.out)
    with tempfile.TemporaryDirectory(prefix="exp_multimodality_") as tmp:
        root = common.record_obstacle(Path(tmp) / "demos", cfg.demos, cfg.seed)
        pcfg = common.rh_config()
        meta, full, pre, post = common.load_for_policy(pcfg, root)
    rh, rh_s = common.train_rh_diffusion(pcfg, meta, full, steps=cfg.train_steps, seed=cfg.seed)
    mse, mse_s = train_mse(pcfg, full, width=cfg.mse_width, steps=cfg.train_steps, seed=cfg.seed)
    n_rh = sum(p.numel() for p in rh.get_optim_params())
    n_mse = sum(p.numel() for p in mse.parameters())
    arms = {}
    for name, pol in (("rh_diffusion", rh), ("mse", mse)):
        eps = common.obstacle_rollouts(
            pol, pre, post, episodes=cfg.eval_episodes, seed=cfg.eval_seed, desc=f"eval {name}"
        )
        arms[name] = common.summarize_obstacle(eps)
    n = cfg.eval_episodes
    fisher = fisher_test(
        arms["mse"]["collision"]["k"], n, arms["rh_diffusion"]["collision"]["k"], n, alternative="greater"
    )
    data = {
        "config": dataclasses.asdict(cfg),
        "parameters": {"rh_diffusion": n_rh, "mse": n_mse},
        "train_seconds": {"rh_diffusion": rh_s, "mse": mse_s},
        "arms": arms,
        "fisher_collision_mse_greater": fisher.to_dict(),
    }
    data["verdict"] = [
        f"{name}: collision {common.fmt_ci(a['collision'])}, success {common.fmt_ci(a['success'])}, "
        f"left/right detours {a['left']}/{a['right']}"
        for name, a in arms.items()
    ] + [f"Fisher exact, MSE collides more often: p = {fisher.pvalue:.3g}"]
    png = out / "multimodality.png"
    out.mkdir(parents=True, exist_ok=True)
    plot(arms, png)
    data["plot"] = str(png)
    md = _markdown(cfg, data)
    data.update(common.write_report(out, "multimodality", md, data))
    return data


def plot(arms: dict, path: Path) -> None:
    """Two panels: collision/success rate with Wilson intervals per policy; stacked share of each detour."""
    plt = common.pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    names = list(arms)
    for j, metric in enumerate(("collision", "success")):
        for i, name in enumerate(names):
            ci = arms[name][metric]
            x = i + (j - 0.5) * 0.3
            ax1.errorbar(x, ci["rate"], yerr=[[ci["rate"] - ci["low"]], [ci["high"] - ci["rate"]]], fmt="o",
                         color=("tab:red", "tab:green")[j], capsize=4, label=metric if i == 0 else None)  # fmt: skip
    ax1.set_xticks(range(len(names)), names)
    ax1.set_ylim(-0.05, 1.05)
    ax1.set_ylabel("rate (95% Wilson)")
    ax1.legend(loc="center")
    ax1.set_title("collision and success")
    for i, name in enumerate(names):
        a = arms[name]
        n = a["episodes"]
        none = n - a["left"] - a["right"]
        bottom = 0.0
        for count, label, color in ((a["left"], "left", "tab:blue"), (a["right"], "right", "tab:orange"),
                                    (none, "no detour", "tab:gray")):  # fmt: skip
            ax2.bar(i, count / n, bottom=bottom, color=color, label=label if i == 0 else None)
            bottom += count / n
    ax2.set_xticks(range(len(names)), names)
    ax2.set_ylabel("share of episodes")
    ax2.set_title("which side the puck passed the block")
    ax2.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(cfg: MultimodalityConfig, d: dict) -> str:
    rows = []
    for name, a in d["arms"].items():
        share = common.fmt_ci(a["left_share"]) if a["left_share"] else "-"
        rows.append(
            f"| {name} | {d['parameters'][name]:,} | {common.fmt_ci(a['collision'])} | "
            f"{common.fmt_ci(a['success'])} | {a['left']} / {a['right']} | {share} |"
        )
    f = d["fisher_collision_mse_greater"]
    return "\n".join(
        [
            "# Experiment: multimodality (Obstacle-v0)",
            "",
            f"{cfg.demos} bimodal scripted demos (seeds {cfg.seed}..), {cfg.train_steps} training steps each "
            f"(batch 64, lr 1e-3), {cfg.eval_episodes} evaluation episodes each (seeds {cfg.eval_seed}..).",
            "",
            "| policy | parameters | collision (95% Wilson) | success | left / right detours | left share |",
            "|---|---|---|---|---|---|",
            *rows,
            "",
            f"Fisher exact test, MSE collides more often than rh_diffusion (one-sided): p = {f['pvalue']:.3g}.",
            f"Training time: rh_diffusion {d['train_seconds']['rh_diffusion']:.0f} s, "
            f"MSE {d['train_seconds']['mse']:.0f} s.",
            "",
            "![multimodality](multimodality.png)",
            "",
        ]
    )
