"""imitation's DAgger (HumanCompatibleAI/imitation, PyPI ``imitation``) on the suite's Fetch tasks and scripted expert.

    python studies/dagger_imitation.py [--tasks FetchReach FetchPush] [--venv /tmp/imit-venv] [--out DIR]
    python studies/dagger_imitation.py --tasks FetchPush --beside-ours studies/dagger_seeds_fetchpush_mlp.json \
        studies/dagger_imitation_seeds_fetchpush.json   # the two 5-seed studies side by side (no run)

imitation 1.0.1 pins gymnasium 0.29 and stable-baselines3 2.2, which cannot be installed beside lerobot 0.6.1, so this
script builds its own virtual environment (``--venv``, from ``studies/imitation-requirements.txt``, through ``uv``;
the project's ``.venv`` is not touched) and re-runs itself inside it (``--inner``). The first run installs ~110
packages from PyPI (about 40 s with a warm uv cache); later runs reuse the venv.

What runs, per task:

- Env: gymnasium-robotics 1.2.4's ``FetchReach-v2`` / ``FetchPush-v2`` (the newest Fetch version that installs with
  gymnasium 0.29; the suite uses v4 from gymnasium-robotics 1.4), 50-step episodes, state observations flattened to
  ``concat(agent_pos, environment_state)`` by the suite's own ``split_fetch_obs`` (so the blocked gripper's finger
  entries are exactly 0, as in our env): (13,) for Reach, (25,) for Push.
- Expert: the suite's ``fetch_expert_action`` (``envs/embodied/lerobot_env_embodied/fetch.py``, loaded from that file
  without importing lerobot), called with the v4 task name (the observation layout is the same in v2), wrapped as a
  Stable-Baselines3 ``BasePolicy``.
- Learner and loop: imitation's ``SimpleDAggerTrainer`` with its ``bc.BC`` (default ``FeedForward32Policy``, a
  Gaussian MLP 32x32 trained by negative log-likelihood; ``--net-arch`` changes the hidden sizes), warm-started each
  round as imitation does. Each round is one call of ``SimpleDAggerTrainer.train`` (round 0: beta = 1, expert demos
  only; round i: beta = ``beta_decay`` ** i, the same schedule as ``bench/dagger.py --beta exp:0.5``;
  ``--beta-decay 1`` makes every round expert-only, i.e. behaviour cloning with the same code and label budget), with
  ``--steps`` BC batches of ``--batch-size`` per round on all data aggregated so far. A round collects at least
  ``--episodes-per-round`` episodes and at least ``--batch-size`` steps (imitation's rule), so 1-episode rounds with
  batch 64 collect 2 episodes; the labels reported are counted from the aggregated data. Per step the expert's action
  is executed with probability beta, else a *sample* from the BC Gaussian (imitation calls ``predict`` with
  ``deterministic=False``). imitation's in-training rollout logging (``log_rollouts_venv``) is switched off: it
  would step the collection env.
- Seeds: training seed ``seed``'s own ranges of ``lerobot_embodied/seeds.py`` (loaded by path: no lerobot in this
  venv), as in ``bench/dagger.py``: round 0's episode j resets with ``10^7 seed + j``, round i's with
  ``10^7 seed + 100000 i + j``, evaluation episode j with ``10^7 seed + 1000000 + j``, so training seeds share no
  episode; ``torch.manual_seed(seed)``, ``np.random.default_rng(seed)`` for imitation's coin flips.
- Per round: expert labels so far (every visited state is labelled), success of the learner alone (deterministic
  mean action) on ``--eval-episodes`` episodes with a 95% Wilson interval (success = ``is_success`` at any step, as
  in our harness), and wall-clock seconds for collection (``train`` minus BC), BC training and evaluation. The
  expert alone and an all-zero-action policy are also evaluated on the same seeds (a check of the v2 env, and the
  success floor: seeds whose goal is met without moving).

Outputs: ``OUT/<task>.json`` (per-round records and the settings) and a markdown table on stdout.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shutil
import subprocess
import sys
import time
import types
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REQUIREMENTS = REPO / "studies" / "imitation-requirements.txt"
FETCH_PKG_DIR = REPO / "envs" / "embodied" / "lerobot_env_embodied"
# imitation 1.0.1 -> gymnasium-robotics 1.2.4 -> mujoco 2.3.7, which has wheels up to CPython 3.11 only.
PYTHON_CANDIDATES = ("python3.11", "python3.10")
TASKS = {"FetchReach": ("FetchReach-v2", "FetchReach-v4"), "FetchPush": ("FetchPush-v2", "FetchPush-v4")}


def seed_layout():
    """``lerobot_embodied/seeds.py`` loaded from its file (standard library only; imitation's venv has no lerobot)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("embodied_seeds", REPO / "lerobot_embodied" / "seeds.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("embodied_seeds", mod)  # dataclasses resolve the module by name
    spec.loader.exec_module(mod)
    return mod


def round_seeds(seed: int, round_index: int, n: int = 1000) -> list[int]:
    """The reset seeds of a round's episodes for training seed ``seed`` (``n`` of them; a round may need more
    episodes than asked, imitation's minimum timesteps)."""
    layout = seed_layout()
    rng = layout.DEMOS if round_index == 0 else layout.collection(round_index)
    return list(rng.seeds(seed, n))


def check_seed_ranges(args) -> None:
    """Refuse (SystemExit, one line) ``--seeds`` whose runs would share env seeds (a repeated training seed, or more
    rounds than the layout has); DAgger and BC of one training seed share theirs by design (paired)."""
    layout = seed_layout()
    named: dict[str, range] = {}
    try:
        for s in args.seeds:
            runs = layout.dagger_ranges(s, demos=1000, rounds=args.rounds, per_round=1000,
                                        eval_episodes=args.eval_episodes)  # fmt: skip
            for name, rng in runs.items():
                if name in named:
                    raise layout.SeedRangeError(
                        f"seed ranges overlap: {name} {rng.start}.. is drawn twice (--seeds repeats training seed {s})"
                        ": give each training seed once."
                    )
                named[name] = rng
        layout.check_disjoint(named)
    except layout.SeedRangeError as e:
        raise SystemExit(f"studies/dagger_imitation.py: {e}") from None


EPISODE_LENGTH = 50


# -- outer: build the venv and re-run inside it ------------------------------------------------------------------
def _uv() -> list[str]:
    exe = shutil.which("uv")
    if exe:
        return [exe]
    try:
        import uv  # the uv package on PyPI ships the binary

        return [uv.find_uv_bin()]
    except ImportError as e:
        raise SystemExit("uv not found: install it (`pip install uv`) or put it on PATH.") from e


def _python(explicit: str | None) -> str:
    if explicit:
        return explicit
    for name in PYTHON_CANDIDATES:
        exe = shutil.which(name)
        if exe:
            return exe
    raise SystemExit(
        f"No {' or '.join(PYTHON_CANDIDATES)} on PATH (mujoco 2.3.7 has no 3.12 wheel); pass --python."
    )


def ensure_venv(venv: Path, python: str | None) -> Path:
    """Create ``venv`` (if missing) and install ``studies/imitation-requirements.txt`` into it; returns its python."""
    exe = venv / "bin" / "python"
    stamp = venv / ".imitation-requirements.txt"
    if exe.exists() and stamp.exists() and stamp.read_text() == REQUIREMENTS.read_text():
        return exe
    uv = _uv()
    if not exe.exists():
        subprocess.run([*uv, "venv", str(venv), "--python", _python(python)], check=True)
    subprocess.run([*uv, "pip", "install", "--python", str(exe), "-r", str(REQUIREMENTS)], check=True)
    stamp.write_text(REQUIREMENTS.read_text())
    return exe


# -- inner: runs in the imitation venv ---------------------------------------------------------------------------
def load_fetch_module():
    """``lerobot_env_embodied.fetch`` from its file, without running the package ``__init__`` (which needs lerobot).

    ``fetch.py`` imports only numpy, mujoco, gymnasium and three lerobot-free sibling modules (``_lifecycle``,
    ``randomization``, ``field_expert``); a bare package object pointing at the directory lets those imports resolve.
    """
    if "lerobot_env_embodied" not in sys.modules:
        pkg = types.ModuleType("lerobot_env_embodied")
        pkg.__path__ = [str(FETCH_PKG_DIR)]
        sys.modules["lerobot_env_embodied"] = pkg
    return importlib.import_module("lerobot_env_embodied.fetch")


def wilson(k: int, n: int) -> tuple[float, float]:
    """Two-sided 95% Wilson score interval for k successes in n trials (scipy's; the venv has no eval harness)."""
    if n == 0:
        return 0.0, 1.0
    from scipy import stats

    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def make_classes(fetch):
    """The env wrapper and the expert policy (defined here: gymnasium / SB3 exist only inside the venv)."""
    import gymnasium as gym
    import gymnasium_robotics  # noqa: F401  (registers the Fetch ids)
    import numpy as np
    import torch as th
    from stable_baselines3.common.policies import BasePolicy

    class FlatFetch(gym.Env):
        """A gymnasium-robotics Fetch env with the suite's ``concat(agent_pos, environment_state)`` observation.

        ``reset()`` without a seed takes the next seed from ``seed_queue`` (so auto-resets inside a VecEnv are
        seeded explicitly); ``info["is_success"]`` is a bool.
        """

        metadata = {"render_modes": []}  # noqa: RUF012

        def __init__(self, env_id: str, task_v4: str):
            self._env = gym.make(env_id)  # TimeLimit(50) as registered
            self.task_v4 = task_v4
            dim = fetch.AGENT_POS_DIM + fetch.fetch_env_state_dim(task_v4)
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
            self.action_space = gym.spaces.Box(-1.0, 1.0, (fetch.ACTION_DIM,), np.float32)
            self.seed_queue: list[int] = []

        def _flat(self, raw):
            agent, env_state = fetch.split_fetch_obs(self.task_v4, raw)
            return np.concatenate([agent, env_state]).astype(np.float32)

        def reset(self, *, seed=None, options=None):
            if seed is None and self.seed_queue:
                seed = self.seed_queue.pop(0)
            raw, info = self._env.reset(seed=seed)
            return self._flat(raw), {"is_success": bool(info.get("is_success", False))}

        def step(self, action):
            raw, reward, terminated, truncated, info = self._env.step(np.asarray(action, dtype=np.float64))
            return (
                self._flat(raw),
                float(reward),
                terminated,
                truncated,
                {"is_success": bool(info["is_success"])},
            )

        def close(self):
            self._env.close()

    class FetchExpertPolicy(BasePolicy):
        """The suite's scripted expert as an SB3 policy over the flat observation (B, 10 + De) -> (B, 4)."""

        def __init__(self, observation_space, action_space, task_v4: str):
            super().__init__(observation_space, action_space)
            self.task_v4 = task_v4

        def _predict(self, observation, deterministic: bool = False):
            obs = observation.detach().cpu().numpy()  # (B, 10 + De)
            d = fetch.AGENT_POS_DIM
            acts = np.stack([fetch.fetch_expert_action(self.task_v4, o[:d], o[d:]) for o in obs])  # (B, 4)
            return th.as_tensor(acts, device=observation.device)

    return FlatFetch, FetchExpertPolicy


def evaluate(env, policy, seeds: list[int], *, deterministic: bool = True) -> int:
    """Successes of ``policy`` alone (SB3 ``predict``) on one episode per seed."""
    wins = 0
    for s in seeds:
        obs, info = env.reset(seed=s)
        success = info["is_success"]
        for _ in range(EPISODE_LENGTH):
            action, _ = policy.predict(obs, deterministic=deterministic)
            obs, _, terminated, truncated, info = env.step(action)
            success = success or info["is_success"]
            if terminated or truncated:
                break
        wins += int(success)
    return wins


def run_task(args, name: str, fetch, classes, out: Path) -> dict:
    """imitation's DAgger on one task; returns the settings and the per-round records."""
    import numpy as np
    import torch as th
    from imitation.algorithms import bc
    from imitation.algorithms.dagger import SimpleDAggerTrainer
    from imitation.policies.base import FeedForward32Policy
    from imitation.util import logger as imit_logger
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.vec_env import DummyVecEnv

    flat_fetch, expert_policy_cls = classes
    env_id, task_v4 = TASKS[name]
    demo_episodes = args.demo_episodes if args.demo_episodes is not None else args.episodes_per_round
    th.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    train_env = flat_fetch(env_id, task_v4)
    venv = DummyVecEnv([lambda: train_env])  # 1 env: exactly the requested episodes per round
    eval_env = flat_fetch(env_id, task_v4)
    expert = expert_policy_cls(venv.observation_space, venv.action_space, task_v4)
    eval_seeds = list(seed_layout().EVALUATION.seeds(args.seed, args.eval_episodes))
    t = time.perf_counter()
    expert_wins = evaluate(eval_env, expert, eval_seeds)
    expert_eval_s = time.perf_counter() - t

    class ZeroPolicy:
        """All-zero actions: the success floor of the eval seeds (goals the block or gripper already meets)."""

        def predict(self, obs, deterministic=True):
            return np.zeros(fetch.ACTION_DIM, np.float32), None

    zero_wins = evaluate(eval_env, ZeroPolicy(), eval_seeds)

    lr_schedule = lambda _: th.finfo(th.float32).max  # noqa: E731  (as imitation builds its BC policies)
    net_arch = [int(x) for x in args.net_arch.split(",")]
    if net_arch == [32, 32]:
        policy = FeedForward32Policy(venv.observation_space, venv.action_space, lr_schedule=lr_schedule)
    else:
        policy = ActorCriticPolicy(venv.observation_space, venv.action_space, lr_schedule, net_arch=net_arch)
    log = imit_logger.configure(str(out / f"{name}_log"), format_strs=["csv"])
    bc_trainer = bc.BC(
        observation_space=venv.observation_space,
        action_space=venv.action_space,
        rng=rng,
        policy=policy,
        batch_size=args.batch_size,
        optimizer_kwargs={"lr": args.lr},
        custom_logger=log,
    )

    class TimedDAgger(SimpleDAggerTrainer):
        """SimpleDAggerTrainer that times its BC update (``extend_and_update``, demo loading included)."""

        train_s = 0.0

        def extend_and_update(self, bc_train_kwargs=None):
            t0 = time.perf_counter()
            out_round = super().extend_and_update(bc_train_kwargs)
            self.train_s = time.perf_counter() - t0
            return out_round

    scratch = out / f"{name}_scratch"
    shutil.rmtree(scratch, ignore_errors=True)
    trainer = TimedDAgger(
        venv=venv,
        scratch_dir=scratch,
        expert_policy=expert,
        rng=rng,
        beta_schedule=lambda r: args.beta_decay**r,
        bc_trainer=bc_trainer,
        custom_logger=log,
    )
    bc_kwargs = {
        "n_batches": args.steps,
        "log_rollouts_venv": None,
        "progress_bar": False,
        "log_interval": 10**9,
    }
    records: list[dict] = []
    labels_total = 0
    for i in range(args.rounds + 1):
        episodes = demo_episodes if i == 0 else args.episodes_per_round
        # More seeds than needed: a round may run past `episodes` (>= batch_size steps) and auto-resets once at the end.
        train_env.seed_queue = round_seeds(args.seed, i)
        beta = trainer.beta_schedule(trainer.round_num)
        t0 = time.perf_counter()
        # One DAgger round: collect >= `episodes` episodes with the beta-mixture (expert labels every state), then BC
        # on everything aggregated so far. total_timesteps=1 stops train() after this one round.
        trainer.train(
            1, rollout_round_min_episodes=episodes, rollout_round_min_timesteps=0, bc_train_kwargs=bc_kwargs
        )
        round_s = time.perf_counter() - t0
        labels_total = int(sum(len(tr) for tr in trainer._all_demos))
        t1 = time.perf_counter()
        wins = evaluate(eval_env, trainer.policy, eval_seeds)
        eval_s = time.perf_counter() - t1
        lo, hi = wilson(wins, args.eval_episodes)
        rec = {
            "round": i,
            "beta": beta,
            "episodes_total": len(trainer._all_demos),
            "expert_labels_total": labels_total,
            "successes": wins,
            "eval_episodes": args.eval_episodes,
            "success_rate": wins / args.eval_episodes,
            "ci_low": lo,
            "ci_high": hi,
            "seconds": {"collect": round_s - trainer.train_s, "train": trainer.train_s, "eval": eval_s},
        }
        records.append(rec)
        print(
            f"{env_id} round {i}: beta={beta:.2f} labels={labels_total} success={wins}/{args.eval_episodes} "
            f"[{lo:.2f}, {hi:.2f}] collect {rec['seconds']['collect']:.1f}s train {trainer.train_s:.1f}s "
            f"eval {eval_s:.1f}s",
            flush=True,
        )
    venv.close()
    eval_env.close()
    import gymnasium
    import gymnasium_robotics
    import imitation
    import mujoco
    import stable_baselines3

    return {
        "task": env_id,
        "expert_task": task_v4,
        "expert_successes": expert_wins,
        "expert_eval_seconds": expert_eval_s,
        "zero_action_successes": zero_wins,
        "settings": {k: v for k, v in vars(args).items() if k not in ("inner",)},
        "demo_episodes": demo_episodes,
        "versions": {
            "imitation": imitation.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "gymnasium": gymnasium.__version__,
            "gymnasium_robotics": gymnasium_robotics.__version__,
            "mujoco": mujoco.__version__,
            "torch": th.__version__,
            "python": sys.version.split()[0],
        },
        "records": records,
    }


def markdown(result: dict) -> str:
    """A RESULTS.md table for one task's result."""
    lines = [
        f"#### {result['task']} (expert alone: {result['expert_successes']}/{result['settings']['eval_episodes']}, "
        f"zero actions: {result['zero_action_successes']}/{result['settings']['eval_episodes']})",
        "",
        "| round | beta | expert labels | success k/n | [95% Wilson] | collect s | BC train s | eval s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in result["records"]:
        s = r["seconds"]
        lines.append(
            f"| {r['round']} | {r['beta']:.2f} | {r['expert_labels_total']} | {r['successes']}/{r['eval_episodes']} "
            f"| [{r['ci_low']:.2f}, {r['ci_high']:.2f}] | {s['collect']:.1f} | {s['train']:.1f} | {s['eval']:.1f} |"
        )
    return "\n".join(lines)


def inner(args) -> None:
    import datasets
    import torch

    torch.set_num_threads(args.threads)
    datasets.disable_progress_bar()  # imitation saves every trajectory with datasets.save_to_disk
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fetch = load_fetch_module()
    classes = make_classes(fetch)
    for name in args.tasks:
        t = time.perf_counter()
        result = run_task(args, name, fetch, classes, out)
        result["total_seconds"] = time.perf_counter() - t
        (out / f"{result['task']}.json").write_text(json.dumps(result, indent=2))
        print(markdown(result), flush=True)
        print(f"total {result['total_seconds']:.0f}s; versions {result['versions']}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=["FetchReach", "FetchPush"], choices=list(TASKS))
    ap.add_argument("--rounds", type=int, default=3, help="DAgger rounds after round 0")
    ap.add_argument(
        "--demo-episodes", type=int, default=None, help="round-0 expert episodes (default: per round)"
    )
    ap.add_argument("--episodes-per-round", type=int, default=5)
    ap.add_argument("--beta-decay", type=float, default=0.5, help="beta_i = decay ** i (round 0: 1)")
    ap.add_argument("--steps", type=int, default=1000, help="BC batches per round")
    ap.add_argument("--batch-size", type=int, default=64)
    ap.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (imitation's default)")
    ap.add_argument("--net-arch", default="32,32", help="BC MLP hidden sizes (imitation's default 32,32)")
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default="outputs/bench_dagger_imitation")
    ap.add_argument(
        "--venv", default="/tmp/imit-venv", help="the separate venv for imitation (created if missing)"
    )
    ap.add_argument("--python", default=None, help="interpreter for a new venv (default: python3.11 on PATH)")
    ap.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        help="training seeds: one run per seed (OUT/dagger_seed<S>, and with --bc OUT/bc_seed<S>), then the mean "
        "success per label budget with a t interval over seeds (OUT/seeds_summary.json)",
    )
    ap.add_argument("--bc", action="store_true", help="with --seeds: also BC (--beta-decay 1) for every seed")
    ap.add_argument("--jobs", type=int, default=2, help="with --seeds: runs at a time (one process each)")
    ap.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument(
        "--beside-ours",
        nargs=2,
        metavar=("OURS_JSON", "SEEDS_SUMMARY_JSON"),
        help="print no run: our studies/dagger_seeds.py summary beside a --seeds run's seeds_summary.json (the "
        "first --tasks entry), mean [t 95%%] per label budget",
    )
    args = ap.parse_args()
    if args.beside_ours:
        ours, imitation = (json.loads(Path(x).read_text()) for x in args.beside_ours)
        print(beside_ours_markdown(imitation[args.tasks[0]], ours))
        return
    if args.inner:
        inner(args)
        return
    if args.seeds:
        check_seed_ranges(args)  # before building a venv
    exe = ensure_venv(Path(args.venv), args.python)
    env = {
        **os.environ,
        "OMP_NUM_THREADS": str(args.threads),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
    }
    cmd = [str(exe), str(Path(__file__).resolve()), "--inner", *sys.argv[1:]]
    if not args.seeds:
        sys.exit(subprocess.run(cmd, env=env).returncode)
    check_seed_ranges(args)
    sys.exit(run_seeds(args, cmd, env))


def seed_runs(args) -> list[tuple[str, int, Path, list[str]]]:
    """``(arm, seed, out, extra flags)`` of every run of ``--seeds`` (later flags override the command's own)."""
    out = Path(args.out)
    runs = [("dagger", s, out / f"dagger_seed{s}", ["--seed", str(s), "--out", str(out / f"dagger_seed{s}")])
            for s in args.seeds]  # fmt: skip
    if args.bc:
        runs += [("bc", s, out / f"bc_seed{s}", ["--seed", str(s), "--out", str(out / f"bc_seed{s}"),
                                                 "--beta-decay", "1"]) for s in args.seeds]  # fmt: skip
    return runs


def run_seeds(args, cmd: list[str], env: dict) -> int:
    """Every run of :func:`seed_runs`, ``--jobs`` at a time, then :func:`summarize_seeds` (printed and saved)."""
    from concurrent.futures import ThreadPoolExecutor

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def one(run) -> int:
        arm, seed, run_out, extra = run
        run_out.mkdir(parents=True, exist_ok=True)
        print(f"started {arm} seed {seed} -> {run_out}/log.txt", flush=True)
        with (run_out / "log.txt").open("w") as log:
            return subprocess.run([*cmd, *extra], env=env, stdout=log, stderr=subprocess.STDOUT).returncode

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        status = next((code for code in pool.map(one, seed_runs(args)) if code), 0)
    if status:
        return status
    results = {}
    for arm, seed, run_out, _ in seed_runs(args):
        for task in args.tasks:
            path = run_out / f"{TASKS[task][0]}.json"
            results.setdefault(task, {}).setdefault(arm, {})[seed] = json.loads(path.read_text())
    summary = {task: summarize_seeds(by_arm) for task, by_arm in results.items()}
    summary["settings"] = {k: v for k, v in vars(args).items() if k != "inner"}
    (out / "seeds_summary.json").write_text(json.dumps(summary, indent=2))
    for task in args.tasks:
        print(seeds_markdown(task, summary[task]), flush=True)
    return 0


def summarize_seeds(by_arm: dict[str, dict[int, dict]]) -> dict:
    """Mean success per round over training seeds with a 95% t interval over the seeds (the replicates; the
    statistics of ``studies/dagger_seeds.py``: ``lerobot_embodied_eval.replicates.t_interval``).

    Args:
        by_arm: ``{arm: {seed: one run's task JSON}}``.

    Returns:
        ``{arm: [{"round", "labels", "mean", "low", "high", "per_seed"}]}`` plus ``"floor"`` (zero-action
        successes of the first run), ``"floors"`` (``{seed: zero-action successes}``: each training seed's own
        evaluation seeds) and ``"eval_episodes"``.
    """
    import numpy as np
    from lerobot_embodied_eval.replicates import t_interval

    out: dict = {}
    first = next(iter(next(iter(by_arm.values())).values()))
    for arm, runs in by_arm.items():
        seeds = sorted(runs)
        points = []
        for i in range(min(len(runs[s]["records"]) for s in seeds)):
            recs = [runs[s]["records"][i] for s in seeds]
            rates = [r["successes"] / r["eval_episodes"] for r in recs]
            band = t_interval(rates) if len(rates) >= 2 else None
            points.append({"round": i, "labels": int(np.mean([r["expert_labels_total"] for r in recs])),
                           "mean": float(np.mean(rates)), "low": max(0.0, band.low) if band else None,
                           "high": min(1.0, band.high) if band else None, "per_seed": rates})  # fmt: skip
        out[arm] = points
    out["floor"] = first["zero_action_successes"]
    out["floors"] = {
        s: run["zero_action_successes"] for runs in by_arm.values() for s, run in sorted(runs.items())
    }
    out["eval_episodes"] = first["settings"]["eval_episodes"]
    return out


def seeds_markdown(task: str, summary: dict) -> str:
    """The multi-seed table: mean success [95% bootstrap band] per label budget, DAgger beside BC."""
    arms = [a for a in ("dagger", "bc") if a in summary]
    floors = summary.get("floors") or {"first seed": summary["floor"]}
    per_seed = ", ".join(f"s{s} {f}/{summary['eval_episodes']}" for s, f in floors.items())
    lines = [f"#### {TASKS[task][0]}, {len(summary[arms[0]][0]['per_seed'])} training seeds (zero-action floor of "
             f"each seed's own evaluation seeds: {per_seed})", "",
             "| expert labels | " + " | ".join(f"{a} mean [t 95%]" for a in arms) + " |",
             "|---|" + "---|" * len(arms)]  # fmt: skip
    by_labels: dict[int, dict[str, dict]] = {}
    for arm in arms:
        for p in summary[arm]:
            by_labels.setdefault(p["labels"], {})[arm] = p

    def cell(p):
        if p is None:
            return "-"
        band = f" [{p['low']:.2f}, {p['high']:.2f}]" if p["low"] is not None else ""
        return f"{p['mean']:.2f}{band}"

    for labels in sorted(by_labels):
        lines.append(f"| {labels} | " + " | ".join(cell(by_labels[labels].get(a)) for a in arms) + " |")
    return "\n".join(lines)


def ours_curves(ours: dict) -> dict[str, list[dict]]:
    """Our 5-seed DAgger study's nominal curves (``studies/dagger_seeds.py``'s own ``seed_curves`` on its summary):
    ``{arm: [{"labels", "mean", "low", "high", "per_seed", ...}]}``, a 95% t interval over the training seeds."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("dagger_seeds", Path(__file__).with_name("dagger_seeds.py"))
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    return {arm: by_condition["plain"] for arm, by_condition in study.seed_curves(ours["rows"]).items()}


def beside_ours_markdown(imitation: dict, ours: dict) -> str:
    """imitation's 5-seed summary (``seeds_summary.json``'s task entry) beside ours, per label budget: mean [t 95%]."""
    mine = ours_curves(ours)
    cols = [("ours: DAgger", mine.get("dagger", [])), ("imitation: DAgger", imitation.get("dagger", [])),
            ("ours: BC", mine.get("bc", [])), ("imitation: BC", imitation.get("bc", []))]  # fmt: skip
    labels = sorted({p["labels"] for _, pts in cols for p in pts if p["labels"] <= 1800})

    def cell(pts, n):
        p = next((q for q in pts if q["labels"] == n), None)
        if p is None:
            return "-"
        return f"{p['mean']:.2f}" + (f" [{p['low']:.2f}, {p['high']:.2f}]" if p["low"] is not None else "")

    lines = ["| expert labels | " + " | ".join(name for name, _ in cols) + " |", "|---|" + "---|" * len(cols)]
    lines += [f"| {n} | " + " | ".join(cell(pts, n) for _, pts in cols) + " |" for n in labels]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
