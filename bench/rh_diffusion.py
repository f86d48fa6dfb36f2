"""Benchmark `rh_diffusion` against LeRobot's `diffusion` on a recorded FetchPush dataset, on CPU.

Measures, in one run and on the same data:
  - per-step latency of `select_action` at batch 1 and batched (default 10), one torch thread, in interleaved
    rounds of whole episodes: rh_diffusion at its defaults (Ta = 1: every step samples a chunk) with the fast
    sampler and with the reference modules (`fast_sampling = False`), the fast sampler inside LeRobot's processor
    pipeline, and LeRobot diffusion with down_dims=[64,128,256], DDIM-10 and its own n_action_steps (8): median,
    p90 and CPU time per step, the planning step, the amortized control rate;
  - batched evaluation: 10 episodes over a 10-env vector env in one `rollout` (the rollouts' `run_episodes`, what
    `lerobot compare batch_size=10` runs) against the same 10 episodes one at a time (`run_episode`), in one
    process, their records checked equal; and per episode, LeRobot's own `lerobot-eval` at batch 10 and 1 against
    the front door's `lerobot eval` at batch 10 (each a process: LeRobot's `eval_s`, the process's wall and CPU);
  - training throughput (samples/s), end to end (LeRobotDataset + DataLoader, preprocessor, forward, backward,
    optimizer, EMA update) and model-only (same, batches prefetched), for rh_diffusion at its defaults,
    LeRobot diffusion with down_dims=[64,128,256], and LeRobot diffusion at its defaults (smaller batch:
    it takes ~19 s per step at batch 64 on 2 cores), printed as ratios; parameters counted once (trainable
    weights, EMA copy separately).

Usage (default run ~3-5 min on 2 cores):
    python bench/rh_diffusion.py                      # print
    python bench/rh_diffusion.py --write-results      # also rewrite RESULTS.md's `rh_diffusion` block
    python bench/rh_diffusion.py --latency-only       # only the latency table (print)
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
#: Executed steps per chunk in the seam-jump report (at least this; the defaults re-plan every step).
SEAM_TA = 4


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


def one_step_obs(policy, pre, ds, batch: int = 1) -> dict:
    """A normalized one-step observation (B, D) of the dataset's first frame, repeated `batch` times."""
    frame = ds[0]
    # one step, (1, D) after batching; frames of a policy without an observation window (act) are already (D,)
    obs = pre({k: frame[k] if frame[k].ndim == 1 else frame[k][-1] for k in policy.config.input_features})
    return {
        k: v.expand(batch, *v.shape[1:]).contiguous()
        for k, v in obs.items()
        if k in policy.config.input_features
    }


def raw_step_obs(policy, ds) -> dict:
    """The dataset's first frame as one raw observation step (D,), the input of LeRobot's preprocessor."""
    frame = ds[0]
    return {k: frame[k] if frame[k].ndim == 1 else frame[k][-1] for k in policy.config.input_features}


def control_loop(policy, obs: dict, n_steps: int, seed: int, pre=None, post=None) -> tuple[list, list]:
    """Wall and CPU (thread) seconds of each `select_action` of one episode of `n_steps` steps from `reset()`.

    With `pre`/`post` (LeRobot's processors) `obs` is raw and each step is pre -> select_action -> post, as
    `lerobot eval` runs it. CPU time is the one thread's own time: it does not grow when other processes take
    the core, so it separates this code's cost from the machine's load.
    """
    torch.manual_seed(seed)  # rh_diffusion seeds its sampler from the global RNG at reset
    policy.reset()
    wall, cpu = [], []
    with torch.inference_mode():
        for _ in range(n_steps):
            t0, c0 = time.perf_counter(), time.thread_time()
            if pre is None:
                policy.select_action(dict(obs))
            else:
                post(policy.select_action(pre(dict(obs))))
            wall.append(time.perf_counter() - t0)
            cpu.append(time.thread_time() - c0)
    return wall, cpu


