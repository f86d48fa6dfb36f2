"""Readout probe: how well can a small CNN read a Fetch task's goal (and block) from first frames, per camera set?

The diagnostic behind issue 30 (docs/notes/cameras.md). A policy from pixels + ``agent_pos`` must read the goal
(3-D, 5 cm success radius) from the images: the probe measures whether the images hold it. Per camera set (subsets
of ``lerobot_env_embodied.fetch.FETCH_CAMERAS``) and image size, it renders the first frame of ``--task`` episodes
(``--train`` seeds from 0, ``--test`` unseen seeds from 100000), trains rh_diffusion's own image encoder
(``SmallConvImageEncoder``, spatial softmax; shared across cameras, or one per camera with ``--encoders per``) and a
Linear-Mish-Linear head to regress the targets, and prints the test MAE per target axis in cm. The targets:
FetchReach-v4 the goal (x, y, z); a task with a block (``--task FetchPush-v4``) the block and the goal (6 values,
``environment_state[0:3]`` and ``[-3:]``: what the scripted expert reads).

Usage::

    OMP_NUM_THREADS=1 MUJOCO_GL=egl python studies/camera_probe.py --sets front front,side front,wrist \\
        front,side,wrist --sizes 64 96 --train 2000 --test 500 --epochs 20 --json /tmp/probe.json

Rendered frames are cached per size in ``--cache`` (npz), so the sets of one size share one rendering.
``--fps`` only measures the renderer's frames/s with and without ``shadows`` (docs/notes/cameras.md).
"""

from __future__ import annotations

import argparse
import datetime as dt
import itertools
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

TASK = "FetchReach-v4"  # the default --task
TEST_SEED0 = 100_000  # test seeds start here: never a training seed


def target_names(task: str) -> list[str]:
    """Names of the probe's targets for ``task``: the goal's axes (Reach), else the block's and the goal's."""
    xyz = ("x", "y", "z")
    return (
        [f"goal_{a}" for a in xyz]
        if task == "FetchReach-v4"
        else [f"{o}_{a}" for o in ("block", "goal") for a in xyz]
    )


def render_first_frames(
    cameras: tuple[str, ...], size: int, seeds: list[int], shadows: bool = False, task: str = TASK
) -> tuple[np.ndarray, np.ndarray]:
    """First frames and probe targets of ``task`` episodes.

    Returns:
        images (N, Ncam, 3, H, W) uint8 in ``cameras`` order, targets (N, T) float32 (metres, world frame) in
        :func:`target_names` order: T = 3 (Reach's goal) or 6 (block, goal).
    """
    from lerobot_env_embodied.fetch import FetchTaskEnv
    from tqdm import tqdm

    env = FetchTaskEnv(task, obs_type="pixels_agent_pos", observation_height=size, observation_width=size,
                       cameras=list(cameras), shadows=shadows)  # fmt: skip
    images = np.empty((len(seeds), len(cameras), 3, size, size), dtype=np.uint8)
    goals = np.empty((len(seeds), len(target_names(task))), dtype=np.float32)
    try:
        for i, seed in enumerate(tqdm(seeds, desc=f"render {task} {size} px", unit="episode")):
            obs, _ = env.reset(seed=seed)
            state = obs["environment_state"]
            # Reach: the goal comes first in both layouts; with a block: block at 0:3, goal last (both layouts)
            goals[i] = state[:3] if task == "FetchReach-v4" else np.concatenate([state[:3], state[-3:]])
            for j, cam in enumerate(cameras):
                images[i, j] = obs["pixels"][cam].transpose(2, 0, 1)
    finally:
        env.close()
    return images, goals


def render_fps(cameras: tuple[str, ...], size: int, shadows: bool, frames: int = 100) -> float:
    """Camera frames per second that the env's renderer gives (render only, no physics), after one warm-up."""
    from lerobot_env_embodied.fetch import FetchTaskEnv

    env = FetchTaskEnv(TASK, obs_type="pixels_agent_pos", observation_height=size, observation_width=size,
                       cameras=list(cameras), shadows=shadows)  # fmt: skip
    try:
        env.reset(seed=3)
        env.render_cameras()
        t0 = time.perf_counter()
        for _ in range(frames):
            env.render_cameras()
        return len(cameras) * frames / (time.perf_counter() - t0)
    finally:
        env.close()


