"""`lerobot stats ...` through main(argv): documented JSON keys, exit codes, reports from files."""

import csv
import json

import pytest
from lerobot_embodied_eval.cli import main


def run_json(capsys, argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_ci_json(capsys):
    out = run_json(capsys, ["ci", "42", "50", "--method", "wilson"])
    assert {"estimate", "low", "high", "method", "level"} <= set(out)
    assert out["estimate"] == 0.84 and out["method"] == "wilson" and out["level"] == 0.95
    assert out["low"] == pytest.approx(0.7148578393696501, abs=1e-12)


def test_ci_text_and_wald_warning(capsys):
    assert main(["ci", "4", "5", "--method", "wald"]) == 0
    cap = capsys.readouterr()
    assert "4/5" in cap.out and "unreliable" in cap.err


def test_compare_json_keys(capsys):
    out = run_json(capsys, ["compare", "42", "50", "36", "50"])
    for key in (
        "p_z",
        "p_fisher",
        "p_barnard",
        "p_boschloo",
        "difference",
        "difference_low",
        "difference_high",
    ):
        assert key in out
    assert out["difference"] == pytest.approx(0.12)
    paired = run_json(capsys, ["compare", "42", "50", "36", "50", "--paired", "9", "3"])
    assert paired["paired_counts"] == {"both": 33, "a_only": 9, "b_only": 3, "neither": 5, "n": 50}
    assert paired["p_mcnemar"] == pytest.approx(0.14599609375, abs=1e-12)


def test_plan_json(capsys):
    out = run_json(
        capsys,
        ["plan", "--p1", "0.84", "--p2", "0.72", "--alpha", "0.05", "--power", "0.8", "--trials", "100"],
    )
    assert out["n_per_arm"] == 186
    assert out["n_pairs_paired"] > 0 and out["sequential"]["savings_h1"] > 0
    assert 0 < out["minimal_detectable_increase"] < 0.16


def test_simulate_json_is_seeded(capsys):
    argv = ["simulate", "--p1", "0.8", "--p2", "0.6", "--sims", "2000", "--seed", "3"]
    a = run_json(capsys, argv)
    b = run_json(capsys, argv)
    assert a == b
    assert a["type1_error"] <= 0.05 + 3 * a["type1_error_se"]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["ci", "51", "50"], "51"),
        (["ci", "4", "5", "--level", "1.5"], "1.5"),
        (["ci", "-1", "5"], "-1"),
        (["compare", "1", "0", "1", "5"], "trials"),
        (["compare", "42", "50", "36", "50", "--paired", "1", "3"], "--paired"),
        (["plan", "--p1", "0.5", "--p2", "0.5"], "differ"),
        (["report", "/nonexistent/eval_info.json"], "No such file"),
        (["nonsense"], "invalid choice"),
        (["ci", "x", "5"], "invalid float"),
    ],
)
def test_errors_exit_nonzero_with_message(capsys, argv, needle):
    assert main(argv) == 2
    assert needle in capsys.readouterr().err


def _eval_info(path, successes, rewards=None):
    path.parent.mkdir(parents=True, exist_ok=True)
    info = {
        "per_task": [
            {
                "task_group": "FetchPush-v4",
                "task_id": 0,
                "metrics": {"successes": successes, "sum_rewards": rewards or [0.0] * len(successes)},
            }
        ],
        "overall": {"pc_success": 100 * sum(successes) / len(successes)},
    }
    path.write_text(json.dumps(info))
    return path