def step_latency(variants: list[dict], n_steps: int, rounds: int) -> dict[str, dict]:
    """Per-step latency of each variant, measured in interleaved rounds (one episode of each per round).

    variants: {"label", "policy", "obs", "batch", optional "fast" (rh_diffusion's fast_sampling), "pre", "post"}.
    Returns per label: step_ms / step_cpu_ms (medians over all steps), mean_ms (= 1 / control rate), plan_ms
    (median over the steps that sample a new chunk: every Ta-th), p90_ms, rate_hz (env-steps/s: batch / mean),
    chunk_ms (median first step after reset: a full chunk), n_action_steps, batch.
    """
    acc = {v["label"]: ([], [], []) for v in variants}
    for v in variants:  # warm-up (workspaces, oneDNN primitives, caches)
        if "fast" in v:
            v["policy"].fast_sampling = v["fast"]
        control_loop(v["policy"], v["obs"], 3, 0, v.get("pre"), v.get("post"))
    for r in range(rounds):
        for v in variants:
            if "fast" in v:
                v["policy"].fast_sampling = v["fast"]
            wall, cpu = control_loop(v["policy"], v["obs"], n_steps, r, v.get("pre"), v.get("post"))
            acc[v["label"]][0].append(wall)
            acc[v["label"]][1].append(cpu)
    out = {}
    for v in variants:
        walls, cpus, _ = acc[v["label"]]
        ta = v["policy"].config.n_action_steps
        flat = [t for w in walls for t in w]
        plan = [t for w in walls for i, t in enumerate(w) if i % ta == 0]
        mean = statistics.mean(flat)
        out[v["label"]] = {
            "batch": v["batch"], "n_action_steps": ta, "step_ms": 1e3 * statistics.median(flat),
            "step_cpu_ms": 1e3 * statistics.median([t for c in cpus for t in c]), "mean_ms": 1e3 * mean,
            "plan_ms": 1e3 * statistics.median(plan), "p90_ms": 1e3 * sorted(flat)[int(0.9 * len(flat))],
            "rate_hz": v["batch"] / mean, "chunk_ms": 1e3 * statistics.median([w[0] for w in walls]),
        }  # fmt: skip
        if "fast" in v:
            v["policy"].fast_sampling = True
    return out


def batched_vs_serial(ckpt: Path, n: int, rounds: int = 2) -> dict:
    """`n` FetchPush episodes over an `n`-env vector env (`run_episodes`) against the same `n` one at a time
    (`run_episode`), alternating, `rounds` times on fresh seeds, one thread; the records must be equal.

    Returns {"serial": (wall s, CPU s), "batched": (wall s, CPU s)} summed over the rounds, "episodes", "successes".
    """
    from lerobot.envs.configs import EnvConfig

    from lerobot_embodied.loading import load_policy
    from lerobot_embodied.plugins import register_plugins
    from lerobot_embodied.rollouts.episodes import make_rollout_env, run_episode, run_episodes

    register_plugins()
    env_cfg = EnvConfig.get_choice_class("fetch")(task="FetchPush-v4")
    bundle = load_policy(str(ckpt), env_cfg, device="cpu")
    one, many = make_rollout_env(env_cfg), make_rollout_env(env_cfg, n_envs=n)
    run_episode(one, bundle, 0), run_episodes(many, bundle, list(range(n)))  # warm-up
    acc = {"serial": [0.0, 0.0], "batched": [0.0, 0.0]}
    successes = 0
    try:
        for r in range(rounds):
            seeds = list(range(1000 + r * n, 1000 + (r + 1) * n))
            t0, c0 = time.perf_counter(), time.process_time()
            serial = [run_episode(one, bundle, s) for s in seeds]
            t1, c1 = time.perf_counter(), time.process_time()
            batched = run_episodes(many, bundle, seeds)
            t2, c2 = time.perf_counter(), time.process_time()
            if batched != serial:
                raise RuntimeError("batched records differ from the serial ones: the batched path is broken")
            acc["serial"][0] += t1 - t0
            acc["serial"][1] += c1 - c0
            acc["batched"][0] += t2 - t1
            acc["batched"][1] += c2 - c1
            successes += sum(r["success"] for r in serial)
    finally:
        one.close()
        many.close()
    out = {k: tuple(v) for k, v in acc.items()}
    out.update(episodes=rounds * n, successes=successes)
    print(f"[batched] {out}", flush=True)
    return out


