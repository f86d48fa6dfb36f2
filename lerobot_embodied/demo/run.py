"""``lerobot demo`` end to end: :func:`run_demo` runs the steps (:mod:`.steps`) and writes the report (:mod:`.report`)."""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

from lerobot_embodied.args import CliError
from lerobot_embodied.durable import atomic_write_json, check_output_folder, mark_run, safe_remove_output

from .config import DemoConfig
from .report import (
    better_arm,
    compare_summary,
    eval_successes,
    expert_labels,
    floor_seeds,
    learning_curve,
    successes_beyond,
    verdict_lines,
    write_report,
)
from .steps import LoadSampler, Step, run_concurrently, run_step

#: Steps that depend on nothing but the recorded demos run at the same time (one torch thread each: both cores).
CONCURRENT = ("train BC", "DAgger")


def cores_busy(steps: list[Step], wall: float) -> dict[str, float]:
    """CPU seconds of all steps over the demo's wall time (the cores kept busy on average), and the same over the
    concurrent steps' span: ``{"cpu_seconds", "overall", "concurrent"}``."""
    cpu = sum(s.cpu_seconds for s in steps)
    both = [s for s in steps if s.name in CONCURRENT]
    span = max((s.started + s.seconds for s in both), default=0.0) - min(
        (s.started for s in both), default=0.0
    )
    return {
        "cpu_seconds": cpu,
        "overall": cpu / wall if wall > 0 else 0.0,
        "concurrent": sum(s.cpu_seconds for s in both) / span if span > 0 else 0.0,
    }


