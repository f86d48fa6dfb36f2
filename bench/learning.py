"""Success against training budget: rh_diffusion, mlp, LeRobot diffusion and a small ACT on the suite's tasks.

Per task, the scripted expert's demos are recorded once (``lerobot_embodied.record.record_demos``, seed ``--seed``);
each policy trains ONE ``lerobot train`` run (fast data path where the data fits in memory; batch 64, CPU,
``OMP_NUM_THREADS=--threads``) that checkpoints at every budget; every checkpoint is evaluated by ``lerobot eval`` on
the same seeds 1000 .. 1000 + N - 1. A row: steps, training seconds (from the first log line of the training loop to
the checkpoint's weights on disk, so start-up is left out and earlier checkpoint writes are in), success k/N with its
95% Wilson interval, the do-nothing floor of those seeds (the env stepped with zero actions), success beyond the
floor (successes on the seeds the floor does not solve / their count) and McNemar's exact p, paired by seed, against
the rh_diffusion checkpoint whose training seconds are closest.

Tasks (``--tasks``): ``FetchPush-v4``, ``FetchPickAndPlace-v4`` and ``Obstacle-v0`` from state;
``FetchReach-v4-pixels``: a 64 px camera + ``agent_pos`` (the env also emits ``environment_state``; the policies are
given ``policy.input_features`` without it, so only the image and the state reach them); ``FetchReach-v4-cameras``
and ``FetchPush-v4-cameras`` (200 demos): 64 px named cameras (``--cameras``, default ``front,side``, the
goal-readout probe's pick, docs/notes/cameras.md) + ``agent_pos``, the same way; ``FetchReach-v4`` (state) is the
quick task. Policies (``--policies``): ``rh_diffusion`` and ``mlp`` (their defaults; ``rh_diffusion_flatten`` is
rh_diffusion with ``policy.image_pool=flatten``), ``diffusion``
(LeRobot's, U-Net 64/128/256, ``n_obs_steps=2 horizon=16 n_action_steps=8``, DDIM 10 steps) and ``act`` (LeRobot's,
``dim_model=128``, 2 encoder / 1 decoder layers, feed-forward 512, chunk 10); from pixels LeRobot's two get an
untrained ResNet-18 (no download offline; diffusion with group norm, as in the diffusion-policy paper).

Full run (the lead's: several hours on 2 cores)::

    python bench/learning.py --budgets 1000 2500 5000 --eval-episodes 100 --threads 1 --write-results \\
        --json /tmp/learning/learning.json --work /tmp/learning

``make bench`` (``bench/run_all.py``) runs FetchPush-v4, rh_diffusion + mlp, 50 demos, budgets 500 1500, 30 eval
episodes (a few minutes). ``--quick``: FetchReach-v4 state, 5 demos, budgets 20 40, 5 eval episodes, rh_diffusion +
mlp (plumbing only; the test runs it). ``--write-results`` writes the ``learning`` section of ``bench/RESULTS.md``
(between its markers) and ``bench/learning.png``; otherwise the PNG goes next to ``--json`` (or into ``--work``).
Runs are kept per task as JSON (``bench/learning_<task>.json``, committed): ``--merge A.json ...`` shows earlier
runs beside this one's tasks, ``--render A.json B.json --write-results`` rebuilds the section from them without
running anything (a later file's task replaces an earlier one's).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import resource
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (  # the bench folder (not a package)
    DIFFUSION_SMALL,
    checkpoint_dir,
    checkpoint_seconds,
    evaluate,
    train,
    write_results_block,
)
from lerobot_env_embodied.metaworld import BENCHMARK_TASKS as METAWORLD_TASKS  # experts 50/50 on seeds 0-49

BENCH = Path(__file__).resolve().parent
RESULTS = BENCH / "RESULTS.md"
SECTION = "learning"
EVAL_SEED = (
    1000  # training seed 0's first `comparison` seed (lerobot_embodied.seeds): the same for every policy
)


def seed_ranges(seed: int, episodes: int, eval_episodes: int) -> dict[str, range]:
    """The env seeds a run with training seed ``seed`` uses (``lerobot_embodied.seeds``): its demos and its paired
    evaluation seeds (shared by every policy of the run), each from the seed's own block; refuses overlaps."""
    from lerobot_embodied import seeds

    out = {
        f"demos (training seed {seed})": seeds.DEMOS.seeds(seed, episodes),
        f"evaluation (comparison range, training seed {seed})": seeds.COMPARISON.seeds(seed, eval_episodes),
    }
    seeds.check_disjoint(out)
    return out


