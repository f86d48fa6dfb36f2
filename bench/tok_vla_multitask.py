"""One tok_vla on two Fetch tasks from state, the instruction picking the task; the swapped-instruction test.

Issue 31's multi-task target: 100 demos of each task in ONE LeRobotDataset (each episode with its env's own
instruction as LeRobot's ``task`` string), one ``lerobot train policy=tok_vla`` run, then ``lerobot eval`` in each
env twice on the same seeds: with the env's own instruction (what LeRobot's rollout passes), and with the other
task's (``policy.instruction=...``, the override that replaces every batch's ``task``). Success per arm with its
95% Wilson interval, the do-nothing floor of those seeds, success beyond it, and McNemar's exact p (two-sided),
paired by seed, own against swapped instruction.

Suites (``--suite``): ``reach_push`` (default): FetchReach-v4 + FetchPush-v4. Their ``environment_state`` widths
differ (Reach 6, Push 15), so both are recorded with ``env.env_state_dim=15`` (zero-padded at the end; the env
config's field); training and evaluation name the same value. ``strict``: both in the FetchPush-v4 scene,
``env.objective=reach`` ("move the gripper to the red target", success: the gripper at the goal) against the push
("push the block to the red target", success: the block at the goal); the demos of both start from the same
states, so the instruction is the only cue. Either way the per-task datasets are merged by LeRobot's own
``aggregate_datasets``. ``metaworld5``: Meta-World's five benchmark tasks (``BENCHMARK_TASKS``: drawer-open,
dial-turn, coffee-push, push, stick-push) from state through ``env=embodied_metaworld`` (LeRobot's MetaworldEnv,
Meta-World's scripted experts, the 39-dim observation); ``mt10``: Meta-World's MT10 set (``MT10_TASKS``). Every
Meta-World task has the same features, so no padding; each episode's ``task`` is LeRobot's instruction for its task
(``metaworld_config.json``, e.g. "Push the puck to a goal"). With more than two tasks each env gets one swapped arm,
the next task's instruction in suite order (the last takes the first's), not every other task's. Seeds come from
training seed
``--seed``'s block of ``lerobot_embodied.seeds``: demos from its ``demos`` range (the same reset seeds for both
tasks, different envs), evaluation from its ``comparison`` range (seed 0: 1000..; the same seeds for every arm).
Training CPU-s: user + sys of the ``lerobot train`` process (start-up included).

Usage (about 12 CPU-minutes of training at 8000 steps, 1 thread, plus ~1 CPU-minute per 100-episode arm)::

    python bench/tok_vla_multitask.py --work DIR --steps 8000 --json bench/tok_vla_multitask_quantile.json
    python bench/tok_vla_multitask.py --suite strict --work DIR2 --steps 8000 --json bench/tok_vla_multitask_strict_quantile.json
    # the multi-task recipe, uniform bins (bench/tok_vla_multitask.json and ..._strict.json; run when uniform was the
    # default, so their policy_flags are empty):
    python bench/tok_vla_multitask.py --work DIR3 --steps 8000 --policy-flag policy.action_tokenizer=uniform
    python bench/tok_vla_multitask.py --work DIR --episodes 2 --steps 20 --eval-episodes 2   # plumbing only
    python bench/tok_vla_multitask.py --suite metaworld5 --work DIR4 --episodes 50 --steps 8000 --eval-episodes 50
    python bench/tok_vla_multitask.py --compare RUN_A.json RUN_B.json   # two runs' arms, paired by seed

``--compare`` trains nothing: for two runs of the same suite and seeds (e.g. two tokenizers), each arm's successes
side by side and McNemar's exact p (two-sided) paired by evaluation seed.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import resource
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import learning  # bench/learning.py: train / evaluate / floor / Wilson helpers (the bench folder is on sys.path)
from lerobot_env_embodied.metaworld import BENCHMARK_TASKS as METAWORLD_TASKS
from lerobot_env_embodied.metaworld import MT10_TASKS

#: The shared environment_state width of ``reach_push`` (the widest task's, FetchPush-v4's 15).
ENV_STATE_DIM = 15
#: suite -> {task name: its ``lerobot`` env flags}; the last task's flags also go to ``lerobot train``.
SUITES: dict[str, dict[str, list[str]]] = {
    "reach_push": {
        "FetchReach-v4": ["env=fetch", "env.task=FetchReach-v4", f"env.env_state_dim={ENV_STATE_DIM}"],
        "FetchPush-v4": ["env=fetch", "env.task=FetchPush-v4", f"env.env_state_dim={ENV_STATE_DIM}"],
    },
    "strict": {
        "FetchPush-v4:reach": ["env=fetch", "env.task=FetchPush-v4", "env.objective=reach"],
        "FetchPush-v4": ["env=fetch", "env.task=FetchPush-v4"],
    },
    "metaworld5": {t: ["env=embodied_metaworld", f"env.task={t}"] for t in METAWORLD_TASKS},
    "mt10": {t: ["env=embodied_metaworld", f"env.task={t}"] for t in MT10_TASKS},
}
TASKS = tuple(SUITES["reach_push"])
REPO_ID = "local/tok_vla_multitask"


def env_flags(task: str, suite: str = "reach_push") -> list[str]:
    """``lerobot`` env flags of ``task`` in ``suite``."""
    return list(SUITES[suite][task])


def slug_of(task: str) -> str:
    return task.lower().replace("-", "_").replace(":", "_")


def instruction_of(task: str, suite: str = "reach_push") -> str:
    """The env's own instruction for ``task`` (its ``task_description``: what its demos carry as ``task``)."""
    from lerobot_env_embodied.fetch import FETCH_TASK_DESCRIPTIONS
    from lerobot_env_embodied.metaworld import task_description

    flags = env_flags(task, suite)
    name = next(f.split("=", 1)[1] for f in flags if f.startswith("env.task="))
    if "env=embodied_metaworld" in flags:
        return task_description(name)
    reach = "env.objective=reach" in flags
    return FETCH_TASK_DESCRIPTIONS["FetchReach-v4" if reach else name]


