"""Why does rh_diffusion lag the mlp from pixels? Short offline runs of encoder / history variants (issue 30).

FetchReach-v4 from front + side (64 px) + ``agent_pos``, 100 demos, defaults: the mlp succeeds 99/100 after 5000
steps, rh_diffusion 28/100 (bench/learning_fetchreach_cameras.json). This study trains each variant for a few hundred
steps on the same demos (LeRobot's own ``make_policy`` / processors / optimizer and scheduler presets, the training
step of ``lerobot_train.update_policy``: backward, grad clip, optimizer, scheduler, ``policy.update()``; batches from
the fast path's :class:`~lerobot_embodied.fast_data.InMemoryWindows`) and measures, on demo episodes it did not train
on, instead of rollouts:

- **action MAE**: the first predicted action against the expert's, in cm of commanded gripper displacement (the
  action's x/y/z unit is 5 cm), mean over axes and held-out frames; rh_diffusion samples with its inference sampler
  (EMA weights, and the online weights beside them) from a fixed seed. ``first frames``: the same on each held-out
  episode's first 5 frames, where the expert's action is the direction to a goal the policy can only see;
- **goal readout**: a ridge regression from the policy's own image features (current frame, every camera, online
  weights) to the goal (world frame) and to goal - gripper (what the action needs), fitted on training frames and
  tested on the held-out ones: MAE per axis in cm. It asks whether the encoder has learned to see the goal, apart
  from whether the rest of the policy uses it.

Variants (``--variants``): ``mlp`` (defaults: one flatten encoder per camera), ``rh`` (rh_diffusion defaults: one
spatial-softmax encoder shared by the cameras, To = 2), and rh_diffusion with one change each: ``rh_flat``
(``image_pool=flatten``), ``rh_percam`` (``image_encoder_per_camera=true``), ``rh_flat_percam`` (both), ``rh_to1``
(``n_obs_steps=1``), ``rh_noshift`` (``image_random_shift=0``), ``rh_aux`` (``aux_regression_weight=1``: a regression
head on the observation embedding adds the mlp's direct error to the denoising loss); and ``mlp_chunk``, the mlp with
rh_diffusion's history and chunk (``n_obs_steps=2 horizon=8``, Ta = 1).

Usage (one torch thread; the note's rows)::

    OMP_NUM_THREADS=1 MUJOCO_GL=egl python studies/pixel_policy_gap.py --eval-at 300 600 \\
        --variants mlp rh rh_flat rh_percam --work /tmp/gap --json /tmp/gap/gap.json
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
import torch

BENCH = Path(__file__).resolve().parents[1] / "bench"
TASK = "FetchReach-v4-cameras"  # bench/learning.py's task: front + side, 64 px, agent_pos
ACTION_CM = 5.0  # Fetch: one action unit is 5 cm of gripper displacement

VARIANTS: dict[str, tuple[str, dict]] = {
    "mlp": ("mlp", {}),
    "rh": ("rh_diffusion", {}),
    "rh_flat": ("rh_diffusion", {"image_pool": "flatten"}),
    "rh_percam": ("rh_diffusion", {"image_encoder_per_camera": True}),
    "rh_flat_percam": ("rh_diffusion", {"image_pool": "flatten", "image_encoder_per_camera": True}),
    "rh_to1": ("rh_diffusion", {"n_obs_steps": 1}),
    "rh_noshift": ("rh_diffusion", {"image_random_shift": 0}),
    "rh_aux": ("rh_diffusion", {"aux_regression_weight": 1.0}),
    "mlp_chunk": ("mlp", {"n_obs_steps": 2, "horizon": 8}),
}


def cpu_s() -> float:
    """CPU seconds (user + system) of this process so far."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def ridge_mae(x_tr: torch.Tensor, y_tr: torch.Tensor, x_te: torch.Tensor, y_te: torch.Tensor) -> list[float]:
    """Ridge regression x -> y (features standardized on the training rows; the penalty picked on a fifth of them
    held back), refitted on every training row; returns the test MAE per output column.

    Args:
        x_tr: (N, F) features, y_tr: (N, K) targets, x_te: (M, F), y_te: (M, K).
    """
    mu, sd = x_tr.mean(0), x_tr.std(0).clamp_min(1e-6)
    x_tr, x_te = (x_tr - mu) / sd, (x_te - mu) / sd
    ym = y_tr.mean(0)

    def fit(x, y, lam):
        a = x.T @ x + lam * torch.eye(x.shape[1], dtype=x.dtype)
        return torch.linalg.solve(a, x.T @ (y - ym))

    n_val = len(x_tr) // 5
    best = min((1e-1, 1.0, 1e1, 1e2, 1e3),
               key=lambda lam: float((x_tr[:n_val] @ fit(x_tr[n_val:], y_tr[n_val:], lam) + ym - y_tr[:n_val])
                                     .abs().mean()))  # fmt: skip
    w = fit(x_tr, y_tr, best)
    return (x_te @ w + ym - y_te).abs().mean(0).tolist()


