"""Benchmark the `tok_vla` policy with the tiny backbone on CPU: uniform vs rvq tokens, autoregressive vs parallel.

On recorded FetchPush-v4 pixel demos (obs_type=pixels_agent_pos, 32 px camera), for each action tokenizer
(`uniform` 256 bins: K = H * A tokens per chunk; `rvq`: K = levels * latents) and decoding mode
(`autoregressive`: K forward steps with a KV cache; `parallel`: one pass), at 1 and 2 torch threads:
  - training samples/s, model only (batches prefetched through the preprocessor; forward + backward + AdamW),
    from the median step time;
  - chunk latency at batch 1 (`predict_action_chunk`, prompt + image processing + decoding + detokenization),
    median and p90 over `--reps`.
The setups are measured round-robin (one step / one chunk of each in turn) so that load from other processes on
a shared machine hits them alike and the ratios stay meaningful.
Ratios printed: rvq over uniform (fewer decode steps) and parallel over autoregressive.

Usage (~3-6 min on 2 shared cores):
    python bench/tok_vla.py                       # print
    python bench/tok_vla.py --json r.json         # also the numbers as {"rows": [...]} (bench/run_all.py)
    python bench/tok_vla.py --write-results       # also rewrite RESULTS.md's `tok_vla` block

Ablation mode (state demos; variants trained round-robin on the same batches, same seed; the held-out offline gate,
first-action MAE of the greedy chunk on demos of other seeds, every --eval-every steps; CPU-s per step):
    python bench/tok_vla.py --ablate --data DIR --heldout DIR2 --steps 1500 \
        --variant base: --variant sigma2:label_sigma=2 --variant text:state_mode=text [--save OUT --json r.json]

By success (each variant one `lerobot train policy=tok_vla [flags]` run on bench/learning.py's demos, then `lerobot
eval` on its 100 unseen seeds: success, Wilson interval, floor, McNemar against the first variant, training CPU-s,
per-step latency at batch 1, tokens per chunk):
    python bench/tok_vla.py --success --work DIR --steps 2000 --variant default: \
        --variant ce:label_sigma=0,l1_weight=0 --variant rvq:action_tokenizer=rvq [--train-seed 1 --json r.json]

Offline gate of a checkpoint (first-action MAE per dim and per 10 frames; token and expected-bin readouts):
    python bench/tok_vla.py --gate CKPT --heldout HELDOUT [--train DATA --train-repo-id local/learning_fetchpush_v4]

Step speed (tok_vla vs rh_diffusion defaults, FetchPush state shapes, batch 64, CPU-s, round-robin):
    python bench/tok_vla.py --step-speed

Per-step latency and tokens per chunk of saved checkpoints (batch 1, 1 thread, round-robin over the checkpoints):
    python bench/tok_vla.py --latency uniform=CKPT1 rvq=CKPT2 --data DEMOS [--repo-id local/learning_fetchpush_v4]

The multi-task study (one policy on FetchReach + FetchPush with their instructions, a goal head, an early-frame
sampler) that lived here until 28f2a33 is recorded, with its commands and numbers, in docs/notes/tok_vla-multitask.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_results_block  # the bench folder (not a package)

RESULTS = Path(__file__).with_name("RESULTS.md")
SECTION = "## tok_vla"
REPO_ID = "local/fetch_push_px_bench"


def record(root: Path, episodes: int, seed: int, size: int) -> Path:
    """Record `episodes` scripted FetchPush-v4 demos with a `size` px camera at root, once."""
    if (root / "meta" / "info.json").exists():
        return root
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied.plugins import register_plugins
    from lerobot_embodied.record import RecordDemosConfig, record_demos

    register_plugins()
    env_cfg = EnvConfig.get_choice_class("fetch")(
        task="FetchPush-v4", obs_type="pixels_agent_pos", observation_height=size, observation_width=size
    )
    cfg = RecordDemosConfig(env=env_cfg, episodes=episodes, repo_id=REPO_ID, root=str(root), seed=seed)
    return Path(record_demos(cfg)[0])


def build(root: Path, tokenizer, **overrides):
    """(policy, preprocessor, dataset) of a tiny tok_vla on the dataset at root with a given action tokenizer."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_policy_config, make_pre_post_processors
    from lerobot.utils.feature_utils import dataset_to_policy_features
    from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy

    cfg = make_policy_config("tok_vla", device="cpu", push_to_hub=False, **overrides)
    meta = LeRobotDataset(REPO_ID, root=root).meta
    feats = dataset_to_policy_features(meta.features)
    cfg.input_features = {k: f for k, f in feats.items() if k in ("observation.image", "observation.state")}
    cfg.output_features = {"action": feats["action"]}
    fps = meta.fps
    ds = LeRobotDataset(
        REPO_ID, root=root, delta_timestamps={"action": [i / fps for i in range(cfg.chunk_size)]}
    )
    policy = TokVLAPolicy(cfg, dataset_stats=meta.stats, dataset_meta=meta, action_tokenizer=tokenizer)
    pre, _ = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    return policy, pre, ds