def arms(suite: str = "reach_push") -> list[tuple[str, str, str | None]]:
    """Every (task, instruction, ``policy.instruction`` override) arm: own first (no override), then swapped.

    The swapped arm gives each env the next task's instruction in suite order (the last env the first's): with two
    tasks, the other task's.
    """
    tasks = list(SUITES[suite])
    out = []
    for i, task in enumerate(tasks):
        other = tasks[(i + 1) % len(tasks)]
        out += [(task, "own", None), (task, f"swapped ({other})", instruction_of(other, suite))]
    return out


def seed_ranges(seed: int, episodes: int, eval_episodes: int) -> dict[str, range]:
    """The run's env seeds (demos of both tasks, the paired evaluation seeds), from training seed ``seed``'s block."""
    from lerobot_embodied import seeds

    out = {
        f"demos (training seed {seed})": seeds.DEMOS.seeds(seed, episodes),
        f"evaluation (comparison range, training seed {seed})": seeds.COMPARISON.seeds(seed, eval_episodes),
    }
    seeds.check_disjoint(out)
    return out


def record_merged(work: Path, suite: str, episodes: int, demo_seed: int) -> Path:
    """Record ``episodes`` demos of each task of ``suite`` and merge them into one dataset; reuse what exists."""
    from lerobot.datasets.aggregate import aggregate_datasets

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    merged = work / "demos"
    if (merged / "meta" / "info.json").exists():
        return merged
    roots, repos = [], []
    for task in SUITES[suite]:
        slug = slug_of(task)
        root = work / f"demos_{slug}"
        if not (root / "meta" / "info.json").exists():
            cfg = learning.env_config(learning.Task(tuple(env_flags(task, suite))))
            _, summary = record_demos(RecordDemosConfig(env=cfg, episodes=episodes, repo_id=f"local/mt_{slug}",
                                                        root=str(root), seed=demo_seed))  # fmt: skip
            print(f"{task}: {summary['episodes']} demos, {summary['frames']} frames, expert success "
                  f"{summary['expert_success_rate']:.2f}", flush=True)  # fmt: skip
        roots.append(root)
        repos.append(f"local/mt_{slug}")
    aggregate_datasets(repos, REPO_ID, roots=roots, aggr_root=merged)
    return merged