class Task(NamedTuple):
    """A benchmark task: its ``lerobot`` env flags and how many demos it gets by default (a NamedTuple, not a
    dataclass: the tests load this script by path, without a ``sys.modules`` entry)."""

    env_flags: tuple[str, ...]
    demos: int = 100

    @property
    def pixels(self) -> bool:
        """True when the policies see a camera image (and not ``environment_state``)."""
        return "env.obs_type=pixels_agent_pos" in self.env_flags


#: The pixel flags of the camera tasks; ``env.cameras`` last (``with_cameras`` replaces it).
CAMERA_FLAGS = ("env.obs_type=pixels_agent_pos", "env.observation_height=64", "env.observation_width=64",
                "env.cameras=[front,side]")  # fmt: skip


def with_cameras(task: Task, cameras: Sequence[str]) -> Task:
    """``task`` with its ``env.cameras`` flag set to ``cameras``."""
    flags = [f for f in task.env_flags if not f.startswith("env.cameras=")]
    return task._replace(env_flags=(*flags, f"env.cameras=[{','.join(cameras)}]"))


TASKS: dict[str, Task] = {
    "FetchPush-v4": Task(("env=fetch", "env.task=FetchPush-v4")),
    "FetchPickAndPlace-v4": Task(("env=fetch", "env.task=FetchPickAndPlace-v4"), demos=200),
    "FetchReach-v4-pixels": Task(("env=fetch", "env.task=FetchReach-v4", "env.obs_type=pixels_agent_pos",
                                  "env.observation_height=64", "env.observation_width=64")),
    "Obstacle-v0": Task(("env=obstacle", "env.task=Obstacle-v0")),
    "FetchReach-v4": Task(("env=fetch", "env.task=FetchReach-v4")),
    # From named cameras (observation.images.<name>, 64 px; --cameras picks them, default the probe's pick
    # lerobot_env_embodied.fetch.DEFAULT_CAMERAS) + agent_pos.
    "FetchReach-v4-cameras": Task(("env=fetch", "env.task=FetchReach-v4", *CAMERA_FLAGS)),
    "FetchPush-v4-cameras": Task(("env=fetch", "env.task=FetchPush-v4", *CAMERA_FLAGS), demos=200),
    # Meta-World (LeRobot's MetaworldEnv, Meta-World's scripted experts): 50 demos from state (the 39-dim
    # environment_state), 10 from an 84 px camera + agent_pos (DP3's Diffusion Policy protocol: 10 demos, 84x84).
    **{f"metaworld-{t}": Task(("env=embodied_metaworld", f"env.task={t}"), demos=50) for t in METAWORLD_TASKS},
    **{f"metaworld-{t}-pixels": Task(("env=embodied_metaworld", f"env.task={t}", "env.obs_type=pixels_agent_pos",
                                      "env.observation_height=84", "env.observation_width=84", "env.render_quality=fast"), demos=10)
       for t in METAWORLD_TASKS},
}  # fmt: skip
CAMERA_TASKS = ("FetchReach-v4-cameras", "FetchPush-v4-cameras")
DEFAULT_TASKS = ["FetchPush-v4", "FetchPickAndPlace-v4", "FetchReach-v4-pixels", "Obstacle-v0"]
POLICIES: dict[str, list[str]] = {
    "rh_diffusion": ["policy=rh_diffusion"],
    "mlp": ["policy=mlp"],
    "tok_vla": ["policy=tok_vla"],  # its defaults (tiny PaliGemma, vector state tokens, parallel, H 8 / Ta 1)
    # rh_diffusion with its encoder's map flattened into the Linear instead of spatial-softmax keypoints: on Push
    # cameras the keypoints miss the goal (studies/camera_probe.py --pool, docs/notes/cameras.md)
    "rh_diffusion_flatten": ["policy=rh_diffusion", "policy.image_pool=flatten"],
    "diffusion": DIFFUSION_SMALL,
    "act": ["policy=act", "policy.dim_model=128", "policy.n_encoder_layers=2", "policy.n_decoder_layers=1",
            "policy.dim_feedforward=512", "policy.chunk_size=10", "policy.n_action_steps=10"],
}  # fmt: skip
#: Extra flags from pixels: LeRobot's ImageNet ResNet-18 would need a download (the bench runs offline).
PIXEL_FLAGS: dict[str, list[str]] = {
    "diffusion": ["policy.pretrained_backbone_weights=null", "policy.use_group_norm=true"],
    "act": ["policy.pretrained_backbone_weights=null"],
}
#: ``--policies`` when not given (tok_vla is opt-in: ``--policies tok_vla``; its rows are in docs/notes/tok_vla-*.md).
DEFAULT_POLICIES = ["rh_diffusion", "mlp", "diffusion", "act"]
LABELS = {"diffusion": "diffusion(64,128,256)", "act": "act small"}
REFERENCE = "rh_diffusion"
QUICK = {"tasks": ["FetchReach-v4"], "episodes": 5, "budgets": [20, 40], "eval_episodes": 5,
         "policies": ["rh_diffusion", "mlp"]}  # fmt: skip


