"""Unit tests: beta schedules (known answers, errors) and seeded beta-mixing (frequency, determinism)."""

import numpy as np
import pytest
from scipy import stats

from lerobot_embodied.dagger import ExpertError, ScheduleError, mix_actions, parse_schedule
from lerobot_embodied.dagger.mixing import check_expert_action, query_experts


@pytest.mark.parametrize(
    ("spec", "rounds", "expected"),
    [
        ("constant:0.5", 3, [1.0, 0.5, 0.5, 0.5]),
        ("0.3", 2, [1.0, 0.3, 0.3]),
        (0.3, 2, [1.0, 0.3, 0.3]),
        ("linear", 4, [1.0, 0.75, 0.5, 0.25, 0.0]),
        ("linear:2", 4, [1.0, 0.5, 0.0, 0.0, 0.0]),
        ("exp:0.7", 3, [1.0, 0.7, 0.49, 0.343]),
        ("0.9,0.5,0", 3, [1.0, 0.9, 0.5, 0.0]),
        ("[0.9, 0.5, 0]", 3, [1.0, 0.9, 0.5, 0.0]),
        ([0.8, 0.1], 2, [1.0, 0.8, 0.1]),
    ],
)
def test_schedule_known_answers(spec, rounds, expected):
    assert parse_schedule(spec, rounds=rounds).betas(rounds) == pytest.approx(expected)


def test_round_zero_is_expert_demos():
    for spec in ("constant:0", "exp:0.1", "linear", "0.2,0.1"):
        assert parse_schedule(spec, rounds=2)(0) == 1.0


@pytest.mark.parametrize(
    ("spec", "rounds", "match"),
    [
        ("exp:1.5", 3, r"in \[0, 1\]"),
        ("exp:0", 3, "decay D must be in"),
        ("constant", 3, "constant needs a value"),
        ("linear:0", 3, ">= 1"),
        ("cosine:2", 3, "not a number"),
        ("0.9,0.5", 3, "exactly one per round"),
        ("0.9,nan", 2, r"in \[0, 1\]"),
        ("", 2, "non-empty"),
    ],
)
def test_schedule_errors_say_what_to_write(spec, rounds, match):
    with pytest.raises(ScheduleError, match=match):
        parse_schedule(spec, rounds=rounds)


def test_linear_without_rounds_asks_for_them():
    with pytest.raises(ScheduleError, match="linear:R"):
        parse_schedule("linear")(1)


@pytest.mark.parametrize("beta", [0.0, 0.2, 0.5, 0.9, 1.0])
def test_executed_action_is_the_experts_with_frequency_beta(beta):
    rng = np.random.default_rng(123)
    n_envs, steps, a = 8, 500, 4
    expert = np.ones((n_envs, a), np.float32)
    learner = -np.ones((n_envs, a), np.float32)
    count = 0
    for _ in range(steps):
        executed, from_expert = mix_actions(expert, learner, beta, rng=rng)
        assert np.array_equal(executed[from_expert], expert[from_expert])
        assert np.array_equal(executed[~from_expert], learner[~from_expert])
        count += int(from_expert.sum())
    n = n_envs * steps
    if beta in (0.0, 1.0):
        assert count == beta * n
    else:  # exact binomial test: no evidence against frequency beta
        assert stats.binomtest(count, n, beta).pvalue > 1e-3


def test_mixing_is_seeded_and_touches_no_global_rng():
    expert, learner = np.zeros((5, 2)), np.ones((5, 2))
    np.random.seed(0)
    before = np.random.get_state()[1].copy()
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(7)
        runs.append(np.stack([mix_actions(expert, learner, 0.5, rng=rng)[1] for _ in range(20)]))
    assert np.array_equal(runs[0], runs[1])
    assert np.array_equal(before, np.random.get_state()[1])
    other = np.stack([mix_actions(expert, learner, 0.5, rng=np.random.default_rng(8))[1] for _ in range(20)])
    assert not np.array_equal(runs[0], other)


def test_per_env_generators_draw_one_coin_each():
    rngs = [np.random.default_rng([0, k]) for k in range(3)]
    _, got = mix_actions(np.zeros((3, 1)), np.ones((3, 1)), 0.5, rng=rngs)
    want = np.array([np.random.default_rng([0, k]).random() < 0.5 for k in range(3)])
    assert np.array_equal(got, want)
    with pytest.raises(ValueError, match="one per env"):
        mix_actions(np.zeros((2, 1)), np.ones((2, 1)), 0.5, rng=rngs)


def test_mixing_rejects_bad_inputs():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"\(N, A\)"):
        mix_actions(np.zeros((2, 3)), np.zeros((2, 4)), 0.5, rng=rng)
    with pytest.raises(ValueError, match="beta must be in"):
        mix_actions(np.zeros((2, 3)), np.zeros((2, 3)), 1.5, rng=rng)


def test_expert_checks_name_the_problem():
    assert check_expert_action([0, 1, 2], action_dim=3, where="x").dtype == np.float32
    with pytest.raises(ExpertError, match=r"shape \(2,\).*expected \(3,\)"):
        check_expert_action([0, 1], action_dim=3, where="seed 5, step 2")
    with pytest.raises(ExpertError, match="non-finite"):
        check_expert_action([0, np.nan, 1], action_dim=3, where="x")
    with pytest.raises(ExpertError, match="not a numeric array"):
        check_expert_action("left", action_dim=3, where="x")

    def broken():
        raise RuntimeError("lost track of the block")

    with pytest.raises(ExpertError, match=r"raised RuntimeError: lost track.*seed 9.*resume=true"):
        query_experts([broken], action_dim=3, where=lambda n: "seed 9, step 0")