def paired_p(own: list[int], swapped: list[int]) -> float:
    """McNemar's exact two-sided p of two arms' outcomes (N,) on the same seeds."""
    from lerobot_embodied_eval.two_arm import PairedCounts, mcnemar_exact

    return float(mcnemar_exact(PairedCounts.from_outcomes(own, swapped)).pvalue)


def run(args: argparse.Namespace) -> dict:
    """Record + merge, train once, evaluate every arm; the JSON document."""
    suite = args.suite
    tasks = tuple(SUITES[suite])
    ranges = seed_ranges(args.seed, args.episodes, args.eval_episodes)
    demo_seeds, eval_seeds = ranges.values()
    work = args.work
    work.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()[0]
    root = record_merged(work, suite, args.episodes, demo_seeds.start)
    floors = {t: learning.do_nothing_floor(learning.env_config(learning.Task(tuple(env_flags(t, suite)))),
                                           list(eval_seeds)) for t in tasks}  # fmt: skip
    flags = ["policy=tok_vla", *args.policy_flag, *env_flags(tasks[-1], suite), "env_eval_freq=0"]
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    tr = learning.train(flags, root, REPO_ID, work / "train", args.steps, threads=1, seed=args.seed,
                        log_freq=max(args.steps // 8, 1))  # fmt: skip
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    train_cpu = round(ru1.ru_utime + ru1.ru_stime - ru0.ru_utime - ru0.ru_stime, 1)
    train_load = round(os.getloadavg()[0], 2)
    ckpt = learning.checkpoint_dir(work / "train", args.steps)
    print(f"trained {args.steps} steps: {train_cpu} CPU-s, loop {learning.checkpoint_seconds(tr, ckpt):.0f} s, "
          f"load {train_load}", flush=True)  # fmt: skip
    rows = []
    for task, label, override in arms(suite):
        extra = [] if override is None else [f"policy.instruction={override}"]
        slug = f"{slug_of(task)}_{'own' if override is None else 'swapped'}"
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        outcomes = learning.evaluate(ckpt, [*env_flags(task, suite), *extra], work / f"eval_{slug}", args.eval_episodes,
                                     threads=1, seed=eval_seeds.start)  # fmt: skip
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        k_b, n_b = learning.beyond_floor(outcomes, floors[task])
        row = {"task": task, "env_flags": env_flags(task, suite), "instruction": label,
               "prompt": override or instruction_of(task, suite),
               "successes": sum(outcomes), "trials": len(outcomes), "floor": sum(floors[task]),
               "beyond_k": k_b, "beyond_n": n_b, "outcomes": [int(o) for o in outcomes],
               "eval_cpu_s": round(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime, 1),
               "load": round(os.getloadavg()[0], 2)}  # fmt: skip
        own = next((r for r in rows if r["task"] == task and r["instruction"] == "own"), None)
        row["mcnemar_p_vs_own"] = None if own is None else paired_p(own["outcomes"], row["outcomes"])
        rows.append(row)
        p = "" if row["mcnemar_p_vs_own"] is None else f", McNemar p vs own {row['mcnemar_p_vs_own']:.3g}"
        print(f"{task} [{label}: {row['prompt']!r}]: success {learning._rate(row['successes'], row['trials'])}, "
              f"floor {row['floor']}, beyond {learning._rate(k_b, n_b)}{p}", flush=True)  # fmt: skip
    return {"command": "python bench/tok_vla_multitask.py " + " ".join(args.argv), "suite": suite,
            "tasks": list(tasks), "episodes_per_task": args.episodes, "steps": args.steps, "train_seed": args.seed,
            "policy_flags": list(args.policy_flag),
            "demo_seeds": [demo_seeds.start, demo_seeds.stop - 1], "eval_seeds": [eval_seeds.start, eval_seeds.stop - 1],
            "train_cpu_s": train_cpu, "train_loop_s": round(learning.checkpoint_seconds(tr, ckpt), 1),
            "load": [round(load0, 2), train_load, round(os.getloadavg()[0], 2)], "threads": 1,
            "cpus": os.cpu_count(), "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"), "rows": rows}  # fmt: skip


def compare_runs(a: dict, b: dict) -> list[dict]:
    """Arm by arm, two runs' successes and McNemar's exact p paired by evaluation seed (A first, B second).

    Raises:
        ValueError: the runs' arms (env, flags, instruction) or evaluation seeds differ, so nothing pairs.
    """
    from lerobot_embodied_eval.two_arm import PairedCounts, mcnemar_exact

    arms = [(r["task"], r["env_flags"], r["instruction"]) for r in a["rows"]]
    if (
        arms != [(r["task"], r["env_flags"], r["instruction"]) for r in b["rows"]]
        or a["eval_seeds"] != b["eval_seeds"]
    ):
        raise ValueError(
            "--compare: the two runs must share their arms and evaluation seeds (one suite, one seed)."
        )
    out = []
    for ra, rb in zip(a["rows"], b["rows"], strict=True):
        x, y = ra["outcomes"], rb["outcomes"]  # (N,) 0/1 per evaluation seed, in seed order
        counts = PairedCounts.from_outcomes(x, y)
        out.append({"task": ra["task"], "instruction": ra["instruction"], "a": sum(x), "b": sum(y), "n": len(x),
                    "a_only": counts.a_only, "b_only": counts.b_only,
                    "mcnemar_p": mcnemar_exact(counts).pvalue})  # fmt: skip
    return out


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--work", type=Path, help="datasets, checkpoint and eval outputs (required unless --compare)"
    )
    ap.add_argument(
        "--compare", nargs=2, type=Path, metavar=("A_JSON", "B_JSON"), help="compare two runs' --json"
    )
    ap.add_argument("--suite", default="reach_push", choices=list(SUITES), help="which tasks (see above)")
    ap.add_argument("--episodes", type=int, default=100, help="demos per task")
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--eval-episodes", type=int, default=100, help="paired evaluation seeds per arm")
    ap.add_argument(
        "--seed", type=int, default=0, help="training seed 0..199 (its block of lerobot_embodied.seeds)"
    )
    ap.add_argument(
        "--policy-flag", action="append", default=[], help="extra policy.key=value for lerobot train"
    )
    ap.add_argument("--json", type=Path, default=None)
    argv = sys.argv[1:] if argv is None else argv
    args = ap.parse_args(argv)
    args.argv = argv
    if args.compare:
        return args
    if args.work is None:
        ap.error("--work is required (or --compare A.json B.json).")
    for key in ("episodes", "steps", "eval_episodes"):
        if getattr(args, key) < 1:
            ap.error(f"--{key.replace('_', '-')} must be >= 1, got {getattr(args, key)}.")
    bad = [f for f in args.policy_flag if not f.startswith("policy.") or "=" not in f]
    if bad:
        ap.error(f"--policy-flag takes policy.key=value, got {bad}.")
    from lerobot_embodied import seeds

    try:
        seed_ranges(args.seed, args.episodes, args.eval_episodes)
    except seeds.SeedRangeError as e:
        ap.error(str(e))
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.compare:
        a, b = (json.loads(p.read_text()) for p in args.compare)
        for r in compare_runs(a, b):
            print(f"{r['task']} [{r['instruction']}]: {r['a']}/{r['n']} vs {r['b']}/{r['n']}; {r['a_only']} seeds only "
                  f"A solves, {r['b_only']} only B; McNemar p = {r['mcnemar_p']:.3g}")  # fmt: skip
        return 0
    doc = run(args)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
