"""Diagnostic probe (not part of ``make bench``): can the FetchReach goal be read from the camera image tok_vla sees?

    python bench/tok_vla_goal_probe.py [--image-size 32 64] [--episodes 300] [--heldout-episodes 40]
        [--steps 2000] [--seeds 0 1 2] [--work DIR] [--checkpoint CKPT_32 CKPT_64] [--json r.json]
        [--write-results] [--from-json r.json [r2.json ...]]   # the last: re-render saved runs, no training

The multi-task tok_vla (``bench/tok_vla.py --multitask``) gives the same first FetchReach action for every goal, and
the goal (the red target, about one pixel at 32 px) is visible only in the camera image. This probe asks whether the
goal position can be regressed from that image alone, by direct supervision (an easier problem than learning it
through action tokens):

- ``tower-mean``: tok_vla's tiny vision tower, exactly as ``build_tiny_backbone`` builds it for the multi-task bench
  (SigLIP, width 32, 1 layer, patch ``size / 4`` = 16 image tokens, + the PaliGemma projector to width 64; random
  init seeded by ``tiny_seed``), mean over the image tokens, a linear head to the goal (3,); trained end to end.
- ``tower-flat``: the same tower with the tokens concatenated before the linear head (the decoder in the VLA sees
  every token, not their mean).
- ``cnn``: a small CNN (3 conv layers, 16-32 channels, with max-pooling, then a 2-layer MLP head on the flattened
  map; the first conv strided to a 32 x 32 map at 64 px): a reference for "is the goal in the pixels at this
  resolution".
- ``mean``: predict the training mean (the trivial baseline).
- with ``--checkpoint`` (a policy saved by ``bench/tok_vla.py --multitask --save``): ridge readouts (alpha by
  5-fold CV over training episodes) from the FROZEN tokens of that policy's trained vision tower (``trained-*``) and
  of the same tower at its random init (``init-*``, same ``tiny_seed``): did the multi-task training put the goal
  into the image tokens?

Data: ``--episodes`` scripted FetchReach-v4 demos per image size, recorded with ``bench/tok_vla.py``'s
``record_task`` under the same names and seed as ``run_multitask`` (so ``--work /tmp/mt/w`` reuses its recordings);
the goal label is the recorded ``observation.environment_state`` (FetchReach: the goal xyz, constant in an
episode). Episodes ``0 .. N - heldout - 1`` train, the last ``--heldout-episodes`` are held out. Each readout is
trained on the first frame of every training episode (``first``: the gripper is at its fixed start pose, so the
images differ only by the goal) and on all frames (``all``: 50x more images, but later frames also show the gripper
at the goal, and the gripper occludes the target). Every model is evaluated on the held-out first frames (the clean
test) and on all held-out frames. Targets are standardized by the training mean / std, MSE, AdamW with OneCycle,
``--steps`` steps of batch ``--batch-size``, one seed per run (init and batch order), mean over ``--seeds``.
Reported: mean absolute error per axis in cm and R^2 per axis (1 - SSE / SS of the held-out goals around their mean).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

import numpy as np
import torch
from torch import nn

if str(Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
from tok_vla import MT_SECTION, RESULTS, record_task

TASK = "FetchReach-v4"
SUBSECTION = "### goal readout from pixels (diagnostic)"
READOUTS = ("mean", "tower-mean", "tower-flat", "cnn")
AXES = ("x", "y", "z")


def load_goal_frames(root: Path) -> dict:
    """Every frame of a recorded FetchReach dataset at root.

    Returns: image uint8 (N, 3, S, S), goal float32 (N, 3) in metres (the first three entries of the
    recorded ``observation.environment_state``: the goal in either Fetch layout), episode int64 (N,), frame int64 (N,) (index within its episode).
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.utils.constants import OBS_ENV_STATE, OBS_IMAGE

    ds = LeRobotDataset("local/fetch_mt", root=root)
    shape = tuple(ds.meta.features.get(OBS_ENV_STATE, {}).get("shape", ()))
    if shape not in ((3,), (6,)):
        raise ValueError(
            f"{root}: {OBS_ENV_STATE} has shape {shape}, expected FetchReach's (6,) (goal, goal - gripper; the "
            "relative layout) or (3,) (goal; the world layout). Record FetchReach-v4 (pixels_agent_pos) demos for "
            "this probe."
        )
    loader = torch.utils.data.DataLoader(ds, batch_size=256, shuffle=False)
    images, goals, episodes, frames = [], [], [], []
    for b in loader:
        images.append((b[OBS_IMAGE] * 255).round().to(torch.uint8))
        goals.append(b[OBS_ENV_STATE][:, :3].float())  # the goal leads in both layouts
        episodes.append(b["episode_index"].long())
        frames.append(b["frame_index"].long())
    return {
        "image": torch.cat(images),  # (N, 3, S, S) uint8
        "goal": torch.cat(goals),  # (N, 3) metres
        "episode": torch.cat(episodes),  # (N,)
        "frame": torch.cat(frames),  # (N,)
    }


