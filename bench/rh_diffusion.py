"""Benchmark `rh_diffusion` against LeRobot's `diffusion` on a recorded FetchPush dataset, on CPU.

Measures, in one run and on the same data:
  - training throughput (samples/s), end to end (LeRobotDataset + DataLoader, preprocessor, forward, backward,
    optimizer, EMA update) and model-only (same, batches prefetched), for rh_diffusion at its defaults,
    LeRobot diffusion with down_dims=[64,128,256], and LeRobot diffusion at its defaults (smaller batch:
    it takes ~19 s per step at batch 64 on 2 cores), printed as ratios;
  - chunk latency at batch 1 (reset + select_action = one full chunk, all denoising steps) and the amortized
    control rate (select_action calls per second over whole chunks), for rh_diffusion and for LeRobot
    diffusion with down_dims=[64,128,256] and DDIM-10.

Usage (default run is short, ~2-3 min on 2 cores):
    python bench/rh_diffusion.py                      # print
    python bench/rh_diffusion.py --write-results      # also rewrite RESULTS.md's `rh_diffusion` block
    python bench/rh_diffusion.py --act --json r.json  # also LeRobot's act at its defaults; numbers as JSON
"""

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results_block  # the bench folder (not a package)

RESULTS = Path(__file__).with_name("RESULTS.md")
SECTION = "## rh_diffusion"


def record_fetch_push(root: Path, episodes: int, seed: int) -> Path:
    """Record `episodes` scripted FetchPush-v4 demos (state observations) at root, once."""
    if (root / "meta" / "info.json").exists():
        return root
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied.plugins import register_plugins
    from lerobot_embodied.record import RecordDemosConfig, record_demos

    register_plugins()
    env_cfg = EnvConfig.get_choice_class("fetch")(task="FetchPush-v4")
    cfg = RecordDemosConfig(
        env=env_cfg, episodes=episodes, repo_id="local/fetch_push_bench", root=str(root), seed=seed
    )
    root, _ = record_demos(cfg)
    return Path(root)


def build(policy_type: str, root: Path, **overrides):
    """(policy, preprocessor, dataset) for a policy type trained on the dataset at root."""
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.policies.factory import make_policy, make_policy_config, make_pre_post_processors

    cfg = make_policy_config(policy_type, device="cpu", push_to_hub=False, **overrides)
    meta = LeRobotDatasetMetadata("local/fetch_push_bench", root=root)
    ds = LeRobotDataset(
        "local/fetch_push_bench", root=root, delta_timestamps=resolve_delta_timestamps(cfg, meta)
    )
    policy = make_policy(cfg, ds_meta=ds.meta)
    pre, _ = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    return policy, pre, ds


def train_throughput(policy, pre, ds, batch_size: int, steps: int, seed: int = 0) -> dict:
    """Time `steps` training steps after one warm-up step -> samples/s end to end and model-only."""
    policy.train()
    opt = policy.config.get_optimizer_preset().build(policy.get_optim_params())
    loader = torch.utils.data.DataLoader(
        ds, batch_size=batch_size, shuffle=True, num_workers=0, drop_last=True,
        generator=torch.Generator().manual_seed(seed),
    )  # fmt: skip
    it = iter(loader)

    def next_batch():
        nonlocal it
        try:
            return next(it)
        except StopIteration:
            it = iter(loader)
            return next(it)

    def step(batch):
        loss, _ = policy.forward(batch)
        loss.backward()
        opt.step()
        opt.zero_grad()
        if hasattr(policy, "update"):
            policy.update()

    step(pre(next_batch()))  # warm-up
    model_time = 0.0
    start = time.perf_counter()
    for _ in range(steps):
        batch = pre(next_batch())
        t0 = time.perf_counter()
        step(batch)
        model_time += time.perf_counter() - t0
    total = time.perf_counter() - start
    n = batch_size * steps
    params = sum(p.numel() for p in policy.parameters() if p.requires_grad)
    return {"params": params, "batch": batch_size, "steps": steps, "e2e": n / total, "model": n / model_time}


