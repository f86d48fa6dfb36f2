"""``bench/learning.py``: the pure helpers against hand-computed answers, and ``--quick`` end to end."""

import json

import pytest

# --------------------------------------------------------------------------------------------------------------------
# Pure helpers.


def test_beyond_floor_counts_only_the_seeds_the_floor_leaves_unsolved(load_bench):
    learning = load_bench("learning")
    # seeds 0..4; the floor solves seed 0 only; the policy solves 0, 2, 3 -> 2 of the 4 unsolved seeds
    assert learning.beyond_floor([1, 0, 1, 1, 0], [1, 0, 0, 0, 0]) == (2, 4)
    # a policy that only "solves" what starts solved has nothing beyond the floor
    assert learning.beyond_floor([1, 1, 0], [1, 1, 0]) == (0, 1)
    assert learning.beyond_floor([1, 1], [1, 1]) == (0, 0)
    with pytest.raises(ValueError, match="paired by seed"):
        learning.beyond_floor([1, 0], [0])


def test_nearest_by_seconds_and_ties_go_to_the_cheaper_checkpoint(load_bench):
    learning = load_bench("learning")
    assert learning.nearest_by_seconds([10.0, 25.0, 60.0], 40.0) == 1  # |.-40| = 30, 15, 20
    assert learning.nearest_by_seconds([10.0, 25.0, 60.0], 45.0) == 2  # 35, 20, 15
    assert learning.nearest_by_seconds([10.0, 30.0], 20.0) == 0  # a tie
    with pytest.raises(ValueError):
        learning.nearest_by_seconds([], 1.0)


def test_one_save_freq_lands_on_every_budget(load_bench):
    learning = load_bench("learning")
    assert learning.save_freq([1000, 2500, 5000]) == 500
    assert learning.save_freq([20, 40]) == 20
    assert learning.save_freq([300]) == 300


def test_pairing_uses_the_reference_checkpoint_closest_in_wall_clock(load_bench):
    learning = load_bench("learning")
    rh = [1, 1, 1, 1, 1, 0]
    rows = [
        {"policy": "rh_diffusion", "steps": 100, "train_s": 10.0, "outcomes": [0] * 6},
        {"policy": "rh_diffusion", "steps": 500, "train_s": 50.0, "outcomes": rh},
        {"policy": "mlp", "steps": 1000, "train_s": 45.0, "outcomes": [0] * 6},
        {"policy": "mlp", "steps": 100, "train_s": 12.0, "outcomes": [0] * 6},
    ]
    learning.pair_with_reference(rows)
    assert [r["mcnemar_p"] for r in rows[:2]] == [None, None]
    assert (rows[2]["vs_steps"], rows[2]["vs_train_s"]) == (500, 50.0)
    # 5 discordant pairs, all one way: two-sided exact p = 2 * 0.5**5
    assert rows[2]["mcnemar_p"] == pytest.approx(0.0625)
    # against the 10 s checkpoint: no discordant pair, p = 1
    assert rows[3]["vs_steps"] == 100 and rows[3]["mcnemar_p"] == pytest.approx(1.0)
    alone = [{"policy": "mlp", "steps": 1, "train_s": 1.0, "outcomes": [1]}]
    learning.pair_with_reference(alone)
    assert alone[0]["mcnemar_p"] is None


def test_results_section_is_appended_then_replaced_and_the_rest_kept(load_bench):
    learning = load_bench("learning")
    common = learning.sys.modules["_common"]
    section = "{b}\nrun {n}\n{e}\n"
    b, e = common.begin_marker("learning", "cmd"), common.end_marker("learning")
    history = "# Benchmark results\n\n## rh_diffusion\n\nhand-written\n"
    first = common.write_marked_section(history, "learning", section.format(b=b, e=e, n="one"))
    assert first.startswith(history.rstrip("\n")) and first.rstrip().endswith(e)
    second = common.write_marked_section(
        first + "\n## later\n", "learning", section.format(b=b, e=e, n="two")
    )
    assert "run two" in second and "run one" not in second and second.count(b) == 1
    assert second.count("hand-written") == 1 and second.rstrip().endswith("## later")