def run_demo(cfg: DemoConfig, *, t0: float | None = None) -> dict:
    """Run every step of the demo (see the module docstring); returns the ``out/demo.json`` summary."""
    out = Path(cfg.out)
    if out.exists() and any(out.iterdir()):
        if not cfg.overwrite:
            raise CliError(
                f"{out} exists and is not empty; pass overwrite=true to replace it or out=NEW_DIR."
            )
        check_output_folder(
            out, "demo"
        )  # the suite's one rule: only a folder an earlier `lerobot demo` wrote
        safe_remove_output(out, "run")
    mark_run(out, "demo")
    # Wall time counts from here (main: from the command's start).
    t0 = time.perf_counter() if t0 is None else t0
    sampler = LoadSampler()
    task, seed = cfg.task, cfg.seed
    bc_data, bc_dir, dagger_dir = out / "data" / "bc_demos", out / "bc", out / "dagger"
    bc_model = bc_dir / "checkpoints" / "last" / "pretrained_model"
    dagger_model = dagger_dir / "checkpoints" / f"round_{cfg.rounds}" / "pretrained_model"
    logs = out / "logs"
    # Every step's seeds in their own range (lerobot_embodied.seeds; checked in config).
    eval_seed = cfg.reload_seed

    def step(name: str, *argv: str) -> Step:
        return Step(name=name, argv=list(argv), log=str(logs / f"{name.replace(' ', '_')}.log"))

    plan = [
        step(
            "record demos",
            "record-demos",
            "env=fetch",
            f"env.task={task}",
            f"episodes={cfg.bc_episodes}",
            "repo_id=local/demo_bc",
            f"root={bc_data}",
            f"seed={cfg.demo_seed}",
        ),
        step(
            "train BC",
            "train",
            "policy=rh_diffusion",
            "dataset.repo_id=local/demo_bc",
            f"dataset.root={bc_data}",
            f"steps={cfg.bc_steps}",
            f"batch_size={cfg.batch_size}",
            "num_workers=0",
            f"log_freq={max(1, cfg.bc_steps // 5)}",
            f"save_freq={cfg.bc_steps}",
            f"seed={seed}",
            "policy.device=cpu",
            f"output_dir={bc_dir}",
        ),
        step(
            "DAgger",
            "dagger",
            "env=fetch",
            f"env.task={task}",
            "policy.learner.type=rh_diffusion",
            f"rounds={cfg.rounds}",
            f"demo_episodes={cfg.demos}",
            f"episodes_per_round={cfg.episodes_per_round}",
            "beta=exp:0.5",
            f"steps_per_round={cfg.steps_per_round}",
            # Warm-started, so DAgger's final learner has trained as many steps as BC within the demo's time budget
            # (`lerobot dagger` itself retrains from scratch by default; see bench/RESULTS.md, dagger).
            "warm_start=true",
            f"batch_size={cfg.batch_size}",
            f"eval_episodes={cfg.dagger_eval_episodes}",
            f"n_envs={min(10, cfg.dagger_eval_episodes)}",
            "repo_id=local/demo_dagger",
            f"out={dagger_dir}",
            f"seed={seed}",
        ),
        step(
            "compare",
            "compare",
            f"policy_a={dagger_model}",
            f"policy_b={bc_model}",
            "name_a=dagger",
            "name_b=bc",
            "env=fetch",
            f"env.task={task}",
            f"trials={cfg.trials}",
            "sequential=true",
            f"seed={cfg.compare_seed}",
            f"out={out / 'compare'}",
            "device=cpu",
        ),
    ]
    total = len(plan) + 2
    steps: list[Step] = []
    together = [s for s in plan if s.name in CONCURRENT]
    for s in plan:
        if s.name in CONCURRENT:  # BC's training and DAgger: independent, each on its own core
            if s is together[0]:
                steps += run_concurrently(together, first_index=len(steps) + 1, total=total, t0=t0)
            continue
        watch = (
            (out / "compare" / "episodes.jsonl", 2 * cfg.trials, "compare episodes")
            if s.name == "compare"
            else None
        )
        steps.append(run_step(s, index=len(steps) + 1, total=total, t0=t0, watch=watch))

    # lerobot compare names its arms name_a / name_b in the report (full paths in episodes.jsonl).
    names = {"dagger": "dagger", "bc": "bc", str(dagger_model): "dagger", str(bc_model): "bc"}
    summary = compare_summary(out / "compare" / "report.json", names)
    best = better_arm(summary)
    best_model = dagger_model if best == "dagger" else bc_model
    episodes = out / "compare" / "episodes.jsonl"
    compare_seeds = sorted(
        {int(json.loads(x)["seed"]) for x in episodes.read_text().splitlines() if x.strip()}
    )
    # lerobot compare stepped the floor of these seeds already (report.json's floors): read it, do not step it again
    floors = json.loads((out / "compare" / "report.json").read_text()).get("floors", {}).get(task, {})
    if "seeds" in floors and floors.get("trials") == len(compare_seeds):
        solved = sorted(int(x) for x in floors["seeds"])
    else:
        solved = floor_seeds(task, compare_seeds)
    beyond = successes_beyond(episodes, solved)
    floor = {
        "solved": len(solved),
        "n_seeds": len(compare_seeds),
        "seeds": solved,
        "beyond": {"dagger": beyond["a"], "bc": beyond["b"]},
    }
    summary["floor"] = floor
    steps.append(
        run_step(
            step("push", "push", str(best_model), cfg.hub_id, "--message", f"lerobot demo: {best} on {task}"),
            index=len(steps) + 1,
            total=total,
            t0=t0,
        )
    )
    steps.append(
        run_step(
            step(
                "eval from hub",
                "eval",
                f"policy.path={cfg.hub_id}",
                "env=fetch",
                f"env.task={task}",
                f"eval.n_episodes={cfg.eval_episodes}",
                f"eval.batch_size={min(10, cfg.eval_episodes)}",
                f"seed={eval_seed}",
                f"output_dir={out / 'hub_eval'}",
                "policy.device=cpu",
                f"rerun={out / 'rollout.rrd'}",
                f"rerun.seed={eval_seed}",
            ),
            index=len(steps) + 1,
            total=total,
            t0=t0,
        )
    )
    successes = eval_successes(out / "hub_eval" / "eval_info.json")
    hub_eval = (sum(successes), len(successes))
    # lerobot-eval resets episode j with seed + j (batches of eval.batch_size consecutive seeds).
    hub_seeds = [eval_seed + j for j in range(len(successes))]
    saved = (
        out / "hub_eval" / "floor.json"
    )  # lerobot eval stepped this floor already (lerobot_embodied.floors)
    known = json.loads(saved.read_text()) if saved.is_file() else {}
    if known.get("seeds") == hub_seeds:
        hub_solved = {s for s, z in zip(hub_seeds, known["solved"], strict=True) if z}
    else:
        hub_solved = set(floor_seeds(task, hub_seeds))
    floor["hub_eval"] = {
        "solved": len(hub_solved),
        "beyond": sum(ok for j, ok in enumerate(successes) if eval_seed + j not in hub_solved),
    }

    labels = expert_labels(bc_data, dagger_dir)
    plots = {
        "learning_curve": learning_curve(out, dagger_dir, summary["arms"]["bc"], labels["bc"]),
        "forest": out / "compare" / "forest.png",
    }
    verdict = verdict_lines(cfg, summary, best, hub_eval, labels, floor)
    wall = time.perf_counter() - t0
    load = sampler.stop()
    for s in steps:
        s.load = sampler.window(t0 + s.started, t0 + s.started + s.seconds)
    report = write_report(out, cfg, steps, summary, best, hub_eval, labels, verdict, wall, load, plots)
    result = {
        "config": asdict(cfg),
        "wall_seconds": wall,
        "load_average": load,
        "steps": [
            {
                "name": s.name,
                "command": s.command,
                "seconds": s.seconds,
                "log": s.log,
                "started": s.started,
                "cpu_seconds": s.cpu_seconds,
                "load": s.load,
            }
            for s in steps
        ],
        "cores_busy": cores_busy(steps, wall),
        "compare": summary,
        "best": best,
        "hub_id": cfg.hub_id,
        "hub_eval": {"successes": hub_eval[0], "episodes": hub_eval[1]},
        "expert_labels": labels,
        "solved_at_reset": floor,
        "verdict": verdict,
        "paths": {
            "report": str(report),
            "dataset_bc": str(bc_data),
            "bc_model": str(bc_model),
            "dagger": str(dagger_dir),
            "dagger_model": str(dagger_model),
            "compare": str(out / "compare"),
            "hub_eval": str(out / "hub_eval"),
            "rerun": str(out / "rollout.rrd"),
            "learning_curve": str(plots["learning_curve"]),
            "forest": str(plots["forest"]),
        },
    }
    atomic_write_json(out / "demo.json", result)
    return result