@torch.no_grad()
def image_features(policy, batch: dict) -> torch.Tensor:
    """The policy's per-camera image features of a preprocessed one-step batch, concatenated: (B, N * F)."""
    if policy.name == "mlp":
        m = policy.model
        return torch.cat(
            [enc(batch[k]) for k, enc in zip(m.image_keys, m.image_encoders, strict=True)], dim=-1
        )
    enc = policy.model.encoder
    img = torch.stack([batch[k] for k in policy.config.image_features], dim=1)  # (B, N, C, H, W)
    if enc.image_encoders is not None:
        return torch.cat([e(img[:, i]) for i, e in enumerate(enc.image_encoders)], dim=-1)
    return enc.image_encoder(img.flatten(0, 1)).reshape(img.shape[0], -1)  # (B, N * F)


@torch.no_grad()
def first_actions(policy, postprocessor, batch: dict, online: bool = False) -> torch.Tensor:
    """The first predicted action of each sample, unnormalized (B, A); rh_diffusion from a fixed sampling seed."""
    if policy.name == "mlp":
        pred = policy.predict_action_chunk(batch)[:, 0]
    else:
        ema = policy.ema_model
        if online:
            policy.ema_model = None  # inference_model falls back to the online weights
        try:
            pred = policy.predict_action_chunk(batch, generator=torch.Generator().manual_seed(0))[:, 0]
        finally:
            policy.ema_model = ema
    return postprocessor(pred)


def chunks(n: int, size: int):
    for s in range(0, n, size):
        yield list(range(s, min(n, s + size)))


def evaluate(policy, preprocessor, postprocessor, held, held_first, train_img, goals) -> dict:
    """Action MAE (cm) on every held-out frame and on the first frames, and the goal readout (cm per axis)."""
    from lerobot.utils.constants import ACTION

    policy.eval()
    policy.reset()
    out: dict = {}
    for name, rows in (("all", list(range(len(held)))), ("first", held_first)):
        errs = {"ema": [], "online": []} if policy.name != "mlp" else {"": []}
        for idx in chunks(len(rows), 100):
            raw = held.batch([rows[i] for i in idx])
            target = (
                raw[ACTION][:, 0] if raw[ACTION].ndim == 3 else raw[ACTION]
            ).clone()  # (B, A) expert, raw
            batch = preprocessor(raw)
            for kind in errs:
                pred = first_actions(policy, postprocessor, batch, online=kind == "online")
                errs[kind].append((pred[:, :3] - target[:, :3]).abs() * ACTION_CM)
        for kind, e in errs.items():
            out[f"action_mae_cm_{name}" + (f"_{kind}" if kind else "")] = float(torch.cat(e).mean())
    feats = {}
    for split, (win, rows) in {"train": train_img, "test": (held, list(range(len(held))))}.items():
        f = []
        for idx in chunks(len(rows), 200):
            batch = preprocessor(win.batch([rows[i] for i in idx]))
            batch = {
                k: (v[:, -1] if isinstance(v, torch.Tensor) and v.ndim == 5 else v) for k, v in batch.items()
            }
            f.append(image_features(policy, batch))
        feats[split] = torch.cat(f).double()
    for key, cols in (("goal_readout_mae_cm", slice(0, 3)), ("goal_readout_minus_grip_mae_cm", slice(3, 6))):
        mae = ridge_mae(feats["train"], goals["train"][:, cols], feats["test"], goals["test"][:, cols])
        out[key] = [round(100 * v, 3) for v in mae]
    policy.train()
    return out