def fit_tokenizers(root: Path, chunk: int, rvq_steps: int) -> dict:
    """uniform (None: fitted from the dataset's action min / max by the policy) and a small rvq."""
    from lerobot_policy_tok_vla.tokenizers import make_tokenizer
    from lerobot_policy_tok_vla.tokenizers.data import load_action_chunks

    chunks = load_action_chunks(REPO_ID, str(root), chunk=chunk).chunks
    t0 = time.perf_counter()
    rvq = make_tokenizer(
        "rvq", levels=4, codebook_size=256, latents=2, steps=rvq_steps, batch_size=256, progress=False
    ).fit(chunks)
    print(f"rvq fit on {len(chunks)} chunks in {time.perf_counter() - t0:.1f} s", flush=True)
    return {"uniform": None, "rvq": rvq}


def prefetch(pre, ds, batch_size: int, n: int) -> list[dict]:
    """`n` preprocessed training batches (shuffled, seeded)."""
    loader = torch.utils.data.DataLoader(
        ds, batch_size=batch_size, shuffle=True, generator=torch.Generator().manual_seed(0), drop_last=True
    )
    batches, it = [], iter(loader)
    while len(batches) < n:
        try:
            batches.append(pre(next(it)))
        except StopIteration:
            it = iter(loader)
    return batches


def frames(pre, ds, n: int) -> list[dict]:
    """`n` preprocessed single observations (batch 1) from seeded dataset indices."""
    idx = torch.randint(0, len(ds), (n,), generator=torch.Generator().manual_seed(1)).tolist()
    return [pre({k: v for k, v in ds[i].items() if k != "action"}) for i in idx]


def interleaved(setups: dict, batches: list[dict], obs: list[dict], reps: int, steps: int) -> dict:
    """Per setup: train samples/s and chunk latency, measured round-robin so machine load hits all alike.

    Each round runs one training step (forward + backward + AdamW) of every setup, then one
    `predict_action_chunk` (batch 1) of every setup; the first round is a warm-up.
    """
    opts = {k: torch.optim.AdamW(p.get_optim_params(), lr=1e-4) for k, p in setups.items()}
    train_t = {k: [] for k in setups}
    lat = {k: [] for k in setups}
    bs = batches[0]["action"].shape[0]
    for r in range(max(steps, reps) + 1):
        for k, policy in setups.items():
            if r <= steps:
                policy.train()
                t0 = time.perf_counter()
                loss, _ = policy.forward(batches[r % len(batches)])
                opts[k].zero_grad()
                loss.backward()
                opts[k].step()
                if r:
                    train_t[k].append(time.perf_counter() - t0)
            if r <= reps:
                policy.eval()
                t0 = time.perf_counter()
                chunk = policy.predict_action_chunk(obs[r % len(obs)])
                if r:
                    lat[k].append(1e3 * (time.perf_counter() - t0))
                assert chunk.shape[:2] == (1, policy.config.chunk_size)
    out = {}
    for k in setups:
        t = sorted(lat[k])
        out[k] = {
            "train_sps": bs / statistics.median(train_t[k]),
            "lat_med": statistics.median(t),
            "lat_p90": t[min(len(t) - 1, int(0.9 * len(t)))],
        }
    return out


# ----------------------------------------------------------------------------------------------------------
# Ablation: variants trained side by side on the same batches, judged by the offline gate
# ----------------------------------------------------------------------------------------------------------


