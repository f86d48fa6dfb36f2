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
    python bench/tok_vla.py --write-results       # also rewrite the `## tok_vla` section of RESULTS.md

Multi-task (`run_multitask`): one policy trained on FetchReach + FetchPush demos with their instructions, each
task evaluated with its own and with the other's instruction (paired seeds) and FetchPush's do-nothing floor:
    python bench/tok_vla.py --multitask [--episodes 300 --steps 5000 --eval-episodes 30] [--json r.json]
        [--save DIR] [--write-results]           # `## tok_vla multi-task` section; ~15-40 min on 2 shared cores
        [--early-weight W --early-frames F]     # draw each episode's first F frames with weight W (default uniform)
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


def main(argv: list[str] | None = None) -> int:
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
        write_results(text)
    return 0


def write_results(text: str) -> None:
    """Replace the `## tok_vla` section of RESULTS.md (up to the next `## `), or append it."""
    old = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n"
    lines = old.splitlines(keepends=True)
    start = next((i for i, ln in enumerate(lines) if ln.rstrip() == SECTION), None)
    if start is None:
        RESULTS.write_text(old.rstrip("\n") + "\n\n" + text)
        return
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    RESULTS.write_text("".join(lines[:start]) + text + "\n" + "".join(lines[end:]))


# ----------------------------------------------------------------------------------------------------------
# Multi-task: one policy, FetchReach + FetchPush, the instruction picks the task
# ----------------------------------------------------------------------------------------------------------

MT_TASKS = ("FetchReach-v4", "FetchPush-v4")
MT_SECTION = "## tok_vla multi-task"


def record_task(root: Path, task: str, episodes: int, seed: int, size: int) -> Path:
    """Record `episodes` scripted `task` demos (pixels_agent_pos, `size` px camera) at root, once."""
    if (root / "meta" / "info.json").exists():
        return root
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied.plugins import register_plugins
    from lerobot_embodied.record import RecordDemosConfig, record_demos

    register_plugins()
    env_cfg = EnvConfig.get_choice_class("fetch")(
        task=task, obs_type="pixels_agent_pos", observation_height=size, observation_width=size
    )
    cfg = RecordDemosConfig(
        env=env_cfg, episodes=episodes, repo_id="local/fetch_mt", root=str(root), seed=seed
    )
    return Path(record_demos(cfg)[0])


def load_frames(root: Path, chunk: int) -> dict:
    """Every frame of a recorded dataset in memory: image uint8 (N, 3, S, S), state (N, 10), action (N, H, A).

    Action chunks are the next H expert labels (LeRobot's delta_timestamps; past the episode end the last label
    is repeated, as lerobot-train does). Also returns each frame's index within its episode, the goal position
    (N, 3), the episode's task string and the dataset's meta.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

    meta = LeRobotDataset("local/fetch_mt", root=root).meta
    ds = LeRobotDataset(
        "local/fetch_mt", root=root, delta_timestamps={ACTION: [i / meta.fps for i in range(chunk)]}
    )
    loader = torch.utils.data.DataLoader(ds, batch_size=256, shuffle=False)
    images, states, actions, frame_index, tasks, goals = [], [], [], [], [], []
    for b in loader:
        images.append((b[OBS_IMAGE] * 255).round().to(torch.uint8))
        states.append(b[OBS_STATE])
        goals.append(
            b[OBS_ENV_STATE][:, -3:]
        )  # Fetch environment_state ends with the goal (3,) in every task
        actions.append(b[ACTION])
        frame_index.append(b["frame_index"].long())
        tasks += list(b["task"])
    return {
        "image": torch.cat(images),  # (N, 3, S, S) uint8
        "state": torch.cat(states),  # (N, Ds)
        "action": torch.cat(actions),  # (N, H, A)
        "frame_index": torch.cat(frame_index),  # (N,) step within its episode
        "goal": torch.cat(goals),  # (N, 3) the task's goal position (privileged; only for --goal-aux-weight)
        "task": tasks,
        "meta": meta,
    }


def combined_stats(metas) -> dict:
    """State and action statistics over several datasets (one normalization for every task), by LeRobot's own
    ``aggregate_stats``; the tasks' environment states differ in size, so only the keys they share."""
    from lerobot.datasets.compute_stats import aggregate_stats

    return aggregate_stats([{k: m.stats[k] for k in ("observation.state", "action")} for m in metas])