def eval_processes(ckpt: Path, n: int, batch: int, work: Path) -> dict[str, dict]:
    """Per episode: LeRobot's `lerobot-eval` at `batch` and at 1 against the front door's `lerobot eval` at `batch`,
    `n` FetchPush episodes (seeds 1000..) each, one thread, each its own process.

    Returns {label: {"eval_s": LeRobot's own eval time, "wall_s" / "cpu_s": the whole process, "successes"}}.
    """
    import resource
    import subprocess

    from _common import BIN, subprocess_env

    common = ["--env.type=fetch", "--env.task=FetchPush-v4", f"--eval.n_episodes={n}", "--seed=1000",
              "--eval.use_async_envs=false"]  # fmt: skip
    runs = {
        f"lerobot-eval, batch {batch}": [str(BIN / "lerobot-eval"), f"--policy.path={ckpt}", *common, f"--eval.batch_size={batch}"],
        f"lerobot eval, batch {batch}": [str(BIN / "lerobot"), "eval", f"policy.path={ckpt}", *[c.lstrip("-") for c in common], f"eval.batch_size={batch}"],
        "lerobot-eval, batch 1": [str(BIN / "lerobot-eval"), f"--policy.path={ckpt}", *common, "--eval.batch_size=1"],
    }  # fmt: skip
    out = {}
    for label, cmd in runs.items():
        d = work / label.replace(" ", "_").replace(",", "")
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        flag = "--output_dir" if cmd[0].endswith("lerobot-eval") else "output_dir"
        proc = subprocess.run([*cmd, f"{flag}={d}"], env=subprocess_env(1), capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)}\n{proc.stderr[-3000:]}")
        info = json.loads((d / "eval_info.json").read_text())
        succ = [bool(x) for x in info["per_task"][0]["metrics"]["successes"]]
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        out[label] = {
            "eval_s": float(info["overall"]["eval_s"]),
            "wall_s": wall,
            "cpu_s": cpu,
            "successes": sum(succ),
        }
        print(f"[eval] {label}: {out[label]}", flush=True)
    return out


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
    ta0 = cfg.n_action_steps
    cfg.n_action_steps = max(ta0, SEAM_TA)  # at Ta = 1 every step is a seam: nothing to compare with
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
    cfg.execution_mode, cfg.inference_delay, cfg.n_action_steps = "receding_horizon", 0, ta0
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


def save_checkpoint(policy, pre, post, out: Path) -> Path:
    """A `pretrained_model` folder `lerobot eval` loads: config + weights + both processors."""
    out.mkdir(parents=True, exist_ok=True)
    policy.save_pretrained(out)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return out