def parse_variants(spec: list[str]) -> dict[str, dict]:
    """`name:key=value,key=value` strings -> {name: {key: value}} (values parsed as JSON when they parse)."""
    out = {}
    for item in spec:
        name, _, rest = item.partition(":")
        kw = {}
        for pair in filter(None, rest.split(",")):
            k, _, v = pair.partition("=")
            try:
                kw[k] = json.loads(v)
            except json.JSONDecodeError:
                kw[k] = v
        out[name] = kw
    return out


def state_dataset(repo_id: str, root: Path, chunk: int):
    """A LeRobotDataset with the action window of H = `chunk` steps (what lerobot-train builds for tok_vla)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    meta = LeRobotDataset(repo_id, root=root).meta
    return LeRobotDataset(
        repo_id, root=root, delta_timestamps={"action": [i / meta.fps for i in range(chunk)]}
    )


def build_variant(ds, seed: int, **overrides):
    """(policy, preprocessor, postprocessor, optimizer, scheduler) of one tok_vla variant on a state dataset."""
    from lerobot.policies.factory import make_policy_config, make_pre_post_processors
    from lerobot.utils.feature_utils import dataset_to_policy_features
    from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy

    cfg = make_policy_config("tok_vla", device="cpu", push_to_hub=False, **overrides)
    feats = dataset_to_policy_features(ds.meta.features)
    cfg.input_features = {k: f for k, f in feats.items() if k.startswith("observation.")}
    cfg.output_features = {"action": feats["action"]}
    torch.manual_seed(seed)
    policy = TokVLAPolicy(cfg, dataset_stats=ds.meta.stats, dataset_meta=ds.meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    opt = cfg.get_optimizer_preset().build(policy.get_optim_params())
    return policy, pre, post, opt


def heldout_gate(policy, pre, post, windows, batch_size: int = 250, limit: int | None = None) -> dict:
    """Offline gate: greedy first action vs the recorded action on every frame (per dim, per 10 frames, mean).

    `windows`: `InMemoryWindows` of demos (held-out ones: other seeds); `limit`: only the first `limit` frames.
    With ordered codes also the expected-bin readout's error (`gate_mae_expected`), whatever the policy's readout.
    """
    policy.eval()
    n = len(windows) if limit is None else min(limit, len(windows))
    errs, errs_ev, frame = [], [], []
    with torch.no_grad():
        for s in range(0, n, batch_size):
            b = windows.batch(list(range(s, min(s + batch_size, n))))
            target = b["action"][:, 0]  # (B, A) the recorded action of the frame
            frame.append(b["frame_index"].long())
            obs = pre({k: v for k, v in b.items() if k != "action"})
            policy.reset()
            errs.append((post(policy.predict_action_chunk(obs)[:, 0]) - target).abs())
            if policy.code_values is not None:  # the expected bin value (softmax . centres), for comparison
                ev = policy.expected_actions(policy.action_logits(obs))[:, 0]  # (B, A)
                errs_ev.append((ev - target).abs())
    policy.train()
    e, f = torch.cat(errs), torch.cat(frame)  # (N, A), (N,)
    by_frame = {f"{lo}-{lo + 9}": round(float(e[(f >= lo) & (f < lo + 10)].mean()), 4)
                for lo in range(0, int(f.max()) + 1, 10)}  # fmt: skip
    out = {"gate_mae": float(e.mean()), "gate_mae_per_dim": [round(float(x), 4) for x in e.mean(0)],
           "gate_mae_by_frame": by_frame}  # fmt: skip
    if errs_ev:
        out["gate_mae_expected"] = round(float(torch.cat(errs_ev).mean()), 4)
    return out


def gate_main(args) -> int:
    """The offline gate of a saved checkpoint on held-out demos (and, with --train, on its first training frames)."""
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy

    from lerobot_embodied.fast_data import InMemoryWindows
    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    torch.set_num_threads(1)
    policy = TokVLAPolicy.from_pretrained(args.gate)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(args.gate))
    chunk = policy.config.chunk_size
    t0 = time.process_time()
    sets = [("heldout", args.heldout, args.heldout_repo_id, None)]
    if args.train:
        sets.append(("train", args.train, args.train_repo_id, args.train_frames))
    for name, root, repo, limit in sets:
        windows = InMemoryWindows(state_dataset(repo, root, chunk))
        row = {"set": name, "frames": len(windows) if limit is None else min(limit, len(windows)),
               "readout": policy.config.action_readout, **heldout_gate(policy, pre, post, windows, limit=limit)}  # fmt: skip
        print(json.dumps(row), flush=True)
    print(f"cpu_s {time.process_time() - t0:.1f}; 1-min load {os.getloadavg()[0]:.1f}", flush=True)
    return 0


def gate_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description="the offline gate of a tok_vla checkpoint on recorded demos")
    ap.add_argument("--gate", type=Path, required=True, help="a saved tok_vla folder (pretrained_model)")
    ap.add_argument("--heldout", type=Path, required=True, help="root of held-out demos (other seeds)")
    ap.add_argument("--heldout-repo-id", default="local/push_ho")
    ap.add_argument("--train", type=Path, default=None, help="root of the training demos (optional)")
    ap.add_argument("--train-repo-id", default="local/learning_fetchpush_v4")
    ap.add_argument("--train-frames", type=int, default=1000)
    return ap.parse_args(argv)


def ablate_main(args) -> int:
    """Train every `--variant` round-robin on the same batches; print the held-out offline gate of each."""
    from lerobot.optim.schedulers import CosineAnnealingWithWarmupSchedulerConfig  # noqa: F401 (preset type)

    from lerobot_embodied.fast_data import InMemoryWindows

    torch.set_num_threads(1)
    variants = parse_variants(args.variant)
    first = next(iter(variants.values()))
    chunk = int(first.get("chunk_size", 8))
    if any(int(v.get("chunk_size", 8)) != chunk for v in variants.values()):
        raise SystemExit("--variant: every variant must share chunk_size (one action window).")
    ds = state_dataset(args.repo_id, args.data, chunk)
    ho = state_dataset(args.heldout_repo_id, args.heldout, chunk)
    windows, ho_windows = InMemoryWindows(ds), InMemoryWindows(ho)
    runs = {}
    for name, kw in variants.items():
        policy, pre, post, opt = build_variant(ds, args.seed, **kw)
        sched = policy.config.get_scheduler_preset().build(opt, args.steps)
        runs[name] = {"policy": policy, "pre": pre, "post": post, "opt": opt, "sched": sched, "cpu": 0.0,
                      "loss": [], "K": policy.n_action_tokens, "kw": kw}  # fmt: skip
    g = torch.Generator().manual_seed(args.seed)
    rows = []
    for step in range(1, args.steps + 1):
        idx = torch.randint(0, len(windows), (args.batch_size,), generator=g).tolist()
        raw = windows.batch(idx)
        for r in runs.values():
            t0 = time.process_time()
            batch = r["pre"](dict(raw))
            loss, info = r["policy"].forward(batch)
            r["opt"].zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(
                r["policy"].get_optim_params(), r["policy"].config.optimizer_grad_clip_norm
            )
            r["opt"].step()
            r["sched"].step()
            r["cpu"] += time.process_time() - t0
            r["loss"].append(info.get("first_action_mae", float("nan")))
        if step % args.eval_every == 0 or step == args.steps:
            for name, r in runs.items():
                gate = heldout_gate(r["policy"], r["pre"], r["post"], ho_windows)
                train_gate = statistics.fmean(r["loss"][-50:])
                row = {"variant": name, "step": step, **gate, "train_first_action_mae": round(train_gate, 4),
                       "cpu_s_per_step": round(r["cpu"] / step, 4), "K": r["K"], "flags": r["kw"]}  # fmt: skip
                rows.append(row)
                print(json.dumps(row), flush=True)
            print(f"load {Path('/proc/loadavg').read_text().split()[0]}", flush=True)
    if args.save:
        for name, r in runs.items():
            r["policy"].save_pretrained(args.save / name)
            r["pre"].save_pretrained(args.save / name)
            r["post"].save_pretrained(args.save / name)
    if args.json:
        args.json.write_text(json.dumps({"rows": rows}, indent=1))
    return 0


def step_speed_main(steps: int = 40, warmup: int = 10, batch_size: int = 64) -> int:
    """CPU-s per training step: tok_vla vs rh_diffusion at their defaults on FetchPush's state shapes.

    State (10,) + environment state (15,), action (4,), random inputs in [-1, 1]; forward + backward + AdamW,
    round-robin in one process (load hits both alike), median over `steps - warmup` steps, one torch thread.
    """
    import os

    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.factory import get_policy_class, make_policy_config

    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    torch.set_num_threads(1)
    feats = {
        "observation.state": PolicyFeature(FeatureType.STATE, (10,)),
        "observation.environment_state": PolicyFeature(FeatureType.ENV, (15,)),
    }
    runs = {}
    g = torch.Generator().manual_seed(0)
    for kind in ("tok_vla", "rh_diffusion"):
        cfg = make_policy_config(kind, device="cpu", push_to_hub=False)
        cfg.input_features = dict(feats)
        cfg.output_features = {"action": PolicyFeature(FeatureType.ACTION, (4,))}
        policy = get_policy_class(kind)(cfg)
        n_obs, horizon = getattr(cfg, "n_obs_steps", 1), getattr(cfg, "horizon", None) or cfg.chunk_size
        b = {
            "action": torch.rand(batch_size, horizon, 4, generator=g) * 2 - 1,
            "action_is_pad": torch.zeros(batch_size, horizon, dtype=torch.bool),
            "task": ["push the block to the red target"] * batch_size,
        }
        for k, f in feats.items():
            shape = (batch_size, n_obs, f.shape[0]) if n_obs > 1 else (batch_size, f.shape[0])
            b[k] = torch.rand(shape, generator=g) * 2 - 1
        runs[kind] = (policy, torch.optim.AdamW(policy.parameters(), 1e-3), b, [])
    for i in range(steps):
        for policy, opt, b, times in runs.values():
            t0 = time.process_time()
            loss, _ = policy.forward(b)
            opt.zero_grad()
            loss.backward()
            opt.step()
            if i >= warmup:
                times.append(time.process_time() - t0)
    med = {k: statistics.median(r[3]) for k, r in runs.items()}
    print(
        f"CPU-s per batch-{batch_size} step: tok_vla {med['tok_vla']:.4f}, rh_diffusion {med['rh_diffusion']:.4f}, "
        f"ratio {med['tok_vla'] / med['rh_diffusion']:.2f} (1-min load {os.getloadavg()[0]:.1f})"
    )
    return 0


# ----------------------------------------------------------------------------------------------------------
# By success: variants trained by `lerobot train` and evaluated by `lerobot eval` (bench/learning.py's machinery)
# ----------------------------------------------------------------------------------------------------------


def variant_flags(kw: dict) -> list[str]:
    """`{key: value}` policy overrides -> `policy.key=value` flags of `lerobot train` (lists as `[a,b]`)."""
    out = []
    for k, v in kw.items():
        if isinstance(v, list):
            v = "[" + ",".join(str(x) for x in v) + "]"
        elif isinstance(v, bool):
            v = str(v).lower()
        out.append(f"policy.{k}={v}")
    return out


def step_latency_ms(ckpt: Path, root: Path, repo_id: str, n: int = 40) -> dict:
    """Per-step latency at batch 1 of one checkpoint (:func:`step_latencies_ms` with one entry)."""
    return step_latencies_ms({"ckpt": ckpt}, root, repo_id, n)["ckpt"]


def step_latencies_ms(ckpts: dict[str, Path], root: Path, repo_id: str, n: int = 40) -> dict[str, dict]:
    """Per-step latency at batch 1 (`select_action` with Ta = 1 re-plans every step: one chunk per step), 1 thread.

    On `n` seeded frames of the demos at `root` through each checkpoint's own processors, the checkpoints measured
    round-robin (one frame of each in turn, so load hits them alike); per checkpoint the median and p90 in ms, K and
    the mean number of non-pad tokens per chunk (FAST pads its variable-length chunks to K).
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy

    torch.set_num_threads(1)
    loaded = {}
    for name, ckpt in ckpts.items():
        policy = TokVLAPolicy.from_pretrained(ckpt)
        pre, _ = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
        loaded[name] = (policy, pre, [], [])
    ds = LeRobotDataset(repo_id, root=root)
    idx = torch.randint(0, len(ds), (n + 1,), generator=torch.Generator().manual_seed(1)).tolist()
    for i, j in enumerate(idx):
        row = ds[j]
        for policy, pre, times, used in loaded.values():
            keys = [*policy.config.state_keys(), *policy.config.image_features]
            obs = pre({**{k: row[k][None] for k in keys}, "task": [row["task"]]})
            policy.reset()
            t0 = time.perf_counter()
            with torch.no_grad():
                policy.select_action(obs)
            if i:  # the first frame warms up
                times.append(1e3 * (time.perf_counter() - t0))
            codes = policy.planned_tokens()
            pad = policy.vocab.pad_code
            used.append(int(codes.numel() if pad is None else (codes != pad).sum()))
    out = {}
    for name, (policy, _, times, used) in loaded.items():
        t = sorted(times)
        out[name] = {"lat_med_ms": statistics.median(t), "lat_p90_ms": t[int(0.9 * (len(t) - 1))],
                     "K": policy.n_action_tokens, "tokens_used": statistics.fmean(used)}  # fmt: skip
    return out


