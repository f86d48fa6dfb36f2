"""``bench/tok_vla_multitask.py``: its arms, seeds and flags, and the merged two-task dataset it trains on."""

from __future__ import annotations

import math

import numpy as np
import pytest


def test_arms_pair_each_env_with_its_own_and_the_other_instruction(load_bench):
    mt = load_bench("tok_vla_multitask")
    assert mt.arms() == [
        ("FetchReach-v4", "own", None),
        ("FetchReach-v4", "swapped (FetchPush-v4)", "push the block to the red target"),
        ("FetchPush-v4", "own", None),
        ("FetchPush-v4", "swapped (FetchReach-v4)", "move the gripper to the red target"),
    ]
    assert mt.env_flags("FetchReach-v4") == ["env=fetch", "env.task=FetchReach-v4", "env.env_state_dim=15"]
    assert mt.arms("strict") == [
        ("FetchPush-v4:reach", "own", None),
        ("FetchPush-v4:reach", "swapped (FetchPush-v4)", "push the block to the red target"),
        ("FetchPush-v4", "own", None),
        ("FetchPush-v4", "swapped (FetchPush-v4:reach)", "move the gripper to the red target"),
    ]


def test_metaworld_suites_give_each_env_its_instruction_and_the_next_tasks(load_bench):
    from lerobot_env_embodied.metaworld import BENCHMARK_TASKS, MT10_TASKS, task_description

    mt = load_bench("tok_vla_multitask")
    arms = mt.arms("metaworld5")
    assert len(arms) == 2 * len(BENCHMARK_TASKS) and arms[:2] == [
        ("drawer-open-v3", "own", None),
        ("drawer-open-v3", "swapped (dial-turn-v3)", task_description("dial-turn-v3")),
    ]
    assert arms[-1] == ("stick-push-v3", "swapped (drawer-open-v3)", task_description("drawer-open-v3"))
    assert mt.instruction_of("push-v3", "metaworld5") == "Push the puck to a goal"
    assert mt.env_flags("push-v3", "metaworld5") == ["env=embodied_metaworld", "env.task=push-v3"]
    assert [t for t, label, _ in mt.arms("mt10") if label == "own"] == list(MT10_TASKS)
    prompts = {t: p for t, label, p in mt.arms("mt10") if label != "own"}
    assert all(p != mt.instruction_of(t, "mt10") for t, p in prompts.items())  # every swap is another task's


def test_seeds_come_from_the_training_seeds_block_and_bad_options_are_refused(load_bench, capsys):
    mt = load_bench("tok_vla_multitask")
    demos, evals = mt.seed_ranges(1, 100, 100).values()
    assert (demos.start, evals.start) == (10_000_000, 10_001_000)
    args = mt.parse_args(["--work", "w", "--policy-flag", "policy.action_readout=expected"])
    assert (
        args.steps == 8000 and args.episodes == 100 and args.policy_flag == ["policy.action_readout=expected"]
    )
    for bad in (
        ["--suite", "pick"],
        ["--steps", "0"],
        ["--policy-flag", "steps=3"],
        ["--seed", "200"],
    ):
        with pytest.raises(SystemExit):
            mt.parse_args(["--work", "w", *bad])
    assert "error" in capsys.readouterr().err


def test_merged_dataset_holds_both_tasks_with_their_instructions_at_one_width(load_bench, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    mt = load_bench("tok_vla_multitask")
    root = mt.record_merged(tmp_path, "reach_push", episodes=1, demo_seed=0)
    ds = LeRobotDataset(mt.REPO_ID, root=root)
    assert ds.meta.total_episodes == 2 and set(ds.meta.tasks.index) == {
        "move the gripper to the red target",
        "push the block to the red target",
    }
    assert ds.meta.features["observation.environment_state"]["shape"] in ([15], (15,))
    first, last = ds[0], ds[len(ds) - 1]
    assert (
        first["task"] == "move the gripper to the red target"
        and last["task"] == "push the block to the red target"
    )
    np.testing.assert_array_equal(first["observation.environment_state"][6:].numpy(), np.zeros(9, np.float32))
    assert (
        mt.record_merged(tmp_path, "reach_push", episodes=1, demo_seed=0) == root
    )  # reused, not re-recorded


def test_compare_pairs_two_runs_arm_by_arm_and_refuses_unpaired_runs(load_bench):
    mt = load_bench("tok_vla_multitask")
    row = {"task": "FetchPush-v4", "env_flags": ["env=fetch"], "instruction": "own"}
    a = {"eval_seeds": [1000, 1009], "rows": [{**row, "outcomes": [1] * 8 + [0, 0]}]}
    b = {"eval_seeds": [1000, 1009], "rows": [{**row, "outcomes": [0] * 8 + [1, 1]}]}
    (r,) = mt.compare_runs(a, b)
    assert (r["a"], r["b"], r["a_only"], r["b_only"]) == (8, 2, 8, 2)
    assert r["mcnemar_p"] == pytest.approx(
        2 * sum(math.comb(10, k) for k in range(3)) / 2**10
    )  # exact binomial
    with pytest.raises(ValueError, match="evaluation seeds"):
        mt.compare_runs(a, {**b, "eval_seeds": [2000, 2009]})


def test_metaworld_tasks_merge_into_one_dataset_with_their_instructions(load_bench, tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_env_embodied.metaworld import task_description

    mt = load_bench("tok_vla_multitask")
    monkeypatch.setitem(
        mt.SUITES, "mw_two", {t: mt.SUITES["metaworld5"][t] for t in ("drawer-open-v3", "push-v3")}
    )
    ds = LeRobotDataset(mt.REPO_ID, root=mt.record_merged(tmp_path, "mw_two", episodes=1, demo_seed=0))
    assert ds.meta.total_episodes == 2
    assert set(ds.meta.tasks.index) == {task_description("drawer-open-v3"), task_description("push-v3")}
    assert ds.meta.features["observation.environment_state"]["shape"] in ([39], (39,))
    assert ds[0]["task"] == task_description("drawer-open-v3")
    assert ds[len(ds) - 1]["task"] == task_description("push-v3")