def latency(policy, pre, ds, reps: int) -> dict:
    """Batch-1 chunk latency (reset + select_action, ms, median) and amortized control rate (Hz)."""
    policy.eval()
    frame = ds[0]
    # one step, (1, D) after batching; frames of a policy without an observation window (act) are already (D,)
    obs = pre({k: frame[k] if frame[k].ndim == 1 else frame[k][-1] for k in policy.config.input_features})
    obs = {k: v for k, v in obs.items() if k in policy.config.input_features}
    n_exec = policy.config.n_action_steps
    times = []
    with torch.no_grad():
        for _ in range(3):
            policy.reset()
            policy.select_action(dict(obs))
        for _ in range(reps):
            policy.reset()
            t0 = time.perf_counter()
            policy.select_action(dict(obs))
            times.append(time.perf_counter() - t0)
        policy.reset()
        n_steps = max(1, reps // 2) * n_exec
        t0 = time.perf_counter()
        for _ in range(n_steps):
            policy.select_action(dict(obs))
        rate = n_steps / (time.perf_counter() - t0)
    return {"chunk_ms": 1e3 * statistics.median(times), "chunk_ms_p90": 1e3 * sorted(times)[int(0.9 * reps)],
            "rate_hz": rate, "n_action_steps": n_exec}  # fmt: skip


def seam_report(policy, pre, ds, train_steps: int, batch_size: int, episodes: int, seed: int = 0) -> dict:
    """Train briefly from an in-memory copy of the dataset, then replay recorded episodes' observations.

    Returns {variant: (seam jump, inner jump)}: the mean L2 jump (normalized action units) between consecutive
    executed actions at chunk boundaries (the first free action of a new chunk) and inside chunks.
    """
    from lerobot_policy_rh_diffusion.modeling_rh_diffusion import seam_jump

    full = next(iter(torch.utils.data.DataLoader(ds, batch_size=len(ds), shuffle=False, num_workers=0)))
    full = {k: v for k, v in pre(full).items() if isinstance(v, torch.Tensor)}
    g = torch.Generator().manual_seed(seed)
    policy.train()
    opt = policy.config.get_optimizer_preset().build(policy.get_optim_params())
    keys = [*policy.config.input_features, "action", "action_is_pad"]
    for _ in range(train_steps):
        idx = torch.randint(0, len(ds), (batch_size,), generator=g)
        loss, _ = policy.forward({k: full[k][idx] for k in keys}, generator=g)
        loss.backward()
        opt.step()
        opt.zero_grad()
        policy.update()
    policy.eval()
    ep = full["episode_index"]
    cfg, out = policy.config, {}
    variants = [("receding_horizon", 0), ("inpainting", 0), ("receding_horizon", 2), ("inpainting", 2)]
    for mode, delay in variants:
        cfg.execution_mode, cfg.inference_delay = mode, delay
        seams, inner = [], []
        for e in ep.unique()[:episodes].tolist():
            frames = (ep == e).nonzero().flatten().tolist()
            policy.reset(seed=seed)
            acts = torch.cat(
                [
                    policy.select_action({k: full[k][i : i + 1, -1] for k in cfg.input_features})
                    for i in frames
                ]
            )
            bounds = list(range(cfg.n_action_steps, len(frames), cfg.n_action_steps))
            seams.append(seam_jump(acts, bounds))
            inner.append(seam_jump(acts, [t for t in range(1, len(frames)) if t not in bounds]))
        out[f"{mode}, d={delay}"] = (statistics.mean(seams), statistics.mean(inner))
        print(
            f"[seam] {mode} d={delay}: seam {out[f'{mode}, d={delay}'][0]:.3f} inner {out[f'{mode}, d={delay}'][1]:.3f}"
        )
    cfg.execution_mode, cfg.inference_delay = "receding_horizon", 0
    return out


def obstacle_report() -> str:
    """Run the slow statistical obstacle test (tests/policies/rh_diffusion/test_rh_obstacle_learning.py) and return its
    report line; the test holds the one implementation of that experiment."""
    import subprocess

    test = Path(__file__).resolve().parents[1] / "tests" / "rh_diffusion" / "test_rh_obstacle_learning.py"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "pytest", "-q", "-s", "-m", "slow", "-p", "no:cacheprovider", str(test)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1800)
    # pytest -q prints progress dots on the same line before the test's own print
    lines = [ln[ln.index("rh_diffusion {") :] for ln in proc.stdout.splitlines() if "rh_diffusion {" in ln]
    status = "passed" if proc.returncode == 0 else f"FAILED (rc {proc.returncode})"
    return f"{lines[-1] if lines else 'no report line'} -> test {status}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument(
        "--root", type=Path, default=Path("/tmp/rh_bench/fetch_push"), help="dataset folder (recorded once)"
    )
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--rh-steps", type=int, default=20)
    ap.add_argument("--small-steps", type=int, default=5)
    ap.add_argument("--default-batch-size", type=int, default=8)
    ap.add_argument("--default-steps", type=int, default=2)
    ap.add_argument("--latency-reps", type=int, default=50)
    ap.add_argument("--seam-train-steps", type=int, default=300, help="0 skips the seam-jump report")
    ap.add_argument("--seam-episodes", type=int, default=5)
    ap.add_argument(
        "--obstacle", action="store_true", help="also run the slow obstacle learning test (~5 min)"
    )
    ap.add_argument("--skip-default", action="store_true", help="skip LeRobot diffusion at its defaults")
    ap.add_argument(
        "--latency-only", action="store_true", help="only rh_diffusion batch-1 latency; print, never write"
    )
    ap.add_argument(
        "--act", action="store_true", help="also LeRobot's act at its defaults (train and latency)"
    )
    ap.add_argument("--json", help="also write the measurements to this JSON file (for bench/run_all.py)")
    ap.add_argument("--write-results", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    import lerobot_policy_rh_diffusion  # noqa: F401  (registers the type)

    root = record_fetch_push(args.root, args.episodes, seed=0)
    if args.latency_only:
        policy, pre, ds = build("rh_diffusion", root)
        for threads in (args.threads, 1):
            torch.set_num_threads(threads)
            r = latency(policy, pre, ds, args.latency_reps)
            print(
                f"[latency] rh_diffusion, {threads} thread(s), load {os.getloadavg()[0]:.1f}: {r}", flush=True
            )
        return 0
    runs = [
        ("rh_diffusion (defaults)", "rh_diffusion", {}, args.batch_size, args.rh_steps),
        ("diffusion down_dims=[64,128,256]", "diffusion", {"down_dims": (64, 128, 256)}, args.batch_size,
         args.small_steps),
    ]  # fmt: skip
    if not args.skip_default:
        runs.append(("diffusion (defaults)", "diffusion", {}, args.default_batch_size, args.default_steps))
    if args.act:
        runs.append(("act (defaults)", "act", {}, args.batch_size, args.small_steps))
    train, lat, seams = {}, {}, {}
    for label, ptype, kw, bs, steps in runs:
        policy, pre, ds = build(ptype, root, **kw)
        train[label] = train_throughput(policy, pre, ds, bs, steps)
        print(f"[train] {label}: {train[label]}", flush=True)
        if ptype == "rh_diffusion":
            lat[label] = latency(policy, pre, ds, args.latency_reps)
            torch.set_num_threads(1)  # tiny ops: one thread avoids contention on shared cores
            lat[label + ", 1 thread"] = latency(policy, pre, ds, args.latency_reps)
            torch.set_num_threads(args.threads)
            if args.seam_train_steps > 0:
                seams = seam_report(
                    policy, pre, ds, args.seam_train_steps, args.batch_size, args.seam_episodes
                )
        elif kw:
            policy, pre, ds = build(ptype, root, noise_scheduler_type="DDIM", num_inference_steps=10, **kw)
            lat[label + ", DDIM-10"] = latency(policy, pre, ds, max(5, args.latency_reps // 5))
        elif ptype == "act":
            lat[label] = latency(policy, pre, ds, args.latency_reps)
        for k in lat:
            if k.startswith(label):
                print(f"[latency] {k}: {lat[k]}", flush=True)
        del policy

    load = os.getloadavg()[0]
    rh = train["rh_diffusion (defaults)"]
    cmd = "python bench/rh_diffusion.py " + " ".join(argv if argv is not None else sys.argv[1:])
    rows = [
        f"{SECTION}",
        "",
        f"Command: `{cmd.strip()}` ({args.threads} torch threads, CPU: {os.cpu_count()} visible cores, shared;"
        f" 1-min load average {load:.1f} at the end; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}). Dataset: {args.episodes} scripted FetchPush-v4"
        " episodes (state observations) recorded with `lerobot_embodied.record.record_demos`, seed 0.",
        "Train samples/s: forward + backward + Adam step (+ EMA update for rh_diffusion) after one warm-up step;"
        " *e2e* includes LeRobotDataset + DataLoader (num_workers=0) + preprocessor, *model* excludes data loading.",
        "",
        "| policy | params (trainable) | batch | steps | samples/s e2e | samples/s model | rh / this (e2e) |"
        " rh / this (model) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, r in train.items():
        rows.append(
            f"| {label} | {r['params'] / 1e6:.2f} M | {r['batch']} | {r['steps']} | {r['e2e']:.1f} | {r['model']:.1f}"
            f" | {rh['e2e'] / r['e2e']:.1f}x | {rh['model'] / r['model']:.1f}x |"
        )
    rows += [
        "",
        "| policy (batch 1) | chunk latency median (p90) | Ta | amortized control rate |",
        "|---|---|---|---|",
    ]
    for label, r in lat.items():
        rows.append(
            f"| {label} | {r['chunk_ms']:.2f} ms ({r['chunk_ms_p90']:.2f}) | {r['n_action_steps']} |"
            f" {r['rate_hz']:.0f} Hz |"
        )
    if seams:
        rows += [
            "",
            f"Seam jump: rh_diffusion trained {args.seam_train_steps} steps (batch {args.batch_size}, in-memory batches),"
            f" then select_action replayed on the recorded observations of {args.seam_episodes} episodes (open loop);"
            " mean L2 jump between consecutive actions, normalized units, at chunk boundaries vs inside chunks.",
            "",
            "| execution mode | seam jump | jump inside chunks |",
            "|---|---|---|",
        ]
        rows += [f"| {k} | {v[0]:.3f} | {v[1]:.3f} |" for k, v in seams.items()]
    if args.obstacle:
        rows += [
            "",
            "Obstacle (bimodal demos, 50 demos, 2500 training steps, 40 seeded episodes; an MLP chunk policy of"
            " similar size trained with MSE as baseline), from `pytest -m slow"
            " tests/policies/rh_diffusion/test_rh_obstacle_learning.py` (1 thread):",
            "",
            f"    {obstacle_report()}",
        ]
    text = "\n".join(rows) + "\n"
    print("\n" + text)
    if args.json:
        doc = {"threads": args.threads, "episodes": args.episodes, "train": train, "latency": lat,
               "seams": {k: {"seam": v[0], "inner": v[1]} for k, v in seams.items()}}  # fmt: skip
        Path(args.json).write_text(json.dumps(doc, indent=2))
    if args.write_results:
        write_results_block(
            "rh_diffusion", "python bench/rh_diffusion.py --write-results", text, path=RESULTS
        )
        print(f"wrote the rh_diffusion block of {RESULTS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