def param_counts(policy) -> tuple[int, int]:
    """(trainable weights, EMA copy) parameter counts, each counted once."""
    trainable = sum(p.numel() for p in policy.parameters() if p.requires_grad)
    ema = getattr(policy, "ema_model", None)
    return trainable, (sum(p.numel() for p in ema.parameters()) if ema is not None else 0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--threads", type=int, default=1, help="torch threads for training (latency: always 1)")
    ap.add_argument(
        "--root", type=Path, default=Path("/tmp/rh_bench/fetch_push"), help="dataset folder (recorded once)"
    )
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--rh-steps", type=int, default=20)
    ap.add_argument("--small-steps", type=int, default=5)
    ap.add_argument("--default-batch-size", type=int, default=8)
    ap.add_argument("--default-steps", type=int, default=2)
    ap.add_argument(
        "--latency-reps", type=int, default=5, help="rounds of one 48-step episode per latency variant"
    )
    ap.add_argument("--latency-batch", type=int, default=10, help="the batched latency's batch size")
    ap.add_argument("--seam-train-steps", type=int, default=300, help="0 skips the seam-jump report")
    ap.add_argument("--seam-episodes", type=int, default=5)
    ap.add_argument(
        "--eval-checkpoint", type=Path, help="batched vs serial `lerobot eval` of this checkpoint (default: the"
        " bench's own briefly trained rh_diffusion)"
    )  # fmt: skip
    ap.add_argument(
        "--eval-episodes", type=int, default=10, help="episodes of the batched / serial eval; 0 skips"
    )
    ap.add_argument(
        "--obstacle", action="store_true", help="also run the slow obstacle learning test (~5 min)"
    )
    ap.add_argument("--skip-default", action="store_true", help="skip LeRobot diffusion at its defaults")
    ap.add_argument(
        "--latency-only",
        action="store_true",
        help="only the rh_diffusion / diffusion latency table; print, never write",
    )
    ap.add_argument(
        "--act", action="store_true", help="also LeRobot's act at its defaults (train and latency)"
    )
    ap.add_argument("--json", help="also write the measurements to this JSON file (for bench/run_all.py)")
    ap.add_argument("--write-results", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    import tempfile

    import lerobot_policy_rh_diffusion  # noqa: F401  (registers the type)

    root = record_fetch_push(args.root, args.episodes, seed=0)
    work = Path(tempfile.mkdtemp(prefix="bench_rh_"))
    runs = [
        ("rh_diffusion (defaults)", "rh_diffusion", {}, args.batch_size, args.rh_steps),
        ("diffusion down_dims=[64,128,256]", "diffusion", {"down_dims": (64, 128, 256)}, args.batch_size,
         args.small_steps),
    ]  # fmt: skip
    if not args.skip_default:
        runs.append(("diffusion (defaults)", "diffusion", {}, args.default_batch_size, args.default_steps))
    if args.act:
        runs.append(("act (defaults)", "act", {}, args.batch_size, args.small_steps))
    if args.latency_only:
        runs = runs[:2]
    train, variants, seams, params, keep = {}, [], {}, {}, []
    bl = args.latency_batch
    for label, ptype, kw, bs, steps in runs:
        policy, pre, ds = build(ptype, root, **kw)
        params[label] = param_counts(policy)
        if not args.latency_only:
            train[label] = train_throughput(policy, pre, ds, bs, steps)
            train[label]["params"], train[label]["ema_params"] = params[label]
            print(f"[train] {label}: {train[label]}", flush=True)
        elif ptype == "rh_diffusion":
            policy.update()  # inference on the EMA copy, as a trained checkpoint
        if ptype == "rh_diffusion":
            from lerobot.policies.factory import make_pre_post_processors

            pre_raw, post = make_pre_post_processors(policy.config, dataset_stats=ds.meta.stats)
            policy.eval()
            rh = {"policy": policy}
            keep.append((policy, pre_raw, post, ds))
            variants += [
                {**rh, "label": "rh_diffusion, fast sampler", "fast": True, "batch": 1, "obs": one_step_obs(policy, pre, ds)},
                {**rh, "label": "rh_diffusion, reference sampler", "fast": False, "batch": 1, "obs": one_step_obs(policy, pre, ds)},
                {**rh, "label": "rh_diffusion, fast sampler + LeRobot processors", "fast": True, "batch": 1,
                 "obs": raw_step_obs(policy, ds), "pre": pre_raw, "post": post},
                {**rh, "label": f"rh_diffusion, fast sampler, batch {bl}", "fast": True, "batch": bl,
                 "obs": one_step_obs(policy, pre, ds, bl)},
                {**rh, "label": f"rh_diffusion, reference sampler, batch {bl}", "fast": False, "batch": bl,
                 "obs": one_step_obs(policy, pre, ds, bl)},
            ]  # fmt: skip
            if args.seam_train_steps > 0 and not args.latency_only:
                seams = seam_report(
                    policy, pre, ds, args.seam_train_steps, args.batch_size, args.seam_episodes
                )
        elif kw:  # LeRobot diffusion at a laptop size, DDIM-10 and its own n_action_steps
            # LeRobot's horizon 64 / Ta 32, and the suite's H 16 / Ta 8 (bench/learning.py's diffusion row)
            for extra, tag in (({}, ""), ({"horizon": 16, "n_action_steps": 8}, ", horizon 16")):
                policy, pre, ds = build(
                    ptype, root, noise_scheduler_type="DDIM", num_inference_steps=10, **kw, **extra
                )
                policy.eval()
                keep.append((policy, None, None, ds))
                name = f"{label}{tag}, DDIM-10"
                variants += [
                    {"policy": policy, "label": name, "batch": 1, "obs": one_step_obs(policy, pre, ds)},
                    {"policy": policy, "label": f"{name}, batch {bl}", "batch": bl,
                     "obs": one_step_obs(policy, pre, ds, bl)},
                ]  # fmt: skip
        elif ptype == "act":
            policy.eval()
            keep.append((policy, None, None, ds))
            variants.append(
                {"policy": policy, "label": label, "batch": 1, "obs": one_step_obs(policy, pre, ds)}
            )

    torch.set_num_threads(1)  # tiny ops: the latency target is one thread
    n_steps = 48  # a FetchPush-length episode, whole chunks for Ta = 8
    load0 = os.getloadavg()[0]
    lat = step_latency(variants, n_steps, args.latency_reps)
    load1 = os.getloadavg()[0]
    for k, r in lat.items():
        print(f"[latency] {k}: {r}", flush=True)
    lat["rh_diffusion (defaults)"] = lat["rh_diffusion, fast sampler"]  # the name bench/run_all.py reads
    torch.set_num_threads(args.threads)
    evals, batched = {}, {}
    if args.eval_episodes > 0 and not args.latency_only:
        policy, pre_raw, post, ds = keep[0]
        ckpt = args.eval_checkpoint or save_checkpoint(policy, pre_raw, post, work / "rh_ckpt")
        batched = batched_vs_serial(ckpt, args.eval_episodes)
        evals = eval_processes(ckpt, args.eval_episodes, args.eval_episodes, work)

    load = os.getloadavg()[0]
    cmd = "python bench/rh_diffusion.py " + " ".join(argv if argv is not None else sys.argv[1:])
    fast, ref = lat["rh_diffusion, fast sampler"], lat["rh_diffusion, reference sampler"]
    rows = [
        f"{SECTION}",
        "",
        f"Command: `{cmd.strip()}` (training {args.threads} torch thread(s), latency 1; CPU: {os.cpu_count()} visible"
        f" cores, shared; 1-min load average {load0:.1f} / {load1:.1f} before / after the latency rounds, {load:.1f}"
        f" at the end; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}). Dataset: {args.episodes} scripted FetchPush-v4"
        " episodes (state observations) recorded with `lerobot_embodied.record.record_demos`, seed 0.",
        "",
        f"Per-step latency at today's defaults (Ta = {fast['n_action_steps']}: every control step samples a chunk,"
        f" DDIM-{keep[0][0].config.num_inference_steps}): **{fast['step_ms']:.2f} ms** at batch 1, one thread, with the"
        f" fast sampler against {ref['step_ms']:.2f} ms with the reference modules in the same run"
        f" ({ref['step_ms'] / fast['step_ms']:.1f}x; CPU time {fast['step_cpu_ms']:.2f} vs {ref['step_cpu_ms']:.2f} ms).",
        "",
        "| policy (1 thread) | batch | per-step median (p90) | CPU median | mean = 1 / rate | planning step | Ta |"
        " control rate (env-steps/s) | chunk after reset |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, r in lat.items():
        if label == "rh_diffusion (defaults)":
            continue
        rows.append(
            f"| {label} | {r['batch']} | {r['step_ms']:.2f} ms ({r['p90_ms']:.2f}) | {r['step_cpu_ms']:.2f} ms |"
            f" {r['mean_ms']:.2f} ms | {r['plan_ms']:.2f} ms | {r['n_action_steps']} | {r['rate_hz']:.0f} |"
            f" {r['chunk_ms']:.2f} ms |"
        )
    rows += [
        "",
        f"Interleaved rounds: {args.latency_reps} episodes of {n_steps} `select_action` steps per row from `reset()`"
        " (after 3 warm-up steps), same observation; *planning step* = the median of the steps that sample a chunk"
        " (every Ta-th), *mean* = the amortized cost. Batch-1 ratios (per-step mean):",
        "",
    ]
    for label, r in lat.items():
        if r["batch"] == 1 and label.startswith("diffusion"):
            rows.append(
                f"- {label} (Ta {r['n_action_steps']}) / rh_diffusion fast sampler (Ta {fast['n_action_steps']}):"
                f" {r['mean_ms'] / fast['mean_ms']:.2f}x the mean step, {r['plan_ms'] / fast['plan_ms']:.2f}x the"
                " planning step."
            )
    if batched:
        what = args.eval_checkpoint or "the bench's rh_diffusion after its training steps"
        n = args.eval_episodes
        (sw, sc), (bw, bc) = batched["serial"], batched["batched"]
        rows += [
            "",
            f"Batched evaluation (`lerobot_embodied.rollouts.episodes.run_episodes`, what `lerobot compare` runs at"
            f" batch_size={n}): {what} on FetchPush-v4, {batched['episodes']} episodes in rounds of {n} (seeds 1000..),"
            f" one thread, one process: {n} envs in one LeRobot `rollout` {batched['episodes'] / bw:.2f} episodes/s"
            f" ({bc / batched['episodes']:.3f} CPU-s each) against the same episodes one at a time"
            f" {batched['episodes'] / sw:.2f} episodes/s ({sc / batched['episodes']:.3f} CPU-s each):"
            f" **{sw / bw:.2f}x** wall, {sc / bc:.2f}x CPU; the per-episode records (success, return, length, SHA-1 of"
            f" the actions) are equal ({batched['successes']} successes).",
        ]
    if evals:
        rows += [
            "",
            f"LeRobot's `lerobot-eval` against the front door's `lerobot eval` on the same checkpoint, {args.eval_episodes}"
            " episodes (seeds 1000..), one thread, each its own process (lerobot-eval renders the first 10 episodes"
            " to mp4 whatever the batch: `max_episodes_rendered = 10` in its `eval_main`; the front door adds the"
            " do-nothing floor of the same seeds, stepped in a forked process while lerobot-eval runs):",
            "",
            "| command | eval_s (LeRobot's, rollouts) | per episode | process wall | process CPU | successes |",
            "|---|---|---|---|---|---|",
        ]
        for label, r in evals.items():
            rows.append(
                f"| `{label}` | {r['eval_s']:.1f} s | {r['eval_s'] / args.eval_episodes:.2f} s | {r['wall_s']:.1f} s |"
                f" {r['cpu_s']:.1f} s | {r['successes']}/{args.eval_episodes} |"
            )
    if train:
        rh = train["rh_diffusion (defaults)"]
        rows += [
            "",
            "Train samples/s: forward + backward + Adam step (+ EMA update for rh_diffusion) after one warm-up step;"
            " *e2e* includes LeRobotDataset + DataLoader (num_workers=0) + preprocessor, *model* excludes data loading."
            " Parameters counted once: the trained weights, and rh_diffusion's EMA copy (same size, not trained,"
            " used at inference) separately.",
            "",
            "| policy | params (trainable) | EMA copy | batch | steps | samples/s e2e | samples/s model |"
            " rh / this (e2e) | rh / this (model) |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for label, r in train.items():
            ema = f"{r['ema_params'] / 1e6:.3f} M" if r["ema_params"] else "-"
            rows.append(
                f"| {label} | {r['params'] / 1e6:.3f} M | {ema} | {r['batch']} | {r['steps']} | {r['e2e']:.1f} |"
                f" {r['model']:.1f} | {rh['e2e'] / r['e2e']:.1f}x | {rh['model'] / r['model']:.1f}x |"
            )
    if seams:
        rows += [
            "",
            f"Seam jump: rh_diffusion trained {args.seam_train_steps} steps (batch {args.batch_size}, in-memory batches),"
            f" then select_action replayed on the recorded observations of {args.seam_episodes} episodes (open loop);"
            " mean L2 jump between consecutive actions, normalized units, at chunk boundaries vs inside chunks"
            f" (Ta = max(default, {SEAM_TA}) for this report: at Ta = 1 every step is a boundary).",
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
        doc = {"threads": args.threads, "episodes": args.episodes, "train": train, "latency": lat, "eval": evals,
               "batched": batched,
               "params": {k: {"trainable": v[0], "ema": v[1]} for k, v in params.items()},
               "seams": {k: {"seam": v[0], "inner": v[1]} for k, v in seams.items()}}  # fmt: skip
        Path(args.json).write_text(json.dumps(doc, indent=2))
    if args.write_results and not args.latency_only:
        write_results_block(
            "rh_diffusion", "python bench/rh_diffusion.py --write-results", text, path=RESULTS
        )
        print(f"wrote the rh_diffusion block of {RESULTS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