def early_frame_weights(
    frame_index: torch.Tensor, early_weight: float, early_frames: int
) -> torch.Tensor | None:
    """Training-frame sampling weights: `early_weight` for the first `early_frames` frames of each episode, 1 else.

    Args:
        frame_index: (N,) each frame's step within its episode.
        early_weight: weight of the early frames (> 0); 1 means uniform sampling.
        early_frames: how many frames from each episode's start count as early (>= 0).

    Returns:
        (N,) float64 weights, or None when they are all 1 (W = 1 or F = 0: the uniform `torch.randint` draw, so
        the default run stays bit-identical to the one before this option).
    """
    if not early_weight > 0:
        raise ValueError(f"early_weight={early_weight} must be > 0 (1 = uniform sampling).")
    if early_frames < 0:
        raise ValueError(f"early_frames={early_frames} must be >= 0 (0 = uniform sampling).")
    if early_weight == 1 or early_frames == 0:
        return None
    return torch.where(frame_index < early_frames, float(early_weight), 1.0).double()  # (N,)


def draw_batch(
    n: int, batch_size: int, generator: torch.Generator, weights: torch.Tensor | None
) -> torch.Tensor:
    """(batch_size,) training-frame indices in [0, n): uniform (`weights` None) or by `weights`, with replacement.

    The weighted draw is the one `torch.utils.data.WeightedRandomSampler(weights, batch_size, replacement=True,
    generator=generator)` makes (`torch.multinomial`), one call per training step.
    """
    if weights is None:
        return torch.randint(0, n, (batch_size,), generator=generator)
    if weights.shape != (n,):
        raise ValueError(
            f"weights has shape {tuple(weights.shape)}; expected ({n},), one per training frame."
        )
    return torch.multinomial(weights, batch_size, replacement=True, generator=generator)


def _first_actions(policy, pre, frames: dict) -> dict:
    """The policy's first action on the first frame of each episode in `frames` (own instruction) vs the expert's.

    All episodes start from the same arm pose, so on these frames only the goal (seen in the image) tells them
    apart: a goal-independent first action means the goal does not reach the action tokens. Position part (:3).
    """
    from lerobot.utils.constants import OBS_IMAGE, OBS_STATE

    sel = torch.nonzero(frames["frame_index"] == 0).flatten()
    o = pre({OBS_IMAGE: frames["image"][sel].float() / 255, OBS_STATE: frames["state"][sel],
             "task": [frames["task"][0]] * len(sel)})  # fmt: skip
    policy.reset(seed=0)
    with torch.no_grad():
        pred = policy.predict_action_chunk(o)[:, 0, :3]  # (E, 3)
    expert = frames["action"][sel, 0, :3]  # (E, 3)
    cos = torch.nn.functional.cosine_similarity(pred, expert, dim=1)
    return {
        "predicted": pred.double().round(decimals=3).tolist(),
        "expert": expert.double().round(decimals=3).tolist(),
        "cosine": cos.double().round(decimals=3).tolist(),
        "predicted_spread": float(pred.std(dim=0).mean()) if len(sel) > 1 else 0.0,
    }