def latency_main(args) -> int:
    """`--latency NAME=CKPT ...`: per-step latency and tokens per chunk of saved checkpoints, round-robin."""
    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    ckpts = {}
    for item in args.latency:
        name, sep, path = item.partition("=")
        if not sep:
            raise SystemExit(f"--latency takes NAME=CHECKPOINT_DIR, got {item!r}.")
        ckpts[name] = Path(path)
    t0 = time.process_time()
    rows = step_latencies_ms(ckpts, args.data, args.repo_id, n=args.frames)
    for name, row in rows.items():
        print(json.dumps({"checkpoint": name, **{k: round(v, 2) for k, v in row.items()}}), flush=True)
    print(f"cpu_s {time.process_time() - t0:.1f}; 1-min load {os.getloadavg()[0]:.1f}", flush=True)
    if args.json:
        args.json.write_text(
            json.dumps({"frames": args.frames, "load": os.getloadavg()[0], "rows": rows}, indent=1)
        )
    return 0


def latency_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description="per-step latency of tok_vla checkpoints (batch 1, 1 thread)")
    ap.add_argument(
        "--latency", nargs="+", required=True, metavar="NAME=CKPT", help="saved pretrained_model dirs"
    )
    ap.add_argument("--data", type=Path, required=True, help="root of demos whose frames are fed")
    ap.add_argument("--repo-id", default="local/learning_fetchpush_v4")
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--json", type=Path, default=None)
    return ap.parse_args(argv)