def split(data: dict, heldout_episodes: int) -> dict:
    """Frame indices (long tensors): ``train_first``, ``train_all``, ``heldout_first``, ``heldout_all``.

    The last ``heldout_episodes`` episodes (by index) are held out; ``first`` is frame 0 of each episode.
    """
    eps = torch.unique(data["episode"])  # sorted
    if not 0 < heldout_episodes < len(eps):
        raise ValueError(
            f"heldout_episodes={heldout_episodes} must be in [1, {len(eps) - 1}] for {len(eps)} recorded episodes; "
            "record more episodes (--episodes) or hold out fewer."
        )
    held = torch.isin(data["episode"], eps[-heldout_episodes:])
    first = data["frame"] == 0
    return {
        "train_first": torch.nonzero(~held & first).squeeze(1),
        "train_all": torch.nonzero(~held).squeeze(1),
        "heldout_first": torch.nonzero(held & first).squeeze(1),
        "heldout_all": torch.nonzero(held).squeeze(1),
    }


class TowerRegressor(nn.Module):
    """tok_vla's tiny vision tower + projector (``build_tiny_backbone``) -> mean or flattened tokens -> linear (3,).

    ``tiny`` are TokVLAConfig ``tiny_*`` overrides (defaults: those of the multi-task bench). Input: images (B, 3, S, S)
    in [0, 1], normalized the way the tiny PaliGemma processor does (its image mean / std). Output: (B, 3).
    """

    def __init__(self, image_size: int, patch_size: int, seed: int, pool: str = "mean", **tiny):
        super().__init__()
        from lerobot_policy_tok_vla.backbone_tok_vla import build_tiny_backbone
        from lerobot_policy_tok_vla.configuration_tok_vla import TokVLAConfig

        if pool not in ("mean", "flat"):
            raise ValueError(f"pool={pool!r}; use 'mean' or 'flat'.")
        cfg = TokVLAConfig(
            device="cpu",
            push_to_hub=False,
            tiny_image_size=image_size,
            tiny_patch_size=patch_size,
            tiny_seed=seed,
            **tiny,
        )
        vlm, processor = build_tiny_backbone(cfg, ["move the gripper to the red target"], 1)
        self.tower = vlm.model.vision_tower  # SiglipVisionModel
        self.proj = vlm.model.multi_modal_projector  # Linear(vision width -> Gemma width)
        ip = processor.image_processor
        self.register_buffer("mean", torch.tensor(ip.image_mean).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(ip.image_std).view(1, 3, 1, 1))
        self.pool, self.image_size, self.patch_size, self.seed = pool, image_size, patch_size, seed
        n_tokens = (image_size // patch_size) ** 2
        width = self.proj.linear.out_features
        with torch.random.fork_rng():
            torch.manual_seed(seed)
            self.head = nn.Linear(width if pool == "mean" else width * n_tokens, 3)

    def tokens(self, image: torch.Tensor) -> torch.Tensor:
        """Image tokens (B, N, W) as the Gemma decoder receives them (before PaliGemma's constant scaling)."""
        x = (image - self.mean) / self.std  # (B, 3, S, S)
        return self.proj(self.tower(pixel_values=x).last_hidden_state)  # (B, N, W)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        tokens = self.tokens(image)  # (B, N, W)
        feat = tokens.mean(dim=1) if self.pool == "mean" else tokens.flatten(1)  # (B, W) or (B, N * W)
        return self.head(feat)  # (B, 3)

    @classmethod
    def from_checkpoint(cls, path: Path, pool: str = "mean") -> TowerRegressor:
        """The vision tower + projector (and image normalization) of a saved tok_vla policy with a tiny backbone."""
        from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy

        policy = TokVLAPolicy.from_pretrained(str(path))
        c = policy.config
        if c.vlm_path is not None:
            raise ValueError(f"{path} has vlm_path={c.vlm_path!r}; this probe reads tiny backbones only.")
        model = cls(c.tiny_image_size, c.tiny_patch_size, c.tiny_seed, pool=pool)
        model.tower, model.proj = policy.vlm.model.vision_tower, policy.vlm.model.multi_modal_projector
        ip = policy.processor.image_processor
        model.mean.copy_(torch.tensor(ip.image_mean).view(1, 3, 1, 1))
        model.std.copy_(torch.tensor(ip.image_std).view(1, 3, 1, 1))
        return model.float().eval()


class SmallCNN(nn.Module):
    """Reference readout: 3 conv layers (ReLU; max-pool after the first two) + MLP on the flat map -> (3,).

    The first conv has stride S / 32 (kernel 2 * stride + 1, so it still sees every pixel) and maps any S to a
    32 x 32 map: the same cost at 64 px as at 32 px. Input (B, 3, S, S) in [0, 1], S a multiple of 32. Output (B, 3).
    """

    def __init__(self, image_size: int, seed: int, channels: int = 16):
        super().__init__()
        if image_size % 32:
            raise ValueError(f"image_size={image_size} must be a multiple of 32 for SmallCNN.")
        c, st = channels, image_size // 32
        with torch.random.fork_rng():
            torch.manual_seed(seed)
            self.net = nn.Sequential(
                nn.Conv2d(3, c, 2 * st + 1, stride=st, padding=st), nn.ReLU(), nn.MaxPool2d(2),  # (B, c, 16, 16)
                nn.Conv2d(c, 2 * c, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),  # (B, 2c, 8, 8)
                nn.Conv2d(2 * c, 2 * c, 3, padding=1), nn.ReLU(),
                nn.Flatten(), nn.Linear(2 * c * 8 * 8, 128), nn.ReLU(), nn.Linear(128, 3),
            )  # fmt: skip

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.net(image * 2 - 1)  # (B, 3)


def make_readout(kind: str, image_size: int, patch_size: int, seed: int) -> nn.Module:
    """A fresh readout model (``tower-mean``, ``tower-flat`` or ``cnn``) seeded by `seed`."""
    if kind == "tower-mean":
        return TowerRegressor(image_size, patch_size, seed, pool="mean")
    if kind == "tower-flat":
        return TowerRegressor(image_size, patch_size, seed, pool="flat")
    if kind == "cnn":
        return SmallCNN(image_size, seed)
    raise ValueError(f"readout kind={kind!r}; use one of {READOUTS[1:]}.")


def fit(
    model: nn.Module,
    image: torch.Tensor,
    goal: torch.Tensor,
    steps: int,
    batch_size: int,
    lr: float,
    seed: int,
) -> tuple[nn.Module, dict]:
    """Train `model` to regress standardized `goal` (N, 3) from `image` (N, 3, S, S) uint8; returns (model, info).

    Batches drawn with replacement from a generator seeded by `seed`; AdamW (weight decay 1e-4), OneCycle to `lr`.
    The returned model maps images in [0, 1] to goals in metres (standardization folded in by `predict`).
    """
    mu, sd = goal.mean(0), goal.std(0).clamp_min(1e-6)  # (3,)
    target = (goal - mu) / sd  # (N, 3)
    g = torch.Generator().manual_seed(seed)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    model.train()
    losses = []
    for _ in range(steps):
        idx = torch.randint(0, len(image), (batch_size,), generator=g)
        loss = nn.functional.mse_loss(model(image[idx].float() / 255), target[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        losses.append(loss.item())
    model.eval()
    model.goal_mu, model.goal_sd = mu, sd
    return model, {"loss_first20": float(np.mean(losses[:20])), "loss_last100": float(np.mean(losses[-100:]))}


@torch.no_grad()
def predict(model: nn.Module, image: torch.Tensor, batch_size: int = 512) -> torch.Tensor:
    """Goals (N, 3) in metres from a `fit` model on `image` (N, 3, S, S) uint8."""
    out = [model(image[i : i + batch_size].float() / 255) for i in range(0, len(image), batch_size)]
    return torch.cat(out) * model.goal_sd + model.goal_mu  # (N, 3)


def scores(pred: torch.Tensor, goal: torch.Tensor) -> dict:
    """Mean absolute error per axis in cm and R^2 per axis (against `goal`'s own mean) of `pred` (N, 3) in metres."""
    err = (pred - goal).double()
    ss_tot = ((goal - goal.mean(0)) ** 2).double().sum(0).clamp_min(1e-12)
    return {
        "mae_cm": (100 * err.abs().mean(0)).tolist(),
        "r2": (1 - (err**2).sum(0) / ss_tot).tolist(),
    }


def probe(
    data: dict,
    image_size: int,
    patch_size: int,
    heldout_episodes: int = 40,
    steps: int = 2000,
    batch_size: int = 64,
    lr: float = 1e-3,
    seeds: tuple[int, ...] = (0, 1, 2),
    readouts: tuple[str, ...] = READOUTS,
    train_sets: tuple[str, ...] = ("first", "all"),
    log=print,
) -> dict:
    """Train every readout on every training set with every seed; score on the held-out first / all frames.

    Args:
        data: ``load_goal_frames`` output. image_size / patch_size: the tower's (must match the images).
    Returns: a JSON-able report: ``settings``, ``counts`` (frames per split), ``goal_std_cm`` (held-out first frames,
        per axis), and ``rows``: one per (readout, train set) with ``train`` / ``heldout_first`` / ``heldout_all``
        scores (``mae_cm``, ``r2``: means over seeds; ``mae_cm_per_seed``, ``r2_per_seed``), the loss ends, seconds.
    """
    if data["image"].shape[-1] != image_size:
        raise ValueError(
            f"images are {data['image'].shape[-1]} px but image_size={image_size}; they must match."
        )
    idx = split(data, heldout_episodes)
    img, goal = data["image"], data["goal"]
    train_eval = {}  # training frames scored: at most 2000, evenly spaced
    for k in train_sets:
        tr = idx[f"train_{k}"]
        train_eval[k] = tr[torch.linspace(0, len(tr) - 1, min(2000, len(tr))).long()]
    rows = []
    for readout in readouts:
        for train_set in train_sets:
            tr = idx[f"train_{train_set}"]
            per_seed = {k: [] for k in ("train", "heldout_first", "heldout_all")}
            info, t0 = [], time.perf_counter()
            for seed in seeds if readout != "mean" else seeds[:1]:
                if readout == "mean":
                    mu = goal[tr].mean(0)

                    def pred_of(sel, mu=mu):
                        return mu.expand(len(sel), 3)
                else:
                    model, i = fit(
                        make_readout(readout, image_size, patch_size, seed),
                        img[tr], goal[tr], steps, batch_size, lr, seed,
                    )  # fmt: skip
                    info.append(i)

                    def pred_of(sel, model=model):
                        return predict(model, img[sel])

                evals = {
                    "train": train_eval[train_set],
                    **{k: idx[k] for k in ("heldout_first", "heldout_all")},
                }
                for k, sel in evals.items():
                    per_seed[k].append(scores(pred_of(sel), goal[sel]))
            row = {"readout": readout, "train_set": train_set, "seconds": time.perf_counter() - t0}
            for k, ss in per_seed.items():
                row[k] = {
                    "mae_cm": np.mean([s["mae_cm"] for s in ss], axis=0).tolist(),
                    "r2": np.mean([s["r2"] for s in ss], axis=0).tolist(),
                    "mae_cm_per_seed": [s["mae_cm"] for s in ss],
                    "r2_per_seed": [s["r2"] for s in ss],
                }
            if info:
                row["loss_first20"] = float(np.mean([i["loss_first20"] for i in info]))
                row["loss_last100"] = float(np.mean([i["loss_last100"] for i in info]))
            rows.append(row)
            h = row["heldout_first"]
            log(
                f"{image_size} px {readout:10s} train {train_set:5s}: held-out first-frame MAE cm "
                f"{np.round(h['mae_cm'], 2).tolist()} R2 {np.round(h['r2'], 2).tolist()} ({row['seconds']:.0f} s)"
            )
    hf = goal[idx["heldout_first"]]
    return {
        "settings": {
            "image_size": image_size,
            "patch_size": patch_size,
            "image_tokens": (image_size // patch_size) ** 2,
            "heldout_episodes": heldout_episodes,
            "steps": steps,
            "batch_size": batch_size,
            "lr": lr,
            "seeds": list(seeds),
        },
        "counts": {k: len(v) for k, v in idx.items()},
        "goal_std_cm": (100 * hf.std(0)).tolist(),
        "rows": rows,
    }


def ridge_fit_predict(
    x: torch.Tensor,
    y: torch.Tensor,
    groups: torch.Tensor,
    alphas: tuple[float, ...] = (1e-2, 1e-1, 1, 10, 100, 1e3, 1e4, 1e5),
    folds: int = 5,
):
    """Ridge regression of `y` (N, 3) on features `x` (N, D), alpha by `folds`-fold CV over `groups` (N,) (episodes).

    Features and targets are standardized by their training mean / std; whole groups are held out together (fold of
    a frame: its group's rank mod `folds`). Returns (predict, alpha): predict maps features (M, D) to (M, 3) in
    `y`'s units. Written out (a closed-form solve per alpha and fold) because scikit-learn's RidgeCV / GroupKFold
    is not a dependency of the project and this is the only place that would use it.
    """
    xm, xs = x.mean(0), x.std(0).clamp_min(1e-6)
    ym, ys = y.mean(0), y.std(0).clamp_min(1e-6)
    xz, yz = ((x - xm) / xs).double(), ((y - ym) / ys).double()  # (N, D), (N, 3)
    fold = torch.remainder(torch.unique(groups, return_inverse=True)[1], folds)  # (N,)
    gram = [xz[fold == f].T @ xz[fold == f] for f in range(folds)]  # per fold (D, D)
    cross = [xz[fold == f].T @ yz[fold == f] for f in range(folds)]  # per fold (D, 3)
    g_all, c_all = sum(gram), sum(cross)
    eye = torch.eye(x.shape[1], dtype=torch.float64)
    cv = []
    for alpha in alphas:
        err = 0.0
        for f in range(folds):
            w = torch.linalg.solve(g_all - gram[f] + alpha * eye, c_all - cross[f])  # (D, 3)
            err += float(((xz[fold == f] @ w - yz[fold == f]) ** 2).sum())
        cv.append(err)
    alpha = alphas[int(np.argmin(cv))]
    w = torch.linalg.solve(g_all + alpha * eye, c_all)  # (D, 3)

    def predict_fn(feat: torch.Tensor) -> torch.Tensor:
        return (((feat - xm) / xs).double() @ w).float() * ys + ym  # (M, 3)

    return predict_fn, alpha


@torch.no_grad()
def frozen_probe(
    data: dict,
    towers: dict[str, TowerRegressor],
    heldout_episodes: int = 40,
    train_sets: tuple[str, ...] = ("first", "all"),
    log=print,
) -> list[dict]:
    """Ridge readouts of the goal from FROZEN towers' tokens (mean-pooled and flattened): ``probe`` rows.

    `towers`: name -> tower (e.g. a trained policy's, ``TowerRegressor.from_checkpoint``, and its random init).
    Answers "did this tower's features encode the goal", without training the tower. Deterministic (no seed).
    """
    idx = split(data, heldout_episodes)
    goal = data["goal"]
    rows = []
    for name, tower in towers.items():
        tok = torch.cat(
            [tower.tokens(data["image"][i : i + 512].float() / 255) for i in range(0, len(goal), 512)]
        )
        for pool in ("mean", "flat"):
            feat = tok.mean(dim=1) if pool == "mean" else tok.flatten(1)  # (N, W) or (N, T * W)
            for train_set in train_sets:
                tr = idx[f"train_{train_set}"]
                pred, alpha = ridge_fit_predict(feat[tr], goal[tr], data["episode"][tr])
                row = {
                    "readout": f"{name}-{pool} (frozen, ridge)",
                    "train_set": train_set,
                    "ridge_alpha": alpha,
                }
                sub = tr[torch.linspace(0, len(tr) - 1, min(2000, len(tr))).long()]
                evals = {"train": sub, **{k: idx[k] for k in ("heldout_first", "heldout_all")}}
                for k, sel in evals.items():
                    sc = scores(pred(feat[sel]), goal[sel])
                    row[k] = {**sc, "mae_cm_per_seed": [sc["mae_cm"]], "r2_per_seed": [sc["r2"]]}
                rows.append(row)
                h = row["heldout_first"]
                log(
                    f"{row['readout']:34s} train {train_set:5s}: held-out first-frame MAE cm "
                    f"{np.round(h['mae_cm'], 2).tolist()} R2 {np.round(h['r2'], 2).tolist()} (alpha {alpha})"
                )
    return rows


def _fmt(v: list[float], digits: int) -> str:
    return " / ".join(f"{x:.{digits}f}" for x in v)


def table(reports: list[dict]) -> str:
    """Markdown table of `probe` reports: one line per (image size, readout, training set)."""
    lines = [
        "| camera | readout | trained on | held-out first frames: MAE x / y / z (cm) | R^2 x / y / z | "
        "held-out all frames: MAE (cm) | R^2 | train MAE (cm) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for rep in reports:
        s = rep["settings"]
        for r in rep["rows"]:
            lines.append(
                f"| {s['image_size']} px ({s['image_tokens']} tokens) | {r['readout']} | {r['train_set']} | "
                f"{_fmt(r['heldout_first']['mae_cm'], 1)} | {_fmt(r['heldout_first']['r2'], 2)} | "
                f"{_fmt(r['heldout_all']['mae_cm'], 1)} | {_fmt(r['heldout_all']['r2'], 2)} | "
                f"{_fmt(r['train']['mae_cm'], 1)} |"
            )
    return "\n".join(lines)


def results_text(runs: list[dict]) -> str:
    """The ``### goal readout from pixels (diagnostic)`` subsection for RESULTS.md from ``--json`` run records."""
    lines = [SUBSECTION, ""]
    for run in runs:
        reports = run["reports"]
        s, c = reports[0]["settings"], reports[0]["counts"]
        ckpts = [r["settings"]["checkpoint"] for r in reports if "checkpoint" in r["settings"]]
        lines += [
            f"Command: `{run['command']}` ({run['finished_utc']}; 1 torch thread; {run['seconds'] / 60:.1f} min; "
            f"1-min load {run['load_1min_end']:.1f} at the end). Goal (3,) regressed from the FetchReach-v4 camera "
            f"image alone: {c['train_first']} training episodes ({c['train_all']} frames), {c['heldout_first']} "
            f"held-out episodes ({c['heldout_all']} frames)"
            + (
                f"; trained readouts: {s['steps']} AdamW steps, batch {s['batch_size']}, OneCycle to {s['lr']}, "
                f"means over seeds {s['seeds']}"
                if any(r["readout"] in READOUTS[1:] for rep in reports for r in rep["rows"])
                else ""
            )
            + (f"; frozen towers from {', '.join(f'`{k}`' for k in ckpts)}" if ckpts else "")
            + ". Held-out goal std per axis (cm): "
            + "; ".join(f"{r['settings']['image_size']} px {_fmt(r['goal_std_cm'], 1)}" for r in reports)
            + ".",
            "",
            table(reports),
            "",
        ]
    return "\n".join(lines)


def insert_subsection(text: str, sub: str) -> str:
    """`text` with `sub` replacing an existing SUBSECTION, else appended at the end of the MT_SECTION section."""
    lines = text.splitlines(keepends=True)
    start = next((i for i, ln in enumerate(lines) if ln.rstrip() == SUBSECTION), None)
    if start is None:
        sec = next((i for i, ln in enumerate(lines) if ln.rstrip() == MT_SECTION), None)
        if sec is None:
            raise ValueError(
                f"{RESULTS} has no {MT_SECTION!r} section; run bench/tok_vla.py --multitask first."
            )
        start = end = next((i for i in range(sec + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    else:
        end = next(
            (i for i in range(start + 1, len(lines)) if lines[i].startswith(("## ", "### "))), len(lines)
        )
    head = "".join(lines[:start])
    if head and not head.endswith("\n\n"):
        head = head.rstrip("\n") + "\n\n"
    tail = "".join(lines[end:])
    return head + sub + ("\n" + tail if tail else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", type=Path, default=Path("/tmp/tok_vla_multitask"), help="recordings (reused)")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--heldout-episodes", type=int, default=40)
    ap.add_argument("--image-size", type=int, nargs="+", default=[32])
    ap.add_argument(
        "--patch", type=int, nargs="+", default=None, help="per image size; default size / 4 (16 tokens)"
    )
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--readouts", nargs="+", default=list(READOUTS), choices=list(READOUTS))
    ap.add_argument("--train-sets", nargs="+", default=["first", "all"], choices=["first", "all"])
    ap.add_argument(
        "--json", type=Path, default=None, help="write the run record (reports, command, time) here"
    )
    ap.add_argument(
        "--from-json",
        type=Path,
        nargs="+",
        default=None,
        help="re-render saved --json runs instead of running",
    )
    ap.add_argument(
        "--checkpoint", nargs="+", default=None,
        help="per image size: a saved multi-task tok_vla (--save of bench/tok_vla.py --multitask) whose frozen tower, "
        "and its random init, get ridge readouts too; '-' for none",
    )  # fmt: skip
    ap.add_argument("--write-results", action="store_true")
    a = ap.parse_args(argv)
    if a.from_json is not None:
        runs = [json.loads(p.read_text()) for p in a.from_json]
    else:
        runs = [run_probe(a, argv if argv is not None else sys.argv[1:])]
        if a.json:
            a.json.parent.mkdir(parents=True, exist_ok=True)
            a.json.write_text(json.dumps(runs[0], indent=2) + "\n")
    for run in runs:
        print("\n" + table(run["reports"]))
    if a.write_results:
        RESULTS.write_text(insert_subsection(RESULTS.read_text(), results_text(runs)))
    return 0


def run_probe(a: argparse.Namespace, argv: list[str]) -> dict:
    """Record (or reuse) the demos of every ``--image-size`` and `probe` them; the run record for ``--json``."""
    patches = a.patch or [s // 4 for s in a.image_size]
    if len(patches) != len(a.image_size) or (a.checkpoint and len(a.checkpoint) != len(a.image_size)):
        raise ValueError(
            f"--patch {patches} and --checkpoint {a.checkpoint} must give one value per --image-size {a.image_size}."
        )
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    t0 = time.perf_counter()
    reports = []
    for size, patch in zip(a.image_size, patches, strict=True):
        root = record_task(a.work / f"{TASK}_{a.episodes}ep_{size}px", TASK, a.episodes, seed=0, size=size)
        data = load_goal_frames(root)
        n_eps = len(torch.unique(data["episode"]))
        print(f"{root}: {len(data['goal'])} frames, {n_eps} episodes", flush=True)
        args = (a.heldout_episodes, a.steps, a.batch_size, a.lr, tuple(a.seeds), tuple(a.readouts))
        report = probe(data, size, patch, *args, train_sets=tuple(a.train_sets))
        ckpt = a.checkpoint[len(reports)] if a.checkpoint else "-"
        if ckpt != "-":
            trained = TowerRegressor.from_checkpoint(Path(ckpt))
            c = (trained.image_size, trained.patch_size)
            if c != (size, patch):
                raise ValueError(
                    f"--checkpoint {ckpt} has (image, patch) size {c}, this run ({size}, {patch})."
                )
            towers = {"trained": trained, "init": TowerRegressor(size, patch, trained.seed).eval()}
            report["rows"] += frozen_probe(data, towers, a.heldout_episodes, tuple(a.train_sets))
            report["settings"]["checkpoint"] = ckpt
        reports.append(report)
    return {
        "command": "python bench/tok_vla_goal_probe.py " + " ".join(argv),
        "finished_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_1min_end": os.getloadavg()[0],
        "seconds": time.perf_counter() - t0,
        "reports": reports,
    }


if __name__ == "__main__":
    sys.exit(main())