def _rollouts(policy, pre, post, task: str, seeds: list[int], size: int, instruction: str | None) -> dict:
    """Episodes of `task` with LeRobot's `rollout` (the lerobot-eval loop), one vector env of len(seeds) envs.

    The instruction reaches the policy the way lerobot-eval sends it (`task_description` of the env, through
    the rollout's observation["task"] and the preprocessor); `instruction` overrides the env's own. Per episode:
    success (any step, as lerobot-eval counts it), and from the simulator after the second-to-last step (the
    last one already autoresets) the gripper-to-goal and block-to-goal distances, and the mean gripper-to-block
    distance over the episode (metres).
    """
    import numpy as np
    from lerobot.envs.configs import EnvConfig
    from lerobot.envs.factory import make_env, make_env_pre_post_processors
    from lerobot.scripts.lerobot_eval import rollout

    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    env_cfg = EnvConfig.get_choice_class("fetch")(
        task=task, obs_type="pixels_agent_pos", observation_height=size, observation_width=size
    )
    env = next(iter(next(iter(make_env(env_cfg, n_envs=len(seeds), use_async_envs=False).values())).values()))
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy.config)
    subs = [e.unwrapped for e in env.envs]
    if instruction is not None:
        for e in subs:
            e.task_description = instruction
    trace = []  # per step: (n, 3) gripper, block (achieved goal), goal

    def record_positions(_env):
        obs = [e._raw._get_obs() for e in subs]
        trace.append(
            np.stack([[o["observation"][0:3], o["achieved_goal"], o["desired_goal"]] for o in obs])
        )  # (n, 3 points, 3)

    try:
        with torch.no_grad():
            data = rollout(
                env, policy, env_pre, env_post, pre, post, seeds=seeds, render_callback=record_positions
            )
    finally:
        env.close()
    done = data["done"].bool()  # (n, T) cumulative
    first = torch.cat(
        [torch.ones_like(done[:, :1]), ~done[:, :-1]], dim=1
    )  # up to and including the first done
    success = (data["success"].bool() & first).any(dim=1)
    # The vector env autoresets in the step that ends the episode (SAME_STEP), so the simulator state after the
    # last step is already the next episode's: "final" is the state after the second-to-last step.
    pos = np.stack(trace[1:-1], axis=1)  # (n, T - 1, 3 points, 3)
    grip, block, goal = pos[:, :, 0], pos[:, :, 1], pos[:, :, 2]
    return {
        "success": [bool(s) for s in success],
        "grip_goal_final": np.linalg.norm(grip[:, -1] - goal[:, -1], axis=-1).tolist(),
        "block_goal_final": np.linalg.norm(block[:, -1] - goal[:, -1], axis=-1).tolist(),
        "grip_block_mean": np.linalg.norm(grip - block, axis=-1).mean(axis=1).tolist(),
    }


class DoNothingPolicy(torch.nn.Module):
    """Zero action every step (the floor: episodes that start solved, or that the arm's drift solves)."""

    def __init__(self, config, action_dim: int):
        super().__init__()
        self.config = config
        self.action_dim = action_dim

    def reset(self):
        pass

    def select_action(self, batch: dict) -> torch.Tensor:
        n = len(batch["task"]) if "task" in batch else 1
        return torch.zeros(n, self.action_dim)  # (B, A)


def _paired(right: list[float], swapped: list[float]) -> dict:
    """Median of each arm and the Wilcoxon signed-rank p-value (two-sided) of the paired differences."""
    import numpy as np
    from scipy import stats

    d = np.asarray(swapped) - np.asarray(right)
    p = float(stats.wilcoxon(right, swapped).pvalue) if np.any(d != 0) else 1.0
    return {
        "right_median": float(np.median(right)),
        "swapped_median": float(np.median(swapped)),
        "swapped_larger": int((d > 0).sum()),
        "n": len(d),
        "wilcoxon_p": p,
    }


class GoalHead(torch.nn.Module):
    """Auxiliary readout: the backbone's image features (B, N, D) -> the goal position (B, 3), standardized."""

    def __init__(self, n_tokens: int, dim: int) -> None:
        super().__init__()
        self.linear = torch.nn.Linear(n_tokens * dim, 3)

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        return self.linear(feats.flatten(1))  # (B, N*D) -> (B, 3)


def image_features(policy, batch: dict) -> torch.Tensor:
    """The VLM's projected image features (B, N, D) for a preprocessed batch, with gradients into the vision tower."""
    enc = policy.encode_prompt(batch)
    feats = policy.vlm.get_image_features(enc["pixel_values"])
    feats = getattr(feats, "pooler_output", feats)  # transformers returns a tensor or an output object
    return feats if torch.is_tensor(feats) else feats[0]