# --------------------------------------------------------------------------------------------------------------------
# Pure helpers.


def beyond_floor(successes: Sequence[bool], floor: Sequence[bool]) -> tuple[int, int]:
    """Success on the seeds the do-nothing policy does not solve.

    Args:
        successes: (N,) the policy's outcome per seed.
        floor: (N,) the do-nothing outcome on the same seeds.

    Returns:
        ``(k, n)``: successes among the ``n`` seeds where ``floor`` is False.
    """
    if len(successes) != len(floor):
        raise ValueError(
            f"successes and floor must be paired by seed: got {len(successes)} and {len(floor)}."
        )
    kept = [bool(s) for s, f in zip(successes, floor, strict=True) if not f]
    return sum(kept), len(kept)


def nearest_by_seconds(seconds: Sequence[float], target: float) -> int:
    """Index of the entry of ``seconds`` (M,) closest to ``target``; a tie goes to the earlier (cheaper) one."""
    if not seconds:
        raise ValueError("nearest_by_seconds needs at least one candidate.")
    return min(range(len(seconds)), key=lambda i: (abs(seconds[i] - target), i))


def save_freq(budgets: Sequence[int]) -> int:
    """The checkpoint period that lands on every budget: their greatest common divisor."""
    return math.gcd(*budgets)


def pair_with_reference(rows: list[dict], reference: str = REFERENCE) -> None:
    """Fill each row's ``vs_steps``, ``vs_train_s`` and ``mcnemar_p`` against ``reference`` at equal wall-clock.

    ``rows`` are one task's rows, each with ``policy``, ``train_s`` and ``outcomes`` (N,). The reference's own rows,
    and every row when the reference did not run, get None.
    """
    from lerobot_embodied_eval.two_arm import PairedCounts, mcnemar_exact

    ref = [r for r in rows if r["policy"] == reference]
    for r in rows:
        r["vs_steps"] = r["vs_train_s"] = r["mcnemar_p"] = None
        if not ref or r["policy"] == reference:
            continue
        m = ref[nearest_by_seconds([x["train_s"] for x in ref], r["train_s"])]
        pc = PairedCounts.from_outcomes(m["outcomes"], r["outcomes"])
        r["vs_steps"], r["vs_train_s"] = m["steps"], m["train_s"]
        r["mcnemar_p"] = float(mcnemar_exact(pc).pvalue)


# --------------------------------------------------------------------------------------------------------------------
# Env, demos, floor.


def env_config(task: Task):
    """The EnvConfig the task's flags describe, parsed as ``lerobot eval`` parses them."""
    import draccus
    import lerobot_env_embodied  # noqa: F401  (registers --env.type=fetch / obstacle)

    from lerobot_embodied.args import translate_args
    from lerobot_embodied.record import EnvOnly

    return draccus.parse(EnvOnly, args=translate_args(list(task.env_flags))).env


def do_nothing_floor(env_cfg, seeds: Sequence[int]) -> list[bool]:
    """The env package's :func:`lerobot_env_embodied.do_nothing_floor` (one floor for the whole suite)."""
    from lerobot_env_embodied import do_nothing_floor as floor

    return floor(env_cfg, seeds)


