"""Success rows carry the do-nothing floor (issue 18 item 4): the env package's floor, and ``lerobot eval``'s line."""

from __future__ import annotations

import json

import pytest
from lerobot_env_embodied import FetchEnv, do_nothing_floor

from lerobot_embodied import floors
from lerobot_embodied.commands import eval as eval_command


def test_do_nothing_floor_known_seeds():
    # Of FetchPush-v4 seeds 1009..1011 only 1009 starts with the block in the goal (see tests/lerobot_embodied/test_demo.py).
    assert do_nothing_floor(FetchEnv(task="FetchPush-v4"), [1009, 1010, 1011]) == [True, False, False]


def test_floor_summary_hand_computed():
    line = floors.floor_summary([True, True, False, True, False], [True, False, False, False, False])
    # k = 3/5 = 0.60, Wilson 95% [0.23, 0.88]; floor 1/5; beyond: seeds 2 and 4 -> 2 of the 4 the floor misses.
    assert line == (
        "success 3/5 = 0.60 [0.23, 0.88] (95% Wilson); do-nothing floor 1/5 of those seeds; beyond the floor 2/4"
    )
    with pytest.raises(ValueError, match="paired"):
        floors.floor_summary([True], [True, False])


def test_bench_learning_uses_the_env_packages_floor(load_bench, monkeypatch):
    import lerobot_env_embodied

    monkeypatch.setattr(
        lerobot_env_embodied, "do_nothing_floor", lambda cfg, seeds: [s % 2 == 0 for s in seeds]
    )
    assert load_bench("learning").do_nothing_floor(None, [4, 5]) == [True, False]


def test_lerobot_eval_prints_the_floor_line(tmp_path, monkeypatch, capsys):
    """The line's arithmetic with a faked lerobot-eval; that the floor is taken on the seeds lerobot-eval really ran
    (episode j on seed + j, batched) is checked end to end in tests/test_e2e_fetch.py::test_front_door_train_then_eval
    (real lerobot-eval, seeds 1008-1009, one starting solved)."""
    out = tmp_path / "eval"

    def fake_eval(name, module, flags):  # LeRobot's lerobot-eval: 3 episodes, seeds 1009, 1010, 1011
        out.mkdir(exist_ok=True)  # as lerobot-eval does (the front door has claimed the folder already)
        info = {"per_task": [{"metrics": {"successes": [True, True, False]}}]}
        (out / "eval_info.json").write_text(json.dumps(info))
        return 0

    monkeypatch.setattr(eval_command, "run_lerobot_script", fake_eval)
    monkeypatch.setattr(eval_command, "check_types", lambda flags: None)
    monkeypatch.setattr("lerobot_embodied.obs_layout.check_policy_on_env", lambda *a: None)
    monkeypatch.setattr("lerobot_embodied.hub.verify_cached_policy", lambda *a: None)
    code = eval_command.main(
        ["policy.path=/nowhere", "env=fetch", "env.task=FetchPush-v4", "seed=1009", "eval.n_episodes=3",
         f"output_dir={out}"]
    )  # fmt: skip
    assert code == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == (
        "success 2/3 = 0.67 [0.21, 0.94] (95% Wilson); do-nothing floor 1/3 of those seeds; beyond the floor 1/2"
    )
    # the floor of the same seeds beside eval_info.json (the demo reads it instead of stepping it again)
    assert json.loads((out / floors.FLOOR_FILE).read_text()) == {
        "seeds": [1009, 1010, 1011],
        "solved": [True, False, False],
    }


def test_floor_in_background_is_the_floor():
    env = FetchEnv(task="FetchPush-v4")
    assert (
        floors.floor_in_background(env, [1009, 1010])()
        == do_nothing_floor(env, [1009, 1010])
        == [True, False]
    )