def run_multitask(
    work: Path,
    episodes: int = 100,
    steps: int = 3000,
    eval_episodes: int = 30,
    image_size: int = 32,
    chunk: int = 8,
    n_action_steps: int = 4,
    tokenizer: str = "uniform",
    decoding: str = "parallel",
    batch_size: int = 32,
    lr: float = 1e-3,
    state_bins: int = 256,
    eval_seed: int = 10_000,
    heldout_episodes: int = 5,
    save_dir: Path | None = None,
    early_weight: float = 1.0,
    early_frames: int = 0,
    goal_aux_weight: float = 0.0,
    log=print,
    **overrides,
) -> dict:
    """Train one tiny tok_vla on FetchReach + FetchPush demos with their instructions, evaluate every pairing.

    Demos: `episodes` scripted episodes per task (camera `image_size` px + agent_pos, instruction = the env's
    task description). Training: `steps` AdamW steps (OneCycle to `lr`) on shuffled frames of both tasks; with
    `early_weight` W != 1 the frames are drawn with replacement, weight W for the first `early_frames` frames of each
    episode (where FetchReach's reach happens and the goal must come from the pixels) and 1 for the rest. With
    `goal_aux_weight` w > 0 the loss adds w x the MSE of a linear readout of the image features to the
    (standardized) goal position: a privileged training signal that asks the vision tower to see the goal; the
    policy and its inputs at test time are unchanged (the head is dropped).
    Evaluation (same seeds `eval_seed + j` for every arm, so arms are paired): each task with its own
    instruction and with the other task's, plus FetchPush with a do-nothing policy (the floor).

    Returns: a JSON-able report (settings, loss curve ends, per-arm success with Wilson 95% intervals, paired
    distance tests, timings).
    """
    import numpy as np
    from lerobot.policies.factory import make_pre_post_processors
    from lerobot.utils.constants import ACTION, OBS_IMAGE, OBS_STATE
    from lerobot_embodied_eval.intervals import proportion_ci
    from lerobot_policy_tok_vla.modeling_tok_vla import TokVLAPolicy
    from tqdm import trange

    if not goal_aux_weight >= 0:
        raise ValueError(f"goal_aux_weight={goal_aux_weight} must be >= 0 (0 = no auxiliary goal loss).")
    t_start = time.perf_counter()
    data = {}
    for i, task in enumerate(MT_TASKS):
        root = record_task(
            work / f"{task}_{episodes}ep_{image_size}px", task, episodes, seed=1000 * i, size=image_size
        )
        data[task] = load_frames(root, chunk)
        log(f"{task}: {len(data[task]['task'])} frames, instruction {data[task]['task'][0]!r}")
    instructions = {t: d["task"][0] for t, d in data.items()}
    heldout = {}  # expert demos on the evaluation seeds: action error on frames the policy never trained on
    for task in MT_TASKS:
        root = record_task(work / f"{task}_heldout{eval_seed}_{heldout_episodes}ep_{image_size}px", task,
                           heldout_episodes, seed=eval_seed, size=image_size)  # fmt: skip
        heldout[task] = load_frames(root, chunk)
    t_data = time.perf_counter() - t_start

    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.factory import make_policy_config

    cfg = make_policy_config(
        "tok_vla",
        device="cpu",
        push_to_hub=False,
        chunk_size=chunk,
        n_action_steps=n_action_steps,
        decoding=decoding,
        action_tokenizer=tokenizer,
        tiny_image_size=image_size,
        state_bins=state_bins,
        tiny_extra_words=" ".join(instructions.values()).split(),
        **overrides,
    )
    cfg.input_features = {
        OBS_IMAGE: PolicyFeature(FeatureType.VISUAL, (3, image_size, image_size)),
        OBS_STATE: PolicyFeature(FeatureType.STATE, tuple(data[MT_TASKS[0]]["state"].shape[1:])),
    }
    cfg.output_features = {
        ACTION: PolicyFeature(FeatureType.ACTION, tuple(data[MT_TASKS[0]]["action"].shape[2:]))
    }
    stats = combined_stats([d["meta"] for d in data.values()])
    tok = None
    if tokenizer != "uniform":
        from lerobot_policy_tok_vla.tokenizers import make_tokenizer

        chunks = torch.cat([d["action"] for d in data.values()]).numpy()  # (N, H, A)
        opts = {"rvq": {"levels": 4, "codebook_size": 256, "latents": 2, "steps": 1000, "batch_size": 256,
                        "progress": False}}.get(tokenizer, {})  # fmt: skip
        tok = make_tokenizer(tokenizer, **opts).fit(chunks)
    torch.manual_seed(0)
    policy = TokVLAPolicy(cfg, dataset_stats=stats, action_tokenizer=tok)
    pre, post = make_pre_post_processors(cfg, dataset_stats=stats)

    image = torch.cat([d["image"] for d in data.values()])
    state = torch.cat([d["state"] for d in data.values()])
    action = torch.cat([d["action"] for d in data.values()])
    tasks = [t for d in data.values() for t in d["task"]]
    n = len(tasks)
    frame_index = torch.cat([d["frame_index"] for d in data.values()])  # (N,)
    weights = early_frame_weights(frame_index, early_weight, early_frames)  # (N,) or None: uniform
    w = torch.ones(n, dtype=torch.float64) if weights is None else weights
    early_share = float(
        w[frame_index < early_frames].sum() / w.sum()
    )  # expected share of early-frame samples
    if weights is not None:
        log(
            f"early-frame oversampling: weight {early_weight} on frames < {early_frames}, {early_share:.0%} of draws"
        )
    g = torch.Generator().manual_seed(0)
    params = list(policy.get_optim_params())
    goal = torch.cat([d["goal"] for d in data.values()]).float()  # (N, 3)
    goal_mu, goal_sd = goal.mean(0), goal.std(0).clamp_min(1e-3)
    head = None
    if goal_aux_weight > 0:
        with torch.no_grad():
            probe = pre({OBS_IMAGE: image[:2].float() / 255, OBS_STATE: state[:2], "task": tasks[:2]})
            n_tok, dim = image_features(policy, probe).shape[1:]
        head = GoalHead(n_tok, dim)
        params += list(head.parameters())
        log(f"auxiliary goal loss: weight {goal_aux_weight}, readout of {n_tok} x {dim} image features")
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=lr, total_steps=steps, pct_start=max(0.05, 3 / steps)
    )
    policy.train()
    losses, accs, aux_losses = [], [], []
    t0 = time.perf_counter()
    bar = trange(steps, desc="multi-task training", mininterval=10)
    for step in bar:
        idx = draw_batch(n, batch_size, g, weights)  # (B,)
        batch = pre(
            {
                OBS_IMAGE: image[idx].float() / 255,
                OBS_STATE: state[idx],
                ACTION: action[idx],
                "task": [tasks[i] for i in idx.tolist()],
            }
        )
        loss, info = policy.forward(batch)
        if head is not None:
            target = (goal[idx] - goal_mu) / goal_sd  # (B, 3)
            aux = torch.nn.functional.mse_loss(head(image_features(policy, batch)), target)
            aux_losses.append(aux.item())
        total = loss if head is None else loss + goal_aux_weight * aux
        opt.zero_grad()
        total.backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        sched.step()
        losses.append(loss.item())
        accs.append(info["token_accuracy"])
        if (step + 1) % 100 == 0:
            bar.set_postfix(loss=f"{np.mean(losses[-100:]):.3f}", acc=f"{np.mean(accs[-100:]):.2f}")
    t_train = time.perf_counter() - t0
    policy.eval()
    log(
        f"trained {steps} steps in {t_train:.0f} s: loss {np.mean(losses[:20]):.3f} -> {np.mean(losses[-100:]):.3f}"
    )

    # Same observations (recorded FetchReach frames), both instructions: the language pathway on its own.
    reach = data[MT_TASKS[0]]
    pick = torch.linspace(0, len(reach["task"]) - 1, 64).long()
    obs = pre(
        {OBS_IMAGE: reach["image"][pick].float() / 255, OBS_STATE: reach["state"][pick], "task": [""] * 64}
    )
    chunks_by = {}
    for task, text in instructions.items():
        policy.reset(seed=0)
        chunks_by[task] = policy.predict_action_chunk({**obs, "task": [text] * 64})  # (64, H, A)
    frame_err = {t: float((c - reach["action"][pick]).abs().mean()) for t, c in chunks_by.items()}

    def chunk_error(frames: dict, n_frames: int = 64) -> float:
        """Mean abs error of the predicted chunks to the expert's, own instruction, on `n_frames` spread frames."""
        sel = torch.linspace(0, len(frames["task"]) - 1, n_frames).long()
        o = pre({OBS_IMAGE: frames["image"][sel].float() / 255, OBS_STATE: frames["state"][sel],
                 "task": [frames["task"][0]] * n_frames})  # fmt: skip
        policy.reset(seed=0)
        return float((policy.predict_action_chunk(o) - frames["action"][sel]).abs().mean())

    fit_err = {t: {"train": chunk_error(data[t]), "heldout": chunk_error(heldout[t])} for t in MT_TASKS}
    log(f"chunk abs error, train vs held-out frames: {fit_err}")
    first_actions = {t: _first_actions(policy, pre, heldout[t]) for t in MT_TASKS}
    log(f"first-frame actions on the held-out demos: {first_actions}")
    if save_dir is not None:
        policy.save_pretrained(save_dir)
        pre.save_pretrained(save_dir)
        post.save_pretrained(save_dir)

    seeds = [eval_seed + j for j in range(eval_episodes)]
    t0 = time.perf_counter()
    arms = {}
    for task in MT_TASKS:
        other = next(t for t in MT_TASKS if t != task)
        for label, text in (("own", None), ("swapped", instructions[other])):
            arms[f"{task} {label}"] = _rollouts(policy, pre, post, task, seeds, image_size, text)
            s = arms[f"{task} {label}"]["success"]
            log(f"{task} with {'its own' if text is None else 'the ' + other} instruction: {sum(s)}/{len(s)}")
    zero = DoNothingPolicy(policy.config, cfg.output_features[ACTION].shape[0])
    arms["FetchPush-v4 do-nothing"] = _rollouts(zero, pre, post, "FetchPush-v4", seeds, image_size, None)
    t_eval = time.perf_counter() - t0

    def ci(s):
        c = proportion_ci(sum(s), len(s), method="wilson")
        return {"successes": sum(s), "n": len(s), "rate": c.estimate, "wilson95": [c.low, c.high]}

    report = {
        "settings": {
            "episodes_per_task": episodes,
            "steps": steps,
            "eval_episodes": eval_episodes,
            "image_size": image_size,
            "chunk": chunk,
            "n_action_steps": n_action_steps,
            "tokenizer": tokenizer,
            "decoding": decoding,
            "batch_size": batch_size,
            "lr": lr,
            "state_bins": state_bins,
            "eval_seeds": [seeds[0], seeds[-1]],
            "heldout_episodes": heldout_episodes,
            "early_weight": early_weight,
            "early_frames": early_frames,
            "early_sample_share": early_share,
            "goal_aux_weight": goal_aux_weight,
            "K": policy.n_action_tokens,
            "params_M": sum(p.numel() for p in policy.parameters()) / 1e6,
            **overrides,
        },
        "instructions": instructions,
        "loss_first20_last100": [float(np.mean(losses[:20])), float(np.mean(losses[-100:]))],
        "goal_aux_mse_first20_last100": (
            [float(np.mean(aux_losses[:20])), float(np.mean(aux_losses[-100:]))] if aux_losses else None
        ),
        "token_accuracy_last100": float(np.mean(accs[-100:])),
        "reach_frames_abs_error_by_instruction": frame_err,
        "chunk_abs_error_train_vs_heldout": fit_err,
        "heldout_first_actions": first_actions,
        "swap_chunks_differ": float(
            (chunks_by[MT_TASKS[0]] != chunks_by[MT_TASKS[1]]).flatten(1).any(dim=1).float().mean()
        ),
        "success": {k: ci(v["success"]) for k, v in arms.items()},
        "behaviour_change": {
            "FetchReach-v4 gripper-to-goal final (m)": _paired(
                arms["FetchReach-v4 own"]["grip_goal_final"], arms["FetchReach-v4 swapped"]["grip_goal_final"]
            ),
            "FetchPush-v4 gripper-to-block mean (m)": _paired(
                arms["FetchPush-v4 own"]["grip_block_mean"], arms["FetchPush-v4 swapped"]["grip_block_mean"]
            ),
            "FetchPush-v4 block-to-goal final (m)": _paired(
                arms["FetchPush-v4 own"]["block_goal_final"], arms["FetchPush-v4 swapped"]["block_goal_final"]
            ),
            "FetchPush-v4 gripper-to-goal final (m)": _paired(
                arms["FetchPush-v4 own"]["grip_goal_final"], arms["FetchPush-v4 swapped"]["grip_goal_final"]
            ),
        },
        "per_episode": arms,
        "seconds": {"data": t_data, "train": t_train, "eval": t_eval, "total": time.perf_counter() - t_start},
        "train_samples_per_s": steps * batch_size / t_train,
        "finished_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_1min_end": os.getloadavg()[0],
    }
    return report