def success_main(args) -> int:
    """Each `--variant`: one `lerobot train policy=tok_vla [flags]` run, `lerobot eval` on 100 unseen seeds.

    The demos, evaluation seeds, floor, Wilson intervals and `beyond floor` are bench/learning.py's (the same
    recording: task FetchPush-v4, seed `--seed`, repo `local/learning_fetchpush_v4`); McNemar exact, paired by
    seed, against the first variant. Training CPU-s: user + sys of the `lerobot train` process (start-up included).
    """
    import resource

    import learning  # bench/learning.py (the bench folder is on sys.path)
    from lerobot_embodied_eval.two_arm import PairedCounts, mcnemar_exact

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    variants = parse_variants(args.variant)
    task = learning.TASKS[args.task]
    cfg = learning.env_config(task)
    slug = args.task.lower().replace("-", "_")
    root = args.work / slug / "demos"
    if not (root / "meta" / "info.json").exists():  # an earlier run's recording (same seed) is reused
        root, _ = record_demos(RecordDemosConfig(env=cfg, episodes=args.episodes, repo_id=f"local/learning_{slug}",
                                                 root=str(root), seed=args.seed))  # fmt: skip
    seeds = list(range(learning.EVAL_SEED, learning.EVAL_SEED + args.eval_episodes))
    floor = learning.do_nothing_floor(cfg, seeds)
    print(f"{args.task}: {args.episodes} demos; do-nothing floor {sum(floor)}/{len(floor)}", flush=True)
    rows = []
    for name, kw in variants.items():
        out = args.work / slug / f"tok_vla_{name}_s{args.train_seed}"
        flags = ["policy=tok_vla", *variant_flags(kw), *task.env_flags, "env_eval_freq=0"]
        load0 = os.getloadavg()[0]
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        tr = learning.train(flags, Path(root), f"local/learning_{slug}", out / "train", args.steps,
                            threads=1, seed=args.train_seed, log_freq=max(args.steps // 4, 1))  # fmt: skip
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        load1 = os.getloadavg()[0]
        ckpt = learning.checkpoint_dir(out / "train", args.steps)
        gates = [float(x) for x in __import__("re").findall(r"first_action_mae:([0-9.]+)", tr.log)]
        outcomes = learning.evaluate(ckpt, list(task.env_flags), out / "eval", args.eval_episodes, threads=1,
                                     seed=learning.EVAL_SEED)  # fmt: skip
        k_b, n_b = learning.beyond_floor(outcomes, floor)
        row = {"variant": name, "flags": flags[1 : 1 + len(kw)], "steps": args.steps, "train_seed": args.train_seed,
               "train_s": round(learning.checkpoint_seconds(tr, ckpt), 1),
               "train_cpu_s": round(ru1.ru_utime + ru1.ru_stime - ru0.ru_utime - ru0.ru_stime, 1),
               "load": [round(load0, 2), round(load1, 2)], "train_log_first_action_mae": gates[-1:] or None,
               "successes": sum(outcomes), "trials": len(outcomes), "floor": sum(floor), "beyond_k": k_b,
               "beyond_n": n_b, "outcomes": [int(o) for o in outcomes],
               **step_latency_ms(ckpt, Path(root), f"local/learning_{slug}")}  # fmt: skip
        if rows:
            pc = PairedCounts.from_outcomes(rows[0]["outcomes"], row["outcomes"])
            row["mcnemar_p_vs_first"] = float(mcnemar_exact(pc).pvalue)
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "outcomes"}), flush=True)
        print(f"{name}: success {learning._rate(row['successes'], row['trials'])}, floor {row['floor']}, beyond "
              f"{learning._rate(k_b, n_b)}; train {row['train_s']} s loop, {row['train_cpu_s']} CPU-s; load "
              f"{row['load']}", flush=True)  # fmt: skip
        if args.json:
            args.json.write_text(
                json.dumps({"task": args.task, "episodes": args.episodes, "rows": rows}, indent=1)
            )
    return 0