def test_quick_fills_in_only_what_was_not_given_and_bad_budgets_are_refused(load_bench):
    learning = load_bench("learning")
    args = learning.parse_args(["--quick", "--eval-episodes", "3"])
    assert args.tasks == ["FetchReach-v4"] and args.budgets == [20, 40] and args.eval_episodes == 3
    assert learning.parse_args([]).tasks == learning.DEFAULT_TASKS
    with pytest.raises(SystemExit):
        learning.parse_args(["--budgets", "0", "10"])


def test_training_seeds_draw_disjoint_demos_and_evaluation_seeds_and_overlaps_are_refused(load_bench, capsys):
    learning = load_bench("learning")
    r0, r1 = learning.seed_ranges(0, 100, 100), learning.seed_ranges(1, 100, 100)
    assert list(r0.values()) == [range(0, 100), range(1000, 1100)]  # seed 0: the committed runs' seeds
    assert list(r1.values()) == [range(10_000_000, 10_000_100), range(10_001_000, 10_001_100)]
    assert learning.floor_seeds(learning.parse_args(["--seed", "1", "--eval-episodes", "3"])) == [
        10_001_000, 10_001_001, 10_001_002,
    ]  # fmt: skip
    with pytest.raises(SystemExit):  # 2000 demos would run into the evaluation seeds
        learning.parse_args(["--episodes", "2000"])
    assert "do not fit the 'demos' seed range" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------------------------------
# --quick end to end: record, floor, lerobot train x policies, lerobot eval x budgets, JSON + PNG.


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "bench" / "learning.py"
    spec = importlib.util.spec_from_file_location("bench_learning_quick", path)
    learning = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(learning)
    tmp = tmp_path_factory.mktemp("learning")
    js = tmp / "out" / "learning.json"
    assert learning.main(["--quick", "--work", str(tmp / "work"), "--json", str(js)]) == 0
    return learning, json.loads(js.read_text()), js


@pytest.mark.slow  # seven lerobot subprocesses (~4 min on 2 quiet cores); the pure helpers above are the fast tier
def test_quick_rows_are_complete_and_consistent(quick):
    learning, doc, js = quick
    expected = [p for p in learning.QUICK["policies"] if p not in doc["skipped"]]
    assert "rh_diffusion" in expected and doc["failed"] == {}
    assert [(r["policy"], r["steps"]) for r in doc["rows"]] == [(p, s) for p in expected for s in (20, 40)]
    floor = doc["floors"]["FetchReach-v4"]
    assert len(floor) == 5 and doc["demos"] == {"FetchReach-v4": 5}
    for r in doc["rows"]:
        assert r["task"] == "FetchReach-v4" and r["trials"] == 5 == len(r["outcomes"])
        assert 0 <= r["successes"] <= r["trials"] and r["successes"] == sum(r["outcomes"])
        assert r["floor"] == sum(floor) and r["beyond_n"] == r["trials"] - r["floor"]
        assert r["beyond_k"] == sum(o for o, f in zip(r["outcomes"], floor, strict=True) if not f)
        assert r["train_s"] > 0
        if r["policy"] == "rh_diffusion":
            assert r["mcnemar_p"] is None
        else:
            assert 0.0 <= r["mcnemar_p"] <= 1.0 and r["vs_steps"] in (20, 40)
    for p in expected:  # one training run: the 40-step checkpoint is written after the 20-step one
        s20, s40 = (r["train_s"] for r in doc["rows"] if r["policy"] == p)
        assert s40 > s20
    assert js.with_suffix(".png").stat().st_size > 0
    # every printed row carries its interval and the floor
    line = learning.describe(doc["rows"][0])
    assert "[" in line and "floor" in line and "beyond floor" in line


