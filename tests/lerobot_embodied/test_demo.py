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


def _report(tmp_path: Path, a: tuple[int, int], b: tuple[int, int], p: float, decision: str) -> Path:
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
    assert lines[1].startswith("No significant difference") and "p = 0.45" in lines[1]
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
    assert lines[1].startswith("No significant difference")
    assert "sequential test: no difference" in lines[1] and "reference only" in lines[1]
    assert "not significant" in lines[2]
    # And the other way: a sequential win with a fixed-n p above 0.05 is a win.
    summary = compare_summary(
        _report(tmp_path, (30, 50), (18, 50), 0.08, "a_better"), {"policy_a": "dagger", "policy_b": "bc"}
    )
    assert summary["significant"] and summary["better"] == "dagger"
    assert verdict_lines(DemoConfig(), summary, "dagger", (25, 50), {"bc": 1, "dagger": 1})[1].startswith(
        "DAgger is significantly better"
    )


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


def _stable(res: dict) -> dict:
    """demo.json without what a rerun may change: clocks, loads, log paths and the overwrite flag itself."""
    res = json.loads(json.dumps(res))
    for key in ("wall_seconds", "load_average"):
        res.pop(key, None)
    res["config"].pop("overwrite", None)
    for step in res["steps"]:
        step.pop("seconds", None)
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