def run_variant(name: str, root: Path, train_eps: list[int], held_eps: list[int], args) -> dict:
    """Train one variant to ``max(--eval-at)`` steps, evaluating at each ``--eval-at`` (and at step 0)."""
    from lerobot.datasets import LeRobotDataset
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.policies import make_policy, make_pre_post_processors
    from lerobot.policies.factory import make_policy_config
    from lerobot.utils.constants import OBS_ENV_STATE

    from lerobot_embodied.fast_data import InMemoryWindows

    kind, overrides = VARIANTS[name]
    torch.manual_seed(args.seed)
    meta = LeRobotDatasetMetadata("local/gap", root=root)
    cfg = make_policy_config(kind, device="cpu", **overrides)
    policy = make_policy(cfg, ds_meta=meta)
    pre, post = make_pre_post_processors(policy_cfg=cfg, dataset_stats=meta.stats)
    delta = resolve_delta_timestamps(cfg, meta)
    train = InMemoryWindows(
        LeRobotDataset("local/gap", root=root, episodes=train_eps, delta_timestamps=delta)
    )
    held = InMemoryWindows(LeRobotDataset("local/gap", root=root, episodes=held_eps, delta_timestamps=delta))
    held_first = torch.nonzero(held.columns["frame_index"] < 5).flatten().tolist()
    rng = np.random.default_rng(args.seed)
    img_rows = sorted(
        rng.choice(len(train), size=min(args.readout_frames, len(train)), replace=False).tolist()
    )
    # Reach's relative layout: goal (3), goal - gripper (3)
    goals = {"train": train.columns[OBS_ENV_STATE][img_rows, :6].double(),
             "test": held.columns[OBS_ENV_STATE][:, :6].double()}  # fmt: skip
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    steps = max(args.eval_at)
    scheduler = cfg.get_scheduler_preset().build(optimizer, num_training_steps=steps)
    clip = cfg.get_optimizer_preset().grad_clip_norm
    g = torch.Generator().manual_seed(args.seed)
    evals, train_cpu, t_train = [], 0.0, 0.0
    policy.train()
    for step in range(steps + 1):
        if step in (0, *args.eval_at):
            c0 = cpu_s()
            row = {"step": step, **evaluate(policy, pre, post, held, held_first, (train, img_rows), goals),
                   "train_cpu_s": round(train_cpu, 1), "train_wall_s": round(t_train, 1),
                   "eval_cpu_s": round(cpu_s() - c0, 1), "load": round(os.getloadavg()[0], 2)}  # fmt: skip
            evals.append(row)
            print(name, json.dumps(row), flush=True)
        if step == steps:
            break
        c0, w0 = cpu_s(), time.time()
        batch = pre(train.batch(torch.randint(len(train), (args.batch_size,), generator=g).tolist()))
        loss, _ = policy.forward(batch)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), clip if clip > 0 else float("inf"))
        optimizer.step()
        optimizer.zero_grad()
        if scheduler is not None:
            scheduler.step()
        if hasattr(policy, "update"):
            policy.update()
        train_cpu += cpu_s() - c0
        t_train += time.time() - w0
    n_params = sum(p.numel() for p in policy.model.parameters())
    return {"variant": name, "policy": kind, "overrides": overrides, "params": n_params, "evals": evals}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--variants", nargs="+", choices=list(VARIANTS), default=["mlp", "rh", "rh_flat", "rh_percam"]
    )
    ap.add_argument(
        "--eval-at", nargs="+", type=int, default=[300, 600], help="steps to evaluate at (the last: end)"
    )
    ap.add_argument("--demos", type=int, default=100, help="demos recorded (bench/learning.py's seeds 0..)")
    ap.add_argument("--heldout", type=int, default=10, help="the last this many demos are held out")
    ap.add_argument(
        "--readout-frames", type=int, default=1500, help="training frames the goal readout is fitted on"
    )
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--root", help="an already recorded dataset of the task (default: record into --work)")
    ap.add_argument("--work", default="/tmp/pixel_policy_gap")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    sys.path.insert(0, str(BENCH))
    import learning  # bench/learning.py: the task's env flags and its demo recording

    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    load0, c0 = os.getloadavg()[0], cpu_s()
    if args.root:
        root = Path(args.root)
    else:
        from lerobot_embodied.record import RecordDemosConfig, record_demos

        cfg = learning.env_config(learning.TASKS[TASK])
        root, _ = record_demos(RecordDemosConfig(env=cfg, episodes=args.demos, repo_id="local/gap",
                                                 root=str(Path(args.work) / "demos"), seed=0))  # fmt: skip
        root = Path(root)
    record_cpu = round(cpu_s() - c0, 1)
    train_eps = list(range(args.demos - args.heldout))
    held_eps = list(range(args.demos - args.heldout, args.demos))
    doc = {"command": "python studies/pixel_policy_gap.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"), "task": TASK, "demos": args.demos,
           "heldout_episodes": held_eps, "record_cpu_s": record_cpu, "load_start": load0, "rows": []}  # fmt: skip
    for name in args.variants:
        doc["rows"].append(run_variant(name, root, train_eps, held_eps, args))
        doc["load_end"] = os.getloadavg()[0]
        if args.json:
            Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            Path(args.json).write_text(json.dumps(doc, indent=1))
    print("\n| variant | step | action MAE cm (all) | first frames | goal readout x / y / z cm | goal - grip | "
          "train CPU-s |")  # fmt: skip
    for r in doc["rows"]:
        for e in r["evals"]:
            a = e.get("action_mae_cm_all", e.get("action_mae_cm_all_ema"))
            f = e.get("action_mae_cm_first", e.get("action_mae_cm_first_ema"))
            print(f"| {r['variant']} | {e['step']} | {a:.2f} | {f:.2f} | "
                  f"{' / '.join(f'{v:.2f}' for v in e['goal_readout_mae_cm'])} | "
                  f"{' / '.join(f'{v:.2f}' for v in e.get('goal_readout_minus_grip_mae_cm', []))} | "
                  f"{e['train_cpu_s']:.0f} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