def _run_doc(task: str, successes: int, eval_episodes: int = 4) -> dict:
    row = {"task": task, "policy": "mlp", "steps": 10, "train_s": 1.0, "successes": successes,
           "trials": eval_episodes, "floor": 0, "beyond_k": successes, "beyond_n": eval_episodes,
           "outcomes": [1] * successes + [0] * (eval_episodes - successes), "vs_steps": None, "vs_train_s": None,
           "mcnemar_p": None}  # fmt: skip
    run = {"command": f"python bench/learning.py --tasks {task}", "date": "d", "cpus": 2, "threads": 1,
           "load": [1.0, 1.0], "seed": 0, "demos": {task: 5}, "budgets": [10]}  # fmt: skip
    return {"rows": [row], "floors": {task: [0] * eval_episodes}, "demos": {task: 5}, "skipped": {}, "failed": {},
            "quick": False, "eval_episodes": eval_episodes, "threads": 1, "runs": [run]}  # fmt: skip


def test_merged_runs_keep_each_task_from_its_latest_run_and_refuse_unpaired_seeds(load_bench):
    learning = load_bench("learning")
    merged = learning.merge_runs([_run_doc("A", 1), _run_doc("B", 2), _run_doc("A", 3)])
    assert [(r["task"], r["successes"]) for r in merged["rows"]] == [("B", 2), ("A", 3)]
    assert [run["command"] for run in merged["runs"]] == [
        "python bench/learning.py --tasks B", "python bench/learning.py --tasks A"]  # fmt: skip
    text = learning.render(merged)
    assert text.count("Command: `") == 2 and "| A | mlp | 10 |" in text and "| B | mlp | 10 |" in text
    with pytest.raises(ValueError, match="different eval_episodes"):
        learning.merge_runs([_run_doc("A", 1), _run_doc("B", 1, eval_episodes=5)])


def test_committed_learning_runs_render_the_rows_results_cites(load_bench):
    """bench/learning_*.json are the runs behind the learning section: re-rendered, every row is in RESULTS.md."""
    from pathlib import Path

    learning = load_bench("learning")
    bench = Path(__file__).resolve().parents[2] / "bench"
    docs = [json.loads(p.read_text()) for p in sorted(bench.glob("learning_*.json"))]
    assert docs, "no committed learning runs"
    text = learning.render(learning.merge_runs(docs))
    results = (bench / "RESULTS.md").read_text()
    rows = [line for line in text.splitlines() if line.startswith("| Fetch") or line.startswith("| Obstacle")]
    assert rows and all(line in results for line in rows), [line for line in rows if line not in results]


def test_render_runs_nothing_and_plots_the_merged_runs(load_bench, tmp_path):
    learning = load_bench("learning")
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_run_doc("A", 1)))
    b.write_text(json.dumps(_run_doc("B", 2)))
    assert learning.main(["--render", str(a), str(b)]) == 0
    assert (tmp_path / "learning.png").stat().st_size > 0


def test_camera_tasks_take_the_cameras_flag(load_bench):
    learning = load_bench("learning")
    task = learning.TASKS["FetchReach-v4-cameras"]
    assert task.pixels and "env.cameras=[front,side]" in task.env_flags
    moved = learning.with_cameras(task, ["front", "wrist"])
    assert moved.env_flags[-1] == "env.cameras=[front,wrist]"
    assert sum(f.startswith("env.cameras=") for f in moved.env_flags) == 1
    assert learning.TASKS["FetchPush-v4-cameras"].demos == 200


def test_the_flatten_variant_is_rh_diffusion_with_one_flag(load_bench):
    from lerobot_policy_rh_diffusion import RhDiffusionConfig

    learning = load_bench("learning")
    flags = learning.POLICIES["rh_diffusion_flatten"]
    assert flags[0] == "policy=rh_diffusion" and flags[1:] == ["policy.image_pool=flatten"]
    assert RhDiffusionConfig(image_pool="flatten").image_pool == "flatten" != RhDiffusionConfig().image_pool
