"""`lerobot compare` orchestration with the LeRobot side faked: schedule, JSONL, resume, early stop, exit codes."""

import json

import numpy as np
import pytest
from lerobot_embodied_eval.cli import main

from lerobot_embodied import compare
from lerobot_embodied.commands.compare import compare_main
from lerobot_embodied.compare import parse_args, schedule
from lerobot_embodied.durable import read_log


class FakeEnv:
    closed = False

    def close(self):
        self.closed = True


@pytest.fixture
def fake_lerobot(monkeypatch):
    """Arm a succeeds with p_a, arm b with p_b, deterministically per (seed, arm)."""
    calls = []
    rates = {"a": 0.5, "b": 0.5}

    monkeypatch.setattr(compare, "_make_env", lambda args: (None, FakeEnv()))
    monkeypatch.setattr(compare, "_load_policy", lambda spec, env_cfg, device: {"arm": spec})

    def run_episode(env, bundle, seed):
        arm = "a" if bundle["arm"].endswith("A") else "b"
        calls.append((seed, arm))
        u = np.random.default_rng([seed, ord(arm)]).random()
        return {"success": bool(u < rates[arm]), "return": float(u), "length": 50}

    monkeypatch.setattr(compare, "run_episode", run_episode)
    return calls, rates


BASE = ["policy_a=ckptA", "policy_b=ckptB", "env=fetch", "env.task=FetchPush-v4"]


def test_schedule_is_blocked_balanced_and_seeded():
    s = schedule(50, 7)
    assert len(s) == 100 and s == schedule(50, 7) and s != schedule(50, 8)
    for i in range(50):
        (b1, s1, a1), (b2, s2, a2) = s[2 * i], s[2 * i + 1]
        assert b1 == b2 == i and s1 == s2 == 7 + i and {a1, a2} == {"a", "b"}
    firsts = [s[2 * i][2] for i in range(50)]
    assert 10 < firsts.count("a") < 40  # randomized, not alternating or fixed