def test_report_from_eval_info_files(tmp_path, capsys):
    a = _eval_info(
        tmp_path / "policy_a" / "eval_info.json", [True] * 18 + [False] * 2, [float(i) for i in range(20)]
    )
    b = _eval_info(tmp_path / "policy_b" / "eval_info.json", [True] * 8 + [False] * 12)
    out_dir = tmp_path / "report"
    out = run_json(capsys, ["report", str(a), str(b), "--out", str(out_dir)])
    arms = {x["policy"]: x for x in out["arms"]}
    assert arms["policy_a"]["successes"] == 18 and arms["policy_b"]["trials"] == 20
    assert (
        arms["policy_a"]["return_low"] <= arms["policy_a"]["return_mean"] <= arms["policy_a"]["return_high"]
    )
    (cmp,) = out["comparisons"]
    assert cmp["design"] == "paired" and cmp["primary_test"] == "mcnemar"
    assert cmp["paired_counts"] == {"both": 8, "a_only": 10, "b_only": 0, "neither": 2, "n": 20}
    assert cmp["p_primary"] == pytest.approx(2 / 1024, abs=1e-12)
    for name in ("report.md", "report.json", "forest.png", "difference.png"):
        assert (out_dir / name).stat().st_size > 0
    assert "policy_a is better than policy_b" in (out_dir / "report.md").read_text()


def test_report_from_csv_with_blocks_and_names(tmp_path, capsys):
    path = tmp_path / "robot.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["policy", "trial", "success", "block"])
        for i in range(10):
            w.writerow(["old", i, int(i < 5), f"s{i}"])
            w.writerow(["new", i, "true" if i < 7 else "false", f"s{i}"])
            w.writerow(["newer", i, 1, f"s{i}"])
    out = run_json(capsys, ["report", str(path)])
    assert len(out["comparisons"]) == 3  # all pairs, Holm and BH across them
    assert all(c["design"] == "paired" for c in out["comparisons"])
    assert all("p_holm" in c and "p_bh" in c for c in out["comparisons"])
    indep = run_json(capsys, ["report", str(path), "--independent"])
    assert all(c["primary_test"] == "boschloo" for c in indep["comparisons"])
    assert main(["report", str(path)]) == 0
    assert "No significant difference" in capsys.readouterr().out


def test_report_csv_without_block_is_independent_and_bad_rows_fail(tmp_path, capsys):
    path = tmp_path / "robot.csv"
    path.write_text("policy,trial,success\na,1,1\na,2,0\nb,1,1\nb,2,1\n")
    out = run_json(capsys, ["report", f"{path}"])
    assert out["comparisons"][0]["design"] == "independent"
    bad = tmp_path / "bad.csv"
    bad.write_text("policy,trial,success\na,1,maybe\n")
    assert main(["report", str(bad)]) == 2
    assert "maybe" in capsys.readouterr().err
    nocol = tmp_path / "nocol.csv"
    nocol.write_text("name,outcome\na,1\n")
    assert main(["report", str(nocol)]) == 2
    assert "policy" in capsys.readouterr().err


def test_analyze_bootstrap_is_seeded():
    import numpy as np
    from lerobot_embodied_eval.report import Trials, analyze

    rets = np.random.default_rng(0).normal(size=30)
    t = [Trials("p", "t", (rets > 0).astype(int), None, rets)]
    a = analyze(t, seed=5).arms[0]
    b = analyze(t, rng=np.random.default_rng(5)).arms[0]
    c = analyze(t, seed=6).arms[0]
    assert a == b and a["return_low"] != c["return_low"]


def test_report_multi_task_eval_info_holm_across_tasks(tmp_path, capsys):
    def write(name, per_task):
        p = tmp_path / name / "eval_info.json"
        p.parent.mkdir()
        p.write_text(json.dumps({"per_task": [
            {"task_group": "fetch", "task_id": i, "metrics": {"successes": s}} for i, s in enumerate(per_task)
        ]}))  # fmt: skip
        return str(p)

    a = write("a", [[1] * 20, [1] * 10 + [0] * 10])
    b = write("b", [[0] * 20, [1] * 10 + [0] * 10])
    out = run_json(capsys, ["report", a, b])
    by_task = {c["task"]: c for c in out["comparisons"]}
    assert set(by_task) == {"fetch_0", "fetch_1"}
    p0 = by_task["fetch_0"]["p_primary"]
    assert p0 == pytest.approx(2 * 0.5**20, rel=1e-9)
    assert by_task["fetch_0"]["p_holm"] == pytest.approx(2 * p0, rel=1e-9)  # m = 2 comparisons
    assert by_task["fetch_1"]["p_holm"] == 1.0