def multitask_text(report: dict, command: str) -> str:
    """The `## tok_vla multi-task` section of RESULTS.md for a `run_multitask` report."""
    s, st = report["settings"], report["success"]

    def arm(k):
        r = st[k]
        return f"{r['successes']}/{r['n']} | [{r['wilson95'][0]:.2f}, {r['wilson95'][1]:.2f}]"

    sec = report["seconds"]
    lines = [
        MT_SECTION,
        "",
        f"Command: `{command}` ({report.get('finished_utc', time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()))}; "
        f"1 torch thread; 1-min load {report.get('load_1min_end', os.getloadavg()[0]):.1f} at the end; data {sec['data'] / 60:.1f} min, training {sec['train'] / 60:.1f} "
        f"min ({report['train_samples_per_s']:.0f} samples/s), evaluation {sec['eval'] / 60:.1f} min). One tiny "
        f"tok_vla ({s['params_M']:.2f} M parameters, random init; {s['tokenizer']} tokens, K={s['K']}, "
        f"{s['decoding']} decoding, H={s['chunk']}, Ta={s['n_action_steps']}, state as text in {s['state_bins']} bins, "
        f"Gemma width {s.get('tiny_hidden_size', 64)}, {(s['image_size'] // s.get('tiny_patch_size', 8)) ** 2} image "
        "tokens) "
        f"trained {s['steps']} steps (batch {s['batch_size']}, AdamW, OneCycle to {s['lr']}) on {s['episodes_per_task']} "
        f"scripted FetchReach-v4 + {s['episodes_per_task']} FetchPush-v4 demos ({s['image_size']} px camera + "
        f"agent_pos) with their instructions"
        + (
            f" (frames drawn with weight {s['early_weight']:g} for the first {s['early_frames']} of each episode, "
            f"{100 * s['early_sample_share']:.0f}% of the draws)"
            if s.get("early_weight", 1) != 1 and s.get("early_frames", 0) > 0
            else ""
        )
        + (
            f" (plus, in training only, {s['goal_aux_weight']:g} x an auxiliary MSE of a linear goal readout of the "
            "image features; the head is dropped for evaluation)"
            if s.get("goal_aux_weight", 0) > 0
            else ""
        )
        + f"; loss {report['loss_first20_last100'][0]:.2f} -> "
        f"{report['loss_first20_last100'][1]:.2f}, token accuracy {report['token_accuracy_last100']:.2f}. Evaluated "
        f"through LeRobot's `rollout` (the lerobot-eval loop; the instruction arrives as the env's task description) "
        f"on seeds {s['eval_seeds'][0]}..{s['eval_seeds'][1]} for every arm (paired); Wilson 95% from "
        "`lerobot_embodied_eval`.",
        "",
        "| env | instruction | success | Wilson 95% |",
        "|---|---|---|---|",
        f"| FetchReach-v4 | its own ({report['instructions']['FetchReach-v4']!r}) | {arm('FetchReach-v4 own')} |",
        f"| FetchReach-v4 | FetchPush's | {arm('FetchReach-v4 swapped')} |",
        f"| FetchPush-v4 | its own ({report['instructions']['FetchPush-v4']!r}) | {arm('FetchPush-v4 own')} |",
        f"| FetchPush-v4 | FetchReach's | {arm('FetchPush-v4 swapped')} |",
        f"| FetchPush-v4 | do-nothing policy (floor) | {arm('FetchPush-v4 do-nothing')} |",
        "",
        "| behaviour measure (paired by seed) | own instruction, median | swapped, median | swapped larger | "
        "Wilcoxon p |",
        "|---|---|---|---|---|",
    ]
    for k, b in report["behaviour_change"].items():
        lines.append(
            f"| {k} | {b['right_median']:.3f} | {b['swapped_median']:.3f} | {b['swapped_larger']}/{b['n']} | "
            f"{b['wilcoxon_p']:.2g} |"
        )
    err = report["reach_frames_abs_error_by_instruction"]
    lines += [
        "",
        f"Same 64 recorded FetchReach frames, both instructions: chunk mean abs error to the expert "
        f"{err['FetchReach-v4']:.3f} (FetchReach instruction) vs {err['FetchPush-v4']:.3f} (FetchPush instruction); "
        f"{100 * report['swap_chunks_differ']:.0f}% of the chunks change. Chunk mean abs error to the expert with "
        "the own instruction, training frames vs held-out frames (expert demos on the first "
        f"{s['heldout_episodes']} evaluation seeds): "
        + "; ".join(
            f"{t} {e['train']:.3f} vs {e['heldout']:.3f}"
            for t, e in report["chunk_abs_error_train_vs_heldout"].items()
        )
        + ".",
    ]
    return "\n".join(lines) + "\n"