def pixel_input_features(root: Path) -> str:
    """``policy.input_features`` (JSON) for a pixel dataset: its state and camera features, no environment_state.

    LeRobot's ``make_policy`` takes every non-action dataset feature as an input unless the config already names
    its inputs; naming them here is how a pixel run keeps ``observation.environment_state`` (recorded beside the
    image, since the env always emits it) away from the policy, for every policy type alike.
    """
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
    from lerobot.utils.constants import ACTION, OBS_ENV_STATE
    from lerobot.utils.feature_utils import dataset_to_policy_features

    feats = dataset_to_policy_features(LeRobotDatasetMetadata("local/learning", root=root).features)
    keep = {k: {"type": ft.type.name, "shape": list(ft.shape)} for k, ft in feats.items()
            if k not in (ACTION, OBS_ENV_STATE)}  # fmt: skip
    return json.dumps(keep, separators=(",", ":"))


def registered_policies() -> set[str]:
    """Policy types ``lerobot train policy=...`` accepts here (LeRobot's and the installed plugins')."""
    from lerobot.configs.policies import PreTrainedConfig

    from lerobot_embodied.plugins import register_plugins

    register_plugins()
    return set(PreTrainedConfig.get_known_choices())


# --------------------------------------------------------------------------------------------------------------------
# Output.


def _rate(k: int, n: int) -> str:
    from lerobot_embodied_eval.intervals import proportion_ci

    if n == 0:
        return f"{k}/{n}"
    ci = proportion_ci(k, n)
    return f"{k}/{n} [{ci.low:.2f}, {ci.high:.2f}]"


def describe(row: dict) -> str:
    """One printed line: success with its Wilson interval, the floor, success beyond it, p against rh_diffusion."""
    p = "" if row["mcnemar_p"] is None else (
        f", McNemar p = {row['mcnemar_p']:.3g} vs {REFERENCE} at {row['vs_steps']} steps ({row['vs_train_s']:.0f} s)")  # fmt: skip
    cpu = (
        ""
        if row.get("run_cpu_s") is None
        else (
            f"; training process {row['run_cpu_s']:.0f} CPU-s to the last budget, load {row['run_load']:.1f}"
        )
    )
    return (f"{row['task']} {LABELS.get(row['policy'], row['policy'])} {row['steps']} steps ({row['train_s']:.0f} s"
            f"{cpu}): "
            f"success {_rate(row['successes'], row['trials'])}, floor {row['floor']}/{row['trials']}, "
            f"beyond floor {_rate(row['beyond_k'], row['beyond_n'])}{p}")  # fmt: skip