def success_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description="tok_vla variants by success (lerobot train + lerobot eval)")
    ap.add_argument("--success", action="store_true")
    ap.add_argument("--task", default="FetchPush-v4")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument(
        "--variant", action="append", required=True, help="name:key=value,key=value (policy keys)"
    )
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--eval-episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0, help="demo recording seed (bench/learning.py's)")
    ap.add_argument("--train-seed", type=int, default=0)
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--json", type=Path, default=None)
    return ap.parse_args(argv)


def ablate_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        description="tok_vla ablation on state demos, judged by the held-out offline gate"
    )
    ap.add_argument("--ablate", action="store_true")
    ap.add_argument("--data", type=Path, required=True, help="root of the training demos")
    ap.add_argument("--repo-id", default="local/push")
    ap.add_argument("--heldout", type=Path, required=True, help="root of held-out demos (other seeds)")
    ap.add_argument("--heldout-repo-id", default="local/push_ho")
    ap.add_argument(
        "--variant", action="append", required=True, help="name:key=value,key=value (policy keys)"
    )
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--eval-every", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", type=Path, default=None)
    ap.add_argument("--json", type=Path, default=None)
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--ablate" in argv:
        return ablate_main(ablate_args(argv))
    if "--gate" in argv:
        return gate_main(gate_args(argv))
    if "--success" in argv:
        return success_main(success_args(argv))
    if "--step-speed" in argv:
        return step_speed_main()
    if "--latency" in argv:
        return latency_main(latency_args(argv))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", type=Path, default=Path("/tmp/tok_vla_bench"))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--image-size", type=int, default=32)
    ap.add_argument("--chunk", type=int, default=16, help="H")
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--train-steps", type=int, default=15)
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--rvq-steps", type=int, default=300)
    ap.add_argument("--threads", default="1,2", help="comma-separated torch thread counts")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--write-results", action="store_true")
    args = ap.parse_args(argv)

    root = record(args.work / "ds", args.episodes, seed=0, size=args.image_size)
    toks = fit_tokenizers(root, args.chunk, args.rvq_steps)
    threads = [int(t) for t in args.threads.split(",")]
    setups, pre, ds = {}, None, None
    for name, tok in toks.items():
        for decoding in ("autoregressive", "parallel"):
            policy, pre, ds = build(
                root, tok, chunk_size=args.chunk, n_action_steps=args.chunk // 2, decoding=decoding,
                tiny_image_size=args.image_size,
            )  # fmt: skip
            setups[(name, decoding)] = policy
    batches = prefetch(pre, ds, args.batch_size, args.train_steps + 1)
    obs = frames(pre, ds, args.reps + 1)
    results = []  # dicts: tokenizer, decoding, threads, K, train_sps, lat_med, lat_p90
    for n in threads:
        torch.set_num_threads(n)
        measured = interleaved(setups, batches, obs, args.reps, args.train_steps)
        for (name, decoding), m in measured.items():
            policy = setups[(name, decoding)]
            row = {"tokenizer": name, "decoding": decoding, "threads": n, "K": policy.n_action_tokens,
                   "params_M": sum(p.numel() for p in policy.parameters()) / 1e6, **m}  # fmt: skip
            results.append(row)
            print(json.dumps(row), flush=True)

    def get(tok, dec, n):
        return next(r for r in results if (r["tokenizer"], r["decoding"], r["threads"]) == (tok, dec, n))

    load = os.getloadavg()[0]
    lines = [
        SECTION,
        "",
        f"Command: `python bench/tok_vla.py{' ' + ' '.join(argv) if argv else ''}` (CPU: {os.cpu_count()} visible "
        f"cores, shared; 1-min load average {load:.1f} at the end; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}). "
        f"Dataset: {args.episodes} scripted FetchPush-v4 episodes, {args.image_size} px camera + state, "
        f"recorded with `lerobot_embodied.record`. Tiny backbone (PaliGemma: SigLIP 1 layer x 32, Gemma 2 layers x "
        f"64), H={args.chunk}, A=4; uniform = 256 bins (K = H * A), rvq = 4 levels x 2 latents x 256 codes "
        f"({args.rvq_steps} fit steps). Train: batch {args.batch_size}, median of {args.train_steps} steps, batches "
        f"prefetched. Latency: batch 1, `predict_action_chunk`, {args.reps} frames. The four setups are measured "
        "round-robin (one step / one chunk of each in turn), so load from other processes hits them alike.",
        "",
        "| tokenizer | K | decoding | threads | train samples/s | chunk latency median (p90) |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['tokenizer']} | {r['K']} | {r['decoding']} | {r['threads']} | {r['train_sps']:.1f} | "
            f"{r['lat_med']:.1f} ms ({r['lat_p90']:.1f}) |"
        )
    lines += ["", "| ratio | " + " | ".join(f"{n} thread{'s' if n > 1 else ''}" for n in threads) + " |"]
    lines.append("|---|" + "---|" * len(threads))
    rows_json = []
    ratio_specs = [
        ("chunk latency speed-up, rvq over uniform (autoregressive)", ("uniform", "autoregressive"),
         ("rvq", "autoregressive"), "lat_med", True),
        ("chunk latency speed-up, parallel over autoregressive (uniform)", ("uniform", "autoregressive"),
         ("uniform", "parallel"), "lat_med", True),
        ("chunk latency speed-up, parallel over autoregressive (rvq)", ("rvq", "autoregressive"),
         ("rvq", "parallel"), "lat_med", True),
        ("train samples/s, rvq over uniform (autoregressive)", ("uniform", "autoregressive"),
         ("rvq", "autoregressive"), "train_sps", False),
    ]  # fmt: skip
    for label, ref, ours, key, lower_is_better in ratio_specs:
        cells = []
        for n in threads:
            a, b = get(*ref, n)[key], get(*ours, n)[key]
            ratio = a / b if lower_is_better else b / a
            cells.append(f"{ratio:.2f}x")
            unit = "ms" if key == "lat_med" else "samples/s"
            rows_json.append(
                {
                    "measure": f"{label}, {n} thread(s)",
                    "ours": f"{b:.1f} {unit}",
                    "reference": f"{a:.1f} {unit}",
                    "ratio": round(ratio, 3),
                    "note": f"K {get(*ours, n)['K']} vs {get(*ref, n)['K']}",
                }
            )
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    print("\n" + text)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows_json, "results": results}, indent=2) + "\n")
    if args.write_results:
        write_results_block("tok_vla", "python bench/tok_vla.py --write-results", text, path=RESULTS)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