class GoalProbe(nn.Module):
    """(B, Ncam, 3, H, W) float in [0, 1] -> (B, T) normalized targets: a conv encoder per camera, an MLP head."""

    def __init__(
        self,
        n_cams: int,
        size: int,
        shared: bool,
        feature_dim: int = 64,
        n_out: int = 3,
        pool: str = "spatial_softmax",
    ):
        super().__init__()
        from lerobot_policy_rh_diffusion.modeling_rh_diffusion import SmallConvImageEncoder

        def make():
            return SmallConvImageEncoder(3, feature_dim, image_hw=(size, size), pool=pool)

        self.shared = shared
        self.encoders = nn.ModuleList([make()] if shared else [make() for _ in range(n_cams)])
        self.head = nn.Sequential(nn.Linear(n_cams * feature_dim, 256), nn.Mish(), nn.Linear(256, n_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b = x.shape[0]
        if self.shared:
            f = self.encoders[0](x.flatten(0, 1)).view(b, -1)  # (B, Ncam * F)
        else:
            f = torch.cat([enc(x[:, j]) for j, enc in enumerate(self.encoders)], dim=-1)  # (B, Ncam * F)
        return self.head(f)


def train_probe(
    train_x: np.ndarray, train_y: np.ndarray, test_x: np.ndarray, test_y: np.ndarray, *, shared: bool,
    epochs: int, batch_size: int = 64, lr: float = 1e-3, seed: int = 0, shift: int = 0, pool: str = "spatial_softmax",
) -> dict:  # fmt: skip
    """Train :class:`GoalProbe` on (N, Ncam, 3, H, W) uint8 -> (N, T) targets; returns test MAE per target (cm).

    ``shift`` > 0 trains with the policies' random-shift augmentation (``lerobot_embodied_cameras.random_shift``:
    pad by ``shift`` px, crop back at a random offset per sample and camera), as ``policy.image_random_shift`` does.
    ``pool`` is the encoder's (rh_diffusion's ``image_pool``): ``spatial_softmax`` keypoints or ``flatten``.
    """
    from lerobot_embodied_cameras import random_shift
    from tqdm import tqdm

    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    mean, std = train_y.mean(0), train_y.std(0) + 1e-6
    xs, ys = torch.from_numpy(train_x), torch.from_numpy((train_y - mean) / std)
    model = GoalProbe(train_x.shape[1], train_x.shape[-1], shared, n_out=train_y.shape[1], pool=pool)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    steps = epochs * ((len(xs) + batch_size - 1) // batch_size)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    t0 = time.process_time()
    model.train()
    for _ in tqdm(
        range(epochs), desc=f"probe {train_x.shape[1]} cam(s) {train_x.shape[-1]} px", unit="epoch"
    ):
        perm = torch.randperm(len(xs), generator=gen)
        for k in range(0, len(xs), batch_size):
            idx = perm[k : k + batch_size]
            x = xs[idx].float() / 255  # (B, Ncam, 3, H, W)
            if shift > 0:
                x = random_shift(x[:, None], shift)[:, 0]  # the time axis random_shift expects, of length 1
            loss = nn.functional.smooth_l1_loss(model(x), ys[idx], beta=0.1)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    model.eval()
    with torch.no_grad():
        pred = torch.cat([model(torch.from_numpy(test_x[k : k + 256]).float() / 255)
                          for k in range(0, len(test_x), 256)]).numpy()  # fmt: skip
    err = np.abs(pred * std + mean - test_y) * 100  # (N, T) cm
    return {
        "mae_cm": [float(v) for v in err.mean(0)],
        "p90_cm": [float(v) for v in np.percentile(err, 90, axis=0)],
        "within_1cm_all_axes": float((err.max(1) <= 1.0).mean()),
        "cpu_s": time.process_time() - t0,
        "params": sum(p.numel() for p in model.parameters()),
    }


def main() -> None:
    """Parse the flags, render (or load) frames per size, train one probe per (set, size), print the table."""
    from lerobot_env_embodied.fetch import FETCH_CAMERAS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default=TASK, help="FetchReach-v4 (goal) or a block task, e.g. FetchPush-v4")
    ap.add_argument("--sets", nargs="+", default=["front", "front,side", "front,wrist", "front,side,wrist"])
    ap.add_argument("--sizes", nargs="+", type=int, default=[64, 96])
    ap.add_argument("--train", type=int, default=2000, help="training episodes (seeds 0..N-1)")
    ap.add_argument("--test", type=int, default=500, help=f"test episodes (seeds {TEST_SEED0}..)")
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument(
        "--subsets",
        nargs="+",
        type=int,
        default=None,
        help="also train on only the first K training episodes (the demo count a policy gets), one row "
        "per K; the epochs are scaled by train / K so every row takes the same optimizer steps",
    )
    ap.add_argument(
        "--shifts",
        nargs="+",
        type=int,
        default=[0],
        help="random-shift pads (px) to train with, one row each (0 = none, 4 = the policies' default)",
    )
    ap.add_argument(
        "--encoders",
        choices=["shared", "per", "both"],
        default="shared",
        help="one encoder shared by the cameras, one per camera, or both (multi-camera sets)",
    )
    ap.add_argument("--probe-seeds", nargs="+", type=int, default=[0],
                    help="the probe's initialisation / batch-order seeds, one row each (the rendering is shared)")  # fmt: skip
    ap.add_argument("--pool", choices=["spatial_softmax", "flatten"], default="spatial_softmax",
                    help="the encoder's pool (rh_diffusion's image_pool; flatten is the mlp's kind of readout)")  # fmt: skip
    ap.add_argument("--shadows", action="store_true", help="render with the env's shadows=True")
    ap.add_argument("--cache", default="/tmp/camera_probe_cache")
    ap.add_argument("--json", default=None, help="write the rows here")
    ap.add_argument("--fps", action="store_true",
                    help="only measure render frames/s of front,side,wrist per --sizes, shadows off and on")  # fmt: skip
    args = ap.parse_args()
    if args.fps:
        for size in args.sizes:
            off, on = (render_fps(("front", "side", "wrist"), size, s) for s in (False, True))
            print(f"{size} px: {off:.0f} frames/s without shadows, {on:.0f} with ({off / on:.1f}x); "
                  f"1-min load {Path('/proc/loadavg').read_text().split()[0]}")  # fmt: skip
        return
    sets = [tuple(s.split(",")) for s in args.sets]
    all_cams = tuple(c for c in FETCH_CAMERAS if any(c in s for s in sets))
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    rows, names = [], target_names(args.task)
    for size in args.sizes:
        cache = Path(args.cache) / f"{args.task}_{size}px_{'-'.join(all_cams)}_{args.train}_{args.test}" \
            f"{'_shadows' if args.shadows else ''}.npz"  # fmt: skip
        if cache.exists():
            data = np.load(cache)
            tr_x, tr_y, te_x, te_y = data["tr_x"], data["tr_y"], data["te_x"], data["te_y"]
        else:
            tr_x, tr_y = render_first_frames(all_cams, size, list(range(args.train)), args.shadows, args.task)
            te_x, te_y = render_first_frames(
                all_cams, size, list(range(TEST_SEED0, TEST_SEED0 + args.test)), args.shadows, args.task
            )
            cache.parent.mkdir(parents=True, exist_ok=True)
            np.savez(cache, tr_x=tr_x, tr_y=tr_y, te_x=te_x, te_y=te_y)
        for cams in sets:
            idx = [all_cams.index(c) for c in cams]
            modes = ["shared"] if len(cams) == 1 else (["shared", "per"] if args.encoders == "both"
                                                       else [args.encoders])  # fmt: skip
            grid = itertools.product(modes, args.subsets or [args.train], args.shifts, args.probe_seeds)
            for mode, k, shift, pseed in grid:
                res = train_probe(tr_x[:k, idx], tr_y[:k], te_x[:, idx], te_y, shared=mode == "shared",
                                  epochs=args.epochs * args.train // k, shift=shift, pool=args.pool, seed=pseed)  # fmt: skip
                row = {
                    "task": args.task,
                    "cameras": list(cams),
                    "size": size,
                    "encoder": mode,
                    "train": k,
                    "shift": shift,
                    "shadows": args.shadows,
                    "pool": args.pool,
                    "probe_seed": pseed,
                    "targets": names,
                    **res,
                }
                rows.append(row)
                maes = " ".join(f"{n} {v:.2f}" for n, v in zip(names, res["mae_cm"], strict=True))
                print(f"{'+'.join(cams):>18} {size:3d} px {mode:6s} {k} episodes shift {shift} seed {pseed}: MAE (cm) {maes}; "
                      f"all <= 1 cm on {res['within_1cm_all_axes']:.0%}; {res['cpu_s']:.0f} CPU-s", flush=True)  # fmt: skip
    cols = " | ".join(f"MAE {n} (cm)" for n in names)
    print(f"\n| cameras | px | encoder | training episodes | shift | {cols} | all <= 1 cm | CPU-s |")
    print("|---" * (7 + len(names)) + "|")
    for r in rows:
        m = " | ".join(f"{v:.2f}" for v in r["mae_cm"])
        print(f"| {'+'.join(r['cameras'])} | {r['size']} | {r['encoder']} | {r['train']} | {r['shift']} "
              f"| {m} | {r['within_1cm_all_axes']:.0%} | {r['cpu_s']:.0f} |")  # fmt: skip
    load = Path("/proc/loadavg").read_text().split()[0]
    meta = {
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "loadavg_1min": load,
        "args": vars(args),
    }
    print(f"\n{meta}")
    if args.json:
        Path(args.json).write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