def test_fixed_run_writes_jsonl_report_and_plots(fake_lerobot, tmp_path, capsys):
    calls, _ = fake_lerobot
    out = tmp_path / "cmp"
    assert compare_main([*BASE, "trials=10", f"out={out}"]) == 0
    recs = read_log(out / "episodes.jsonl")
    assert len(recs) == 20 and len(calls) == 20
    assert {tuple(sorted(r)) for r in recs} == {
        ("arm", "block", "length", "order", "policy", "return", "seed", "success", "task")
    }
    # Each block's two episodes share the env seed.
    by_block = {}
    for r in recs:
        by_block.setdefault(r["block"], set()).add(r["seed"])
    assert all(len(v) == 1 for v in by_block.values())
    rep = json.loads((out / "report.json").read_text())
    assert rep["comparisons"][0]["design"] == "paired"
    for name in ("report.md", "forest.png", "difference.png"):
        assert (out / name).exists()
    assert "report:" in capsys.readouterr().out
    # The JSONL is itself a `lerobot stats report` input, paired by seed.
    assert main(["report", str(out / "episodes.jsonl"), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["comparisons"][0]["design"] == "paired"
    assert again["comparisons"][0]["task"] == "FetchPush-v4"
    assert again["comparisons"][0]["p_primary"] == rep["comparisons"][0]["p_primary"]


def test_resume_after_interruption_skips_done_episodes(fake_lerobot, tmp_path, monkeypatch):
    calls, _ = fake_lerobot
    out = tmp_path / "cmp"
    real = compare.run_episode

    def flaky(env, bundle, seed):
        if len(calls) == 7:
            raise KeyboardInterrupt
        return real(env, bundle, seed)

    monkeypatch.setattr(compare, "run_episode", flaky)
    with pytest.raises(KeyboardInterrupt):
        compare_main([*BASE, "trials=6", f"out={out}"])
    assert len(read_log(out / "episodes.jsonl")) == 7
    with open(out / "episodes.jsonl", "a") as f:
        f.write('{"block": 3, "se')  # a torn last line is ignored
    monkeypatch.setattr(compare, "run_episode", real)
    calls.clear()
    assert compare_main([*BASE, "trials=6", f"out={out}"]) == 0
    assert len(calls) == 5  # only the missing episodes ran
    recs = read_log(out / "episodes.jsonl")
    assert sorted((r["block"], r["arm"]) for r in recs) == sorted((b, a) for b in range(6) for a in "ab")


def test_resume_refuses_a_different_comparison(fake_lerobot, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert compare_main([*BASE, "trials=2", f"out={out}"]) == 0
    assert compare_main([*BASE, "trials=3", f"out={out}"]) == 2
    assert "different comparison" in capsys.readouterr().err


def test_sequential_stops_early_and_fail_if_worse(fake_lerobot, tmp_path, capsys):
    calls, rates = fake_lerobot
    rates.update(a=0.05, b=0.95)
    out = tmp_path / "seq"
    rc = compare_main([*BASE, "trials=100", "sequential=true", f"out={out}", "--fail-if-worse"])
    assert rc == 1
    rep = json.loads((out / "report.json").read_text())
    seq = rep["sequential"]["test"]
    assert seq["decision"] == "b_better" and seq["n_pairs"] < 40
    assert len(calls) < 80
    assert (out / "sequential.png").exists()
    text = capsys.readouterr()
    assert "policy_b is better" in text.out and "fail-if-worse" in text.err
    # Resuming a finished sequential comparison runs nothing more.
    calls.clear()
    assert compare_main([*BASE, "trials=100", "sequential=true", f"out={out}"]) == 0
    assert calls == []


def test_fixed_n_fail_if_worse_both_ways(fake_lerobot, tmp_path):
    _, rates = fake_lerobot
    rates.update(a=0.95, b=0.1)
    assert compare_main([*BASE, "trials=30", f"out={tmp_path / 'x'}", "fail_if_worse=true"]) == 0
    rates.update(a=0.1, b=0.95)
    assert compare_main([*BASE, "trials=30", f"out={tmp_path / 'y'}", "fail_if_worse=true"]) == 1
    assert compare_main([*BASE, "trials=30", f"out={tmp_path / 'y'}"]) == 0  # no gate, same data (resumed)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["policy_a=x", "env=fetch"], "policy_b"),
        ([*BASE, "trials=0"], "trials"),
        ([*BASE, "trials=ten"], "ten"),
        ([*BASE, "sequential=maybe"], "maybe"),
        ([*BASE, "bogus=1"], "bogus"),
        ([*BASE, "justaword"], "key=value"),
        ([*BASE, "alpha=2"], "alpha"),
    ],
)
def test_bad_arguments(argv, needle, capsys):
    assert compare_main(argv) == 2
    assert needle in capsys.readouterr().err


def test_env_kwargs_nesting_and_literals():
    a = parse_args([*BASE, "env.episode_length=20", "env.randomize.friction=[0.5,1.5]", "seed=3"])
    assert (
        a.env.task == "FetchPush-v4" and a.env.episode_length == 20
    )  # draccus, as lerobot-eval parses env.*
    assert a.env_kwargs == {  # what differs from the env type's defaults (FetchPush-v4 is the default task)
        "episode_length": 20,
        "randomize": {"friction": [0.5, 1.5]},
    }
    assert a.seed == 3 and not a.sequential


def test_too_few_trials_to_ever_reject_is_noted(fake_lerobot, tmp_path):
    out = tmp_path / "tiny"
    assert compare_main([*BASE, "trials=3", "sequential=true", f"out={out}"]) == 0
    assert "no outcome can reach significance" in (out / "report.md").read_text()


def test_report_carries_the_do_nothing_floor_of_the_paired_seeds(fake_lerobot, tmp_path, capsys):
    from lerobot_env_embodied import FetchEnv, do_nothing_floor

    out = tmp_path / "cmp"
    assert compare_main([*BASE, "trials=40", "seed=1000", f"out={out}"]) == 0
    floor = do_nothing_floor(FetchEnv(task="FetchPush-v4"), range(1000, 1040))
    assert 0 < sum(floor) < 40  # some of these seeds start solved (the block in the goal)
    recs = read_log(out / "episodes.jsonl")
    expect = {arm: sum(1 for r in recs if r["arm"] == arm and r["success"] and not floor[r["seed"] - 1000])
              for arm in ("a", "b")}  # fmt: skip
    fl = json.loads((out / "report.json").read_text())["floors"]["FetchPush-v4"]
    assert (fl["solved"], fl["trials"]) == (sum(floor), 40)
    assert sorted(fl["beyond"].values()) == sorted(expect.values())
    printed = capsys.readouterr().out
    assert f"do-nothing floor (FetchPush-v4): {sum(floor)}/40 of the paired seeds start solved" in printed
    assert "Do-nothing floor (FetchPush-v4)" in (out / "report.md").read_text()