def plot(doc: dict, path: Path) -> None:
    """Success against training wall-clock: one panel per task, a line per policy (Wilson bars), the floor dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from lerobot_embodied_eval.intervals import proportion_ci

    tasks = list(dict.fromkeys(r["task"] for r in doc["rows"]))
    n = max(len(tasks), 1)
    fig, axes = plt.subplots(1, n, figsize=(max(4.2 * n, 6.0), 3.6), squeeze=False)
    for ax, task in zip(axes[0], tasks, strict=False):
        rows = [r for r in doc["rows"] if r["task"] == task]
        for policy in dict.fromkeys(r["policy"] for r in rows):
            pts = sorted((r for r in rows if r["policy"] == policy), key=lambda r: r["train_s"])
            x = [r["train_s"] for r in pts]
            y = [r["successes"] / r["trials"] for r in pts]
            cis = [proportion_ci(r["successes"], r["trials"]) for r in pts]
            err = [
                [yi - c.low for yi, c in zip(y, cis, strict=True)],
                [c.high - yi for yi, c in zip(y, cis, strict=True)],
            ]
            ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=LABELS.get(policy, policy))
        floor = doc["floors"][task]
        ax.axhline(sum(floor) / len(floor), ls="--", color="grey", label="do-nothing floor")
        ax.set(title=task, xlabel="training wall-clock (s)", ylabel="success", ylim=(-0.03, 1.03))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(
        f"success on {doc['eval_episodes']} paired seeds (95% Wilson), {doc['threads']} torch thread(s)"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _run_paragraph(run: dict) -> str:
    return (
        f"Command: `{run['command']}`; {run['date']}; {run['cpus']} visible cores, {run['threads']} torch thread(s) "
        f"per process, 1-min load {run['load'][0]:.1f} at the start and {run['load'][1]:.1f} at the end; demos "
        f"recorded once per task (seed {run['seed']}; {', '.join(f'{t} {n}' for t, n in run['demos'].items())}).\n"
    )


def merge_runs(docs: Sequence[dict]) -> dict:
    """One document from several runs' ``--json`` outputs, later runs first in precedence.

    A task measured by a later run replaces that task's rows, floor and demos from earlier ones; each run keeps its
    header (command, date, load, ...) under ``runs``, so the section says which command produced which rows.

    Raises:
        ValueError: if the runs used different evaluation seeds or thread counts (their rows are not comparable).
    """
    out: dict = {"rows": [], "floors": {}, "demos": {}, "skipped": {}, "failed": {}, "runs": []}
    for doc in docs:
        doc = {"eval_seed": EVAL_SEED, **doc}  # runs from before it was recorded: seed 0's 1000..
        for key in ("eval_episodes", "threads", "eval_seed"):
            if key in out and out[key] != doc[key]:
                raise ValueError(f"cannot merge runs with different {key}: {out[key]} and {doc[key]}.")
            out[key] = doc[key]
        tasks = set(doc["floors"])
        out["rows"] = [r for r in out["rows"] if r["task"] not in tasks] + doc["rows"]
        out["runs"] = [run for run in out["runs"] if not set(run["demos"]) <= tasks] + doc["runs"]
        for key in ("floors", "demos", "skipped", "failed"):
            out[key].update(doc[key])
        out["quick"] = out.get("quick", False) or doc["quick"]
    return out


def render(doc: dict) -> str:
    """The ``learning`` block of RESULTS.md (``write_results_block`` adds its markers)."""
    lines = [
        "## Learning: success against training budget"
        + (" (--quick: plumbing only)" if doc["quick"] else ""),
        "",
        *[_run_paragraph(run) for run in doc["runs"]],
        "Every run: one `lerobot train` run per policy (batch 64, CPU) checkpointing at every budget; every "
        f"checkpoint evaluated by `lerobot eval` on seeds {doc.get('eval_seed', EVAL_SEED)}.."
        f"{doc.get('eval_seed', EVAL_SEED) + doc['eval_episodes'] - 1}. "
        "Training s: from the training loop's first log line to the checkpoint's weights on disk. Floor: the zero "
        "action on the same seeds; beyond floor: successes on the seeds the floor does not solve. p: McNemar exact, "
        f"paired by seed, against the {REFERENCE} checkpoint closest in training seconds.",
        "",
        "![success against training wall-clock](learning.png)",
        "",
        "| task | policy | steps | training s | success | 95% Wilson | floor | beyond floor | vs rh_diffusion | p |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    from lerobot_embodied_eval.intervals import proportion_ci

    for r in doc["rows"]:
        ci = proportion_ci(r["successes"], r["trials"])
        vs = "-" if r["vs_steps"] is None else f"{r['vs_steps']} steps ({r['vs_train_s']:.0f} s)"
        p = "-" if r["mcnemar_p"] is None else f"{r['mcnemar_p']:.3g}"
        lines.append(f"| {r['task']} | {LABELS.get(r['policy'], r['policy'])} | {r['steps']} | {r['train_s']:.0f} "
                     f"| {r['successes']}/{r['trials']} | [{ci.low:.2f}, {ci.high:.2f}] | {r['floor']}/{r['trials']} "
                     f"| {_rate(r['beyond_k'], r['beyond_n'])} | {vs} | {p} |")  # fmt: skip
    for name, why in doc["skipped"].items():
        lines.append(f"\n{name}: not run ({why}).")
    for name, why in doc["failed"].items():
        lines.append(
            f"\n{name}: FAILED (`{why.strip().splitlines()[-1] if why.strip() else '?'}`; log in the JSON)."
        )
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------------------------------
# The run.


def train_and_evaluate(
    task: str,
    policy: str,
    flags: list[str],
    root: Path,
    floor: list[bool],
    out: Path,
    args: argparse.Namespace,
) -> list[dict]:
    """One ``lerobot train`` run to the largest budget, then ``lerobot eval`` of its checkpoint at every budget.

    Returns:
        One row per budget (``pair_with_reference`` fills in the McNemar columns later).
    """
    slug = task.lower().replace("-", "_")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    tr = train(flags, root, f"local/learning_{slug}", out / "train", max(args.budgets), threads=args.threads,
               seed=args.seed, save_freq=save_freq(args.budgets), log_freq=max(save_freq(args.budgets) // 2, 1))  # fmt: skip
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU seconds of the whole training process (start-up included, to the largest budget) and the 1-min load at
    # its end: the targets are in CPU-minutes, and wall seconds mean little on a shared machine.
    cpu_s = round((after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime), 1)
    load = round(os.getloadavg()[0], 2)
    rows = []
    for steps in sorted(args.budgets):
        ckpt = checkpoint_dir(out / "train", steps)
        outcomes = evaluate(ckpt, list(TASKS[task].env_flags), out / f"eval_{steps}", args.eval_episodes,
                            threads=args.threads, seed=floor_seeds(args)[0])  # fmt: skip
        k_b, n_b = beyond_floor(outcomes, floor)
        rows.append({"task": task, "policy": policy, "steps": steps,
                     "train_s": round(checkpoint_seconds(tr, ckpt), 2), "run_cpu_s": cpu_s, "run_load": load,
                     "successes": sum(outcomes), "trials": len(outcomes), "floor": sum(floor),
                     "beyond_k": k_b, "beyond_n": n_b, "outcomes": [int(o) for o in outcomes]})  # fmt: skip
    return rows


def floor_seeds(args: argparse.Namespace) -> list[int]:
    """The run's paired evaluation seeds: training seed ``--seed``'s ``comparison`` range (1000.. for seed 0)."""
    from lerobot_embodied import seeds

    return list(seeds.COMPARISON.seeds(args.seed, args.eval_episodes))


def run(args: argparse.Namespace, work: Path) -> dict:
    """Record, train, evaluate every (task, policy); return the JSON document (``rows``, ``floors``, ...)."""
    from tqdm import tqdm

    from lerobot_embodied.record import RecordDemosConfig, record_demos

    known = registered_policies()
    skipped = {
        p: f"policy type {POLICIES[p][0].split('=')[1]!r} is not registered here (see `lerobot info`)"
        for p in args.policies
        if POLICIES[p][0].split("=")[1] not in known
    }
    policies = [p for p in args.policies if p not in skipped]
    for p, why in skipped.items():
        print(f"skipping {p}: {why}", flush=True)
    seeds = floor_seeds(args)
    doc: dict = {"rows": [], "floors": {}, "demos": {}, "skipped": skipped, "failed": {}}
    bar = tqdm(total=len(args.tasks) * len(policies), desc="learning (task, policy)", unit="run")
    for name in args.tasks:
        task = TASKS[name]
        cfg = env_config(task)
        episodes = args.episodes or task.demos
        slug = name.lower().replace("-", "_")
        demo_seeds = seed_ranges(args.seed, episodes, args.eval_episodes)[
            f"demos (training seed {args.seed})"
        ]
        root, _ = record_demos(RecordDemosConfig(env=cfg, episodes=episodes, repo_id=f"local/learning_{slug}",
                                                 root=str(work / slug / "demos"), seed=demo_seeds.start))  # fmt: skip
        floor = do_nothing_floor(cfg, seeds)
        doc["floors"][name], doc["demos"][name] = floor, episodes
        print(f"{name}: {episodes} demos; do-nothing floor {sum(floor)}/{len(floor)} of seeds "
              f"{seeds[0]}..{seeds[-1]}", flush=True)  # fmt: skip
        extra = [f"policy.input_features={pixel_input_features(Path(root))}"] if task.pixels else []
        rows = []
        for policy in policies:
            bar.set_postfix_str(f"{name} {policy}")
            flags = [*POLICIES[policy], *(PIXEL_FLAGS.get(policy, []) if task.pixels else []), *extra,
                     *task.env_flags, "env_eval_freq=0"]  # fmt: skip
            out = work / slug / policy
            try:
                rows += train_and_evaluate(name, policy, flags, Path(root), floor, out, args)
            except (RuntimeError, FileNotFoundError) as e:  # one failed run does not end a run of hours
                doc["failed"][f"{name} {policy}"] = str(e)[-2000:]
                print(f"FAILED {name} {policy}: {str(e)[-2000:]}", file=sys.stderr, flush=True)
            bar.update(1)
        pair_with_reference(rows)
        for r in rows:
            print(describe(r), flush=True)
        doc["rows"] += rows
    bar.close()
    return doc


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line; ``--quick`` fills in what was not given with tiny settings."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", choices=list(TASKS), help=f"default: {' '.join(DEFAULT_TASKS)}")
    ap.add_argument(
        "--policies", nargs="+", choices=list(POLICIES), help=f"default: {' '.join(DEFAULT_POLICIES)}"
    )
    ap.add_argument(
        "--budgets", nargs="+", type=int, help="training steps to evaluate at (default 1000 2500 5000)"
    )
    ap.add_argument("--episodes", type=int, help="demos per task (default 100; FetchPickAndPlace-v4 200)")
    ap.add_argument("--eval-episodes", type=int, help="paired evaluation seeds (seed 0: 1000..; default 100)")
    ap.add_argument("--seed", type=int, default=0,
                    help="training seed 0..199: demos, training and the paired evaluation seeds all come from its own "
                         "block of lerobot_embodied.seeds (seed 0: demos 0.., evaluation 1000..)")  # fmt: skip
    ap.add_argument("--threads", type=int, default=1, help="OMP_NUM_THREADS of the train / eval processes")
    ap.add_argument("--work", help="datasets, checkpoints and eval outputs (default: a new temporary folder)")
    ap.add_argument("--json", help="write the rows (and per-seed outcomes) to this JSON file")
    ap.add_argument("--quick", action="store_true", help="tiny settings (FetchReach state): plumbing only")
    ap.add_argument("--cameras", help="the camera tasks' cameras, comma-separated (default: front,side)")
    ap.add_argument(
        "--merge", nargs="+", metavar="JSON",
        help="earlier runs' --json files to show beside this run's tasks (this run's tasks replace theirs)",
    )  # fmt: skip
    ap.add_argument("--render", nargs="+", metavar="JSON",
                    help="run nothing: merge these runs' --json files into the PNG (and with --write-results the "
                         "section), later files winning per task")  # fmt: skip
    ap.add_argument(
        "--write-results", action="store_true", help="the learning section of bench/RESULTS.md + PNG"
    )
    args = ap.parse_args(argv)
    defaults = QUICK if args.quick else {"tasks": DEFAULT_TASKS, "budgets": [1000, 2500, 5000],
                                         "eval_episodes": 100, "policies": DEFAULT_POLICIES}  # fmt: skip
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    from lerobot_embodied import seeds

    try:  # the demos and evaluation seeds of every task: disjoint, in the training seed's block
        for name in args.tasks:
            seed_ranges(args.seed, args.episodes or TASKS[name].demos, args.eval_episodes)
    except seeds.SeedRangeError as e:
        ap.error(str(e))
    if any(b < 1 for b in args.budgets):
        ap.error(f"--budgets must be positive step counts, got {args.budgets}.")
    for key in ("episodes", "eval_episodes", "threads"):
        if getattr(args, key) is not None and getattr(args, key) < 1:
            ap.error(f"--{key.replace('_', '-')} must be >= 1, got {getattr(args, key)}.")
    if args.cameras:
        for name in CAMERA_TASKS:
            TASKS[name] = with_cameras(TASKS[name], [c.strip() for c in args.cameras.split(",") if c.strip()])
    if REFERENCE not in args.policies:
        print(f"note: {REFERENCE} is not among --policies: no McNemar column", file=sys.stderr)
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print a line per row; write JSON, PNG and (optionally) the RESULTS.md section."""
    args = parse_args(argv)
    if args.render:  # no run: the section and PNG from earlier runs' JSON
        doc = merge_runs([json.loads(Path(f).read_text()) for f in args.render])
        work = Path(args.render[-1]).parent
    else:
        work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="bench_learning_"))
        work.mkdir(parents=True, exist_ok=True)
        load0 = os.getloadavg()[0]
        doc = run(args, work)
        command = "python bench/learning.py " + " ".join(argv if argv is not None else sys.argv[1:])
        doc.update(quick=args.quick, eval_episodes=args.eval_episodes, threads=args.threads,
                   eval_seed=floor_seeds(args)[0])  # fmt: skip
        doc["runs"] = [dict(command=command.strip(), budgets=sorted(args.budgets), seed=args.seed,
                            threads=args.threads, cpus=os.cpu_count(), load=[load0, os.getloadavg()[0]],
                            demos=dict(doc["demos"]), date=dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"))]  # fmt: skip
        if args.json:
            Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            Path(args.json).write_text(json.dumps(doc, indent=1))
        if args.merge:
            doc = merge_runs([*(json.loads(Path(f).read_text()) for f in args.merge), doc])
    png = BENCH / "learning.png" if args.write_results else (
        Path(args.json).with_suffix(".png") if args.json else work / "learning.png")  # fmt: skip
    if doc["rows"]:
        plot(doc, png)
        print(f"plot: {png}")
    if args.write_results:
        write_results_block(SECTION, "python bench/learning.py --write-results", render(doc), path=RESULTS)
        print(f"wrote the {SECTION} section of {RESULTS}")
    return 1 if doc["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
