"""``lerobot demo``: option errors and the verdict's honesty (fast), the whole demo at tiny settings (slow).

The end-to-end run spawns eight ``lerobot`` processes (record-demos, train, dagger, compare, push, eval from the
Hub cache with a Rerun recording); at ``tiny=true`` that is 4-12 minutes on 2 shared cores (mostly process start-up), so it is ``slow``.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_embodied.args import CliError
from lerobot_embodied.demo import TINY, DemoConfig, parse_demo_args, run_demo
from lerobot_embodied.demo.report import (
    better_arm,
    compare_summary,
    floor_seeds,
    successes_beyond,
    verdict_lines,
)

BIN = Path(sys.executable).parent


# --------------------------------------------------------------------------------------------------------------------
# Options.


@pytest.mark.parametrize(
    "tokens, match",
    [
        (["bogus=1"], "unknown option 'bogus'"),
        (["steps"], "expected key=value"),
        (["demos=ten"], "demos=.ten.: Couldn.t parse"),
        (["tiny=maybe"], "tiny=.maybe.*write booleans true/false"),
        (["demos=0"], "demos must be >= 1"),
        (["trials=-3"], "trials must be >= 1"),
        (["hub_id=no_slash"], "Invalid repo id"),
        (["hub_id=a/../b"], "Invalid repo id"),
        (["task=FetchSlide-v4"], "FetchSlide-v4"),
    ],
)
def test_bad_options_name_the_value_and_the_fix(tokens, match):
    with pytest.raises(CliError, match=match):
        parse_demo_args(tokens)


def test_tiny_sets_small_values_and_explicit_options_win():
    cfg = parse_demo_args(["tiny=true", "trials=7", "out=/tmp/x", "seed=3"])
    assert cfg.trials == 7 and cfg.out == "/tmp/x" and cfg.seed == 3
    assert cfg.demos == TINY["demos"] and cfg.steps_per_round == TINY["steps_per_round"]
    default = parse_demo_args([])
    assert default == DemoConfig()
    # BC gets DAgger's final label budget and its total steps.
    assert default.bc_episodes == default.demos + default.rounds * default.episodes_per_round
    assert default.bc_steps == (default.rounds + 1) * default.steps_per_round


def test_non_empty_out_is_refused_without_overwrite(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    with pytest.raises(CliError, match="overwrite=true"):
        run_demo(DemoConfig(out=str(tmp_path)))
    assert (tmp_path / "keep.txt").read_text() == "mine"


@pytest.mark.parametrize("marker_command", [None, "compare"])
def test_overwrite_replaces_only_a_folder_an_earlier_demo_wrote(tmp_path, marker_command):
    """The one output-folder rule: overwrite=true refuses a user's folder and another command's run folder."""
    from lerobot_embodied.durable import mark_run

    if marker_command is not None:
        mark_run(tmp_path, marker_command)
    (tmp_path / "keep.txt").write_text("mine")
    with pytest.raises(CliError, match=str(tmp_path)):
        run_demo(DemoConfig(out=str(tmp_path), overwrite=True))
    assert (tmp_path / "keep.txt").read_text() == "mine"


def test_front_door_exit_status_2_on_a_bad_option(capsys):
    from lerobot_embodied.cli import main

    assert main(["demo", "rounds=two"]) == 2
    assert "rounds='two': Couldn't parse" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------------------------------
# The verdict says what the statistics say.


def _report(tmp_path: Path, a: tuple[int, int], b: tuple[int, int], p: float, decision: str,
            counts: dict | None = None) -> Path:  # fmt: skip
    from lerobot_embodied_eval.intervals import proportion_ci

    arms = []
    for name, (k, n) in (("policy_a", a), ("policy_b", b)):
        ci = proportion_ci(k, n)
        arms.append(
            {"policy": name, "successes": k, "trials": n, "estimate": k / n, "low": ci.low, "high": ci.high}
        )
    d = a[0] / a[1] - b[0] / b[1]
    cmp = {
        "policy_a": "policy_a",
        "policy_b": "policy_b",
        "difference": d,
        "difference_low": d - 0.1,
        "difference_high": d + 0.1,
        "primary_test": "mcnemar",
        "p_primary": p,
        "p_holm": p,
        **({"paired_counts": counts} if counts else {}),
    }
    seq = {"test": {"n_pairs": a[1], "discordant": 9, "s": 3, "decision": decision}, "design": {}}
    path = tmp_path / "report.json"
    path.write_text(json.dumps({"level": 0.95, "arms": arms, "comparisons": [cmp], "sequential": seq}))
    return path


def test_verdict_reports_no_significant_difference_when_p_is_large(tmp_path):
    summary = compare_summary(
        _report(tmp_path, (12, 50), (9, 50), 0.45, "futility"), {"policy_a": "dagger", "policy_b": "bc"}
    )
    assert not summary["significant"]
    assert better_arm(summary) == "dagger"
    lines = verdict_lines(DemoConfig(), summary, "dagger", (10, 50), {"bc": 1500, "dagger": 1500})
    assert len(lines) == 3
    assert "1500 expert labels each" in lines[0] and "DAgger 12/50" in lines[0] and "BC 9/50" in lines[0]
    assert (
        lines[1].startswith("Not resolved at this budget (difference [-0.04, +0.16])")
        and "p = 0.45" in lines[1]
    )
    assert "no difference" not in " ".join(lines).lower()
    assert "stopped for futility" in lines[1]
    assert "not significant" in lines[2] and "10/50" in lines[2]


def test_verdict_names_the_winner_only_when_significant(tmp_path):
    summary = compare_summary(
        _report(tmp_path, (10, 50), (30, 50), 0.001, "b_better"), {"policy_a": "dagger", "policy_b": "bc"}
    )
    assert summary["significant"] and better_arm(summary) == "bc"
    lines = verdict_lines(DemoConfig(), summary, "bc", (28, 50), {"bc": 1500, "dagger": 1500})
    assert lines[1].startswith("BC is significantly better")
    assert "sequential test: BC better" in lines[1]
    assert "(significantly better)" in lines[2]


def test_verdict_follows_the_sequential_decision_not_the_fixed_n_p(tmp_path):
    # Issue 18 item 3: the fixed-n p (0.01) would call DAgger better, but the comparison ran sequentially and the
    # sequential test, the valid one after early stopping, found no difference: the verdict must say so.
    summary = compare_summary(
        _report(tmp_path, (30, 50), (18, 50), 0.01, "no_difference"), {"policy_a": "dagger", "policy_b": "bc"}
    )
    assert not summary["significant"] and summary["basis"] == "sequential"
    lines = verdict_lines(DemoConfig(), summary, "dagger", (25, 50), {"bc": 1500, "dagger": 1500})
    assert lines[1].startswith("Not resolved at this budget")
    assert (
        "sequential test: stopped at its budget without a rejection" in lines[1]
        and "reference only" in lines[1]
    )
    assert "not significant" in lines[2]
    # And the other way: a sequential win with a fixed-n p above 0.05 is a win.
    summary = compare_summary(
        _report(tmp_path, (30, 50), (18, 50), 0.08, "a_better"), {"policy_a": "dagger", "policy_b": "bc"}
    )
    assert summary["significant"] and summary["better"] == "dagger"
    assert verdict_lines(DemoConfig(), summary, "dagger", (25, 50), {"bc": 1, "dagger": 1})[1].startswith(
        "DAgger is significantly better"
    )


def test_not_resolved_unless_tost_shows_equivalence(tmp_path):
    """Issue 33: the demo's comparison ended at its budget (16 vs 24 discordant of 80); that is not resolved, not
    "no difference"; only a TOST within the stated margin may say equivalent."""
    from lerobot_embodied.demo.report import EQUIVALENCE_MARGIN, newcomer_paragraph

    names = {"policy_a": "dagger", "policy_b": "bc"}
    wide = {"both": 40, "a_only": 16, "b_only": 24, "neither": 0}
    summary = compare_summary(_report(tmp_path, (56, 80), (64, 80), 0.27, "no_difference", wide), names)
    assert summary["equivalence"]["equivalent"] is False and EQUIVALENCE_MARGIN == 0.10
    lines = verdict_lines(DemoConfig(), summary, "bc", (40, 50), {"bc": 2000, "dagger": 2000})
    assert (
        lines[1].startswith("Not resolved at this budget (difference [")
        and "not shown either (TOST" in lines[1]
    )
    para = newcomer_paragraph(DemoConfig(), summary, "bc", (40, 50), None)
    assert "does not resolve a difference at this budget" in para and "no significant difference" not in para
    tight = {"both": 380, "a_only": 2, "b_only": 3, "neither": 15}
    summary = compare_summary(_report(tmp_path, (382, 400), (383, 400), 1.0, "no_difference", tight), names)
    assert summary["equivalence"]["equivalent"] is True
    line2 = verdict_lines(DemoConfig(), summary, "bc", (40, 50), {"bc": 2000, "dagger": 2000})[1]
    assert line2.startswith("Equivalent within +-0.10 (TOST: 90% interval [")


def test_tie_keeps_dagger_and_says_so(tmp_path):
    summary = compare_summary(
        _report(tmp_path, (5, 20), (5, 20), 1.0, "no_difference"), {"policy_a": "dagger", "policy_b": "bc"}
    )
    assert better_arm(summary) == "dagger"
    lines = verdict_lines(DemoConfig(), summary, "dagger", (3, 20), {"bc": 1000, "dagger": 1000})
    assert "equal point estimates" in lines[2]


def test_floor_of_seeds_that_start_solved(tmp_path):
    # Known answer for the FetchPush reset distribution: of seeds 1009..1011 only 1009 starts with the block in the goal
    # (the suite's do-nothing floor: zero actions for the whole episode).
    assert floor_seeds("FetchPush-v4", [1009, 1010, 1011]) == [1009]
    episodes = tmp_path / "episodes.jsonl"
    rows = [("a", 1009, True), ("b", 1009, True), ("a", 1010, True), ("b", 1010, False), ("b", 1011, True)]
    episodes.write_text(
        "".join(json.dumps({"arm": a, "seed": sd, "success": ok}) + "\n" for a, sd, ok in rows)
    )
    assert successes_beyond(episodes, [1009]) == {"a": 1, "b": 1}


def test_verdict_states_the_floor(tmp_path):
    summary = compare_summary(
        _report(tmp_path, (9, 100), (9, 100), 1.0, "no_difference"), {"policy_a": "dagger", "policy_b": "bc"}
    )
    floor = {
        "solved": 9,
        "n_seeds": 100,
        "beyond": {"dagger": 0, "bc": 0},
        "hub_eval": {"solved": 5, "beyond": 0},
    }
    lines = verdict_lines(DemoConfig(), summary, "dagger", (5, 50), {"bc": 1500, "dagger": 1500}, floor)
    assert "9/100 seeds start solved (not moving scores 0.09)" in lines[0]
    assert "successes beyond them: DAgger 0, BC 0" in lines[0]
    assert lines[2].endswith(
        "5/50 = 0.10 [0.04, 0.21] on held-out seeds (5 of them start solved; successes beyond them: 0)."
    )


# --------------------------------------------------------------------------------------------------------------------
# End to end.


@pytest.mark.timeout(1800)  # 4-12 min on 2 shared cores, depending on the load; default tier (issue 22)
def test_tiny_demo_end_to_end(tmp_path):
    out, hf_home = tmp_path / "demo_out", tmp_path / "hf_home"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HOME": str(hf_home), "HF_HUB_OFFLINE": "1"}
    cmd = [str(BIN / "lerobot"), "demo", "tiny=true", f"out={out}", "seed=0", "hub_id=test/demo_tiny"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1700)
    assert proc.returncode == 0, f"STDOUT\n{proc.stdout[-4000:]}\nSTDERR\n{proc.stderr[-4000:]}"

    res = json.loads((out / "demo.json").read_text())
    assert [s["name"] for s in res["steps"]] == [
        "record demos",
        "train BC",
        "DAgger",
        "compare",
        "push",
        "eval from hub",
    ]
    assert all(s["command"].startswith("lerobot ") for s in res["steps"])
    # BC's training and DAgger ran at the same time, each its own process; every step's CPU and load recorded.
    steps = {s["name"]: s for s in res["steps"]}
    bc, dagger = steps["train BC"], steps["DAgger"]
    assert (
        dagger["started"] < bc["started"] + bc["seconds"]
        and bc["started"] < dagger["started"] + dagger["seconds"]
    )
    assert all(s["cpu_seconds"] > 0 and s["load"]["max"] >= s["load"]["mean"] >= 0 for s in res["steps"])
    assert res["cores_busy"]["cpu_seconds"] == pytest.approx(sum(s["cpu_seconds"] for s in res["steps"]))
    assert len(res["verdict"]) == 3 and "\n".join(res["verdict"]) in proc.stdout
    # Both arms spent the same expert labels: BC's demos and DAgger's aggregate.
    assert res["expert_labels"]["bc"] == res["expert_labels"]["dagger"] > 0
    assert res["solved_at_reset"]["n_seeds"] == res["compare"]["arms"]["bc"]["trials"]
    # The pushed policy is in the Hub cache and was evaluated by id.
    assert (hf_home / "hub" / "models--test--demo_tiny" / "refs" / "main").is_file()
    assert res["hub_eval"]["episodes"] == TINY["eval_episodes"]
    info = json.loads((out / "hub_eval" / "eval_info.json").read_text())
    assert len(info["per_task"][0]["metrics"]["successes"]) == TINY["eval_episodes"]
    assert (out / "rollout.rrd").stat().st_size > 0
    for png in ("learning_curve.png", "compare/forest.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text()
    for s in res["steps"]:
        assert f"`{s['command']}`" in report
    assert (
        "![learning curve](learning_curve.png)" in report and "![forest plot](compare/forest.png)" in report
    )
    for line in res["verdict"]:
        assert line in report
    # The paragraph for a newcomer names the pushed id and how to remove it.
    assert "`lerobot hub rm test/demo_tiny`" in report
    assert "lerobot hub rm test/demo_tiny" in proc.stdout
    assert "BC's training and DAgger ran at the same time" in report
    # Every step's env seeds in their own range: the reload evaluation shares none with DAgger's collection.
    cfg = DemoConfig(**res["config"])
    assert res["steps"][-1]["command"].count(f"seed={cfg.reload_seed}") == 2
    _reruns_give_the_same_episodes(res, out, tmp_path / "again", env)


def _reruns_give_the_same_episodes(res: dict, out: Path, again: Path, env: dict) -> None:
    """The demo's DAgger step, then its comparison on the new DAgger checkpoint, run again from the same commands:
    every DAgger episode (each executed action) and every evaluation and comparison outcome, episode by episode,
    is the same (issue 33: one machine gave DAgger 69/80, another 63/80)."""
    import shlex

    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    steps = {s["name"]: shlex.split(s["command"])[1:] for s in res["steps"]}
    new_dagger = again / "dagger"
    first_dagger = Path(next(t.split("=", 1)[1] for t in steps["DAgger"] if t.startswith("out=")))
    dagger = [t if not t.startswith("out=") else f"out={new_dagger}" for t in steps["DAgger"]]
    proc = subprocess.run(
        [str(BIN / "lerobot"), *dagger], env=env, capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-3000:]

    def rounds(folder: Path) -> list[dict]:
        recs = json.loads((folder / "rounds.json").read_text())["rounds"]
        return [
            {k: r[k] for k in ("eval_successes", "rollout_success_rate", "expert_labels_total")} for r in recs
        ]

    def executed(folder: Path) -> np.ndarray:
        hf = LeRobotDataset("local/demo_dagger", root=folder / "dataset").hf_dataset.with_format(None)
        return np.array(hf["executed_action"], dtype=np.float32)

    assert rounds(new_dagger) == rounds(first_dagger)
    np.testing.assert_array_equal(executed(new_dagger), executed(first_dagger))
    old_model = next(t.split("=", 1)[1] for t in steps["compare"] if t.startswith("policy_a="))
    new_model = old_model.replace(str(first_dagger), str(new_dagger))
    compare = [
        f"policy_a={new_model}" if t.startswith("policy_a=") else f"out={again / 'compare'}" if t.startswith("out=") else t
        for t in steps["compare"]
    ]  # fmt: skip
    proc = subprocess.run(
        [str(BIN / "lerobot"), *compare], env=env, capture_output=True, text=True, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-3000:]

    def pick(path: Path) -> list[tuple]:
        rows = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
        return sorted((r["block"], r["arm"], r["seed"], r["success"]) for r in rows)

    assert pick(again / "compare" / "episodes.jsonl") == pick(out / "compare" / "episodes.jsonl")


def _stable(res: dict) -> dict:
    """demo.json without what a rerun may change: clocks, loads, log paths and the overwrite flag itself."""
    res = json.loads(json.dumps(res))
    for key in ("wall_seconds", "load_average", "cores_busy"):
        res.pop(key, None)
    res["config"].pop("overwrite", None)
    for step in res["steps"]:
        for key in ("seconds", "started", "cpu_seconds", "load"):
            step.pop(key, None)
    return res


def _episodes(path) -> list[dict]:
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return [{k: v for k, v in r.items() if "time" not in k and "second" not in k} for r in rows]


@pytest.mark.slow  # two tiny demos (~8 min on 2 cores)
@pytest.mark.timeout(3600)
def test_rerun_with_overwrite_is_idempotent(tmp_path):
    """The same demo twice into the same folder and Hub cache, the second with overwrite=true: the same results,
    the same episodes, the same files, and nothing of the first run left behind."""
    out, hf_home = tmp_path / "demo_out", tmp_path / "hf_home"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HOME": str(hf_home), "HF_HUB_OFFLINE": "1"}
    cmd = [str(BIN / "lerobot"), "demo", "tiny=true", f"out={out}", "seed=0", "hub_id=test/demo_tiny"]
    runs = []
    for extra in ([], ["overwrite=true"]):
        proc = subprocess.run([*cmd, *extra], env=env, capture_output=True, text=True, timeout=1700)
        assert proc.returncode == 0, f"STDOUT\n{proc.stdout[-4000:]}\nSTDERR\n{proc.stderr[-4000:]}"
        files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if "logs" not in p.parts)
        runs.append((_stable(json.loads((out / "demo.json").read_text())), _episodes(out / "compare" / "episodes.jsonl"),
                     files))  # fmt: skip
    (first, first_eps, first_files), (second, second_eps, second_files) = runs
    assert second == first
    assert second_eps == first_eps and len(first_eps) == 2 * TINY["trials"]
    assert second_files == first_files
    assert (hf_home / "hub" / "models--test--demo_tiny" / "refs" / "main").is_file()