def replace_section(text: str, section: str, heading: str) -> str:
    """`text` with its `heading` section replaced by `section`, or `section` appended.

    The generated part ends at the next `## ` or `### ` heading: `### ` subsections that other diagnostics wrote
    into the section (e.g. `bench/tok_vla_goal_probe.py --write-results`) are kept.
    """
    lines = text.splitlines(keepends=True)
    start = next((i for i, ln in enumerate(lines) if ln.rstrip() == heading), None)
    if start is None:
        return text.rstrip("\n") + "\n\n" + section
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith(("## ", "### "))), len(lines))
    tail = "".join(lines[end:])
    return "".join(lines[:start]) + section + ("\n" + tail if tail else "")


def multitask_main(argv: list[str]) -> int:
    """`python bench/tok_vla.py --multitask [...]`: see `run_multitask`."""
    ap = argparse.ArgumentParser(description=run_multitask.__doc__)
    ap.add_argument("--multitask", action="store_true")
    ap.add_argument("--work", type=Path, default=Path("/tmp/tok_vla_multitask"))
    ap.add_argument("--episodes", type=int, default=100, help="demos per task")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--eval-episodes", type=int, default=30, help="per arm")
    ap.add_argument("--image-size", type=int, default=32)
    ap.add_argument("--chunk", type=int, default=8, help="H")
    ap.add_argument("--n-action-steps", type=int, default=4, help="Ta")
    ap.add_argument("--tokenizer", default="uniform", choices=["uniform", "rvq", "quantile"])
    ap.add_argument("--decoding", default="parallel", choices=["autoregressive", "parallel"])
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--state-bins", type=int, default=256)
    ap.add_argument("--hidden", type=int, default=64, help="tiny Gemma width")
    ap.add_argument(
        "--patch", type=int, default=8, help="tiny SigLIP patch size (image tokens: (size / patch)^2)"
    )
    ap.add_argument(
        "--early-weight",
        type=float,
        default=1.0,
        help="sampling weight W of each episode's first frames (1 = uniform)",
    )
    ap.add_argument(
        "--early-frames", type=int, default=0, help="F: frames from each episode's start weighted W"
    )
    ap.add_argument(
        "--goal-aux-weight",
        type=float,
        default=0.0,
        help="w: add w x MSE of a linear goal readout of the image features (training only; 0 = off)",
    )
    ap.add_argument("--save", type=Path, default=None, help="save the trained policy + processors here")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--write-results", action="store_true")
    a = ap.parse_args(argv)
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    report = run_multitask(
        a.work, a.episodes, a.steps, a.eval_episodes, a.image_size, a.chunk, a.n_action_steps, a.tokenizer,
        a.decoding, a.batch_size, a.lr, a.state_bins, tiny_hidden_size=a.hidden, tiny_intermediate_size=2 * a.hidden,
        tiny_patch_size=a.patch, save_dir=a.save, early_weight=a.early_weight, early_frames=a.early_frames,
        goal_aux_weight=a.goal_aux_weight,
    )  # fmt: skip
    summary = {k: v for k, v in report.items() if k != "per_episode"}
    print(json.dumps(summary, indent=2))
    text = multitask_text(report, "python bench/tok_vla.py " + " ".join(argv))
    print("\n" + text)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(report, indent=2) + "\n")
    if a.write_results:
        RESULTS.write_text(replace_section(RESULTS.read_text(), text, MT_SECTION))
    return 0


if __name__ == "__main__":
    args = sys.argv[1:]
    sys.exit(multitask_main(args) if "--multitask" in args else main(args))
