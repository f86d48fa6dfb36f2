"""``lerobot experiment``: option parsing, errors that name the bad value, the pieces each experiment's claim rests
on (log-log fit and bootstrap, reaction lag, the Lane task's expert), and ``compounding`` end to end at tiny settings.

The obstacle experiments (multimodality, ensembling, randomization) each take well over 20 s even at tiny settings
(demo recording, dataset load, rh_diffusion training), so they run only in the slow tier
(``test_experiments_slow.py``).
"""

import json
import math

import numpy as np
import pytest

from lerobot_embodied.args import CliError, parse_config
from lerobot_embodied.cli import main
from lerobot_embodied.experiments import EXPERIMENTS
from lerobot_embodied.experiments import compounding as comp
from lerobot_embodied.experiments.common import wilson
from lerobot_embodied.experiments.ensembling import EnsemblingConfig, reaction_lag
from lerobot_embodied.experiments.multimodality import MultimodalityConfig
from lerobot_embodied.experiments.randomization import RandomizationExperimentConfig


# -- options and errors ----------------------------------------------------------------------------------------
def parse_options(cls, tokens):
    return parse_config(cls, tokens, command="experiment x")


def test_parse_options_coerces_types_and_accepts_dashes():
    cfg = parse_options(comp.CompoundingConfig, ["horizons=[4,8,16]", "--obs_noise=0.2", "beta=exp:0.7",
                                                 "rounds=2", "out=/tmp/x"])  # fmt: skip
    assert cfg.horizons == (4, 8, 16) and all(isinstance(h, int) for h in cfg.horizons)
    assert cfg.obs_noise == 0.2 and cfg.beta == "exp:0.7" and cfg.rounds == 2 and cfg.out == "/tmp/x"
    r = parse_options(RandomizationExperimentConfig, ["train_friction=[0.5,2]", "eval_frictions=[1]"])
    assert r.train_friction == (0.5, 2.0) and r.eval_frictions == (1.0,)
    e = parse_options(EnsemblingConfig, ["decays=[0,1]"])
    assert e.decays == (0.0, 1.0)


@pytest.mark.parametrize(
    ("cls", "token", "needle"),
    [
        (MultimodalityConfig, "demoz=5", "unknown option 'demoz'"),
        (MultimodalityConfig, "demos", "Malformed argument 'demos': expected key=value"),
        (RandomizationExperimentConfig, "train_friction=0.5,2", "train_friction='0.5,2'"),
        (MultimodalityConfig, "demos=many", "demos='many'"),
        (comp.CompoundingConfig, "horizons=[10,5,20]", "horizons=[10, 5, 20]"),
        (comp.CompoundingConfig, "beta=sometimes", "beta='sometimes'"),
        (comp.CompoundingConfig, "obs_noise=0", "obs_noise=0.0"),
        (EnsemblingConfig, "decays=[-1]", "decays=[-1.0]"),
        (EnsemblingConfig, "push_dx=2", "push_dx=2.0"),
        (RandomizationExperimentConfig, "train_friction=[2,1]", "train_friction=[2.0, 1.0]"),
        (RandomizationExperimentConfig, "eval_frictions=[0]", "eval_frictions=[0.0]"),
    ],
)
def test_bad_options_name_the_value(cls, token, needle):
    with pytest.raises(CliError) as e:
        parse_options(cls, [token])
    assert needle in str(e.value)


def test_unknown_experiment_names_it_and_lists_the_valid_ones(capsys):
    assert main(["experiment", "compunding"]) == 2
    err = capsys.readouterr().err
    assert "unknown experiment 'compunding'" in err
    assert all(name in err for name in EXPERIMENTS)


def test_bad_option_through_the_front_door(capsys):
    assert main(["experiment", "compounding", "horizonz=[1,2,3]"]) == 2
    err = capsys.readouterr().err
    assert "unknown option 'horizonz'" in err and "horizons" in err


def test_help_lists_every_experiment_and_its_options(capsys):
    assert main(["experiment", "--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in EXPERIMENTS)
    for name in EXPERIMENTS:
        assert main(["experiment", name, "--help"]) == 0
        out = capsys.readouterr().out
        assert "options" in out and "out=" in out and "seed=" in out


# -- the pieces the claims rest on ----------------------------------------------------------------------------
def test_loglog_fit_recovers_known_slopes():
    hs = [5, 10, 20, 40]
    assert comp.loglog_fit(hs, [0.01 * h**2 for h in hs])[0] == pytest.approx(2.0)
    assert comp.loglog_fit(hs, [3.0 * h for h in hs])[0] == pytest.approx(1.0)
    assert math.isnan(comp.loglog_fit(hs, [0.0, 1.0, 2.0, 3.0])[0])  # log of a zero mean: no fit


def test_bootstrap_slopes_centre_on_the_fit_and_are_seeded():
    rng = np.random.default_rng(0)
    hs = [4, 8, 16, 32]
    costs = [rng.poisson(0.02 * h * h, size=4000) for h in hs]  # mean excess cost ~ T^2
    slope = comp.loglog_fit(hs, [c.mean() for c in costs])[0]
    a = comp.bootstrap_slopes(hs, costs, 400, np.random.default_rng(1))
    b = comp.bootstrap_slopes(hs, costs, 400, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    lo, hi = np.percentile(a, [2.5, 97.5])
    assert lo < slope < hi and 1.8 < slope < 2.2
    # A constant cost has no spread: every resample gives the same slope.
    const = comp.bootstrap_slopes(hs, [np.full(100, h) for h in hs], 20, np.random.default_rng(2))
    np.testing.assert_allclose(const, 1.0)


def test_lane_expert_never_leaves_the_lane_and_a_straight_learner_does():
    rng = np.random.default_rng(0)
    expert = comp.rollout(None, 30, 200, rng, obs_noise=0.18)
    assert (
        expert["cost"].sum() == 0
        and expert["obs"].shape == (200, 30, 2)
        and expert["label"].shape == (200, 30)
    )
    assert set(np.unique(expert["label"])) <= {-1, 0, 1}
    # Always going straight leaves the lane whenever the drift is non-zero.
    straight = comp.rollout(
        lambda o: np.zeros(len(o), dtype=np.int64), 30, 200, np.random.default_rng(0), 0.18
    )
    assert straight["cost"].mean() > 10
    # beta = 1 executes the expert whatever the learner says.
    mixed = comp.rollout(
        lambda o: np.ones(len(o), dtype=np.int64), 30, 50, np.random.default_rng(0), 0.18, beta=1.0
    )
    assert mixed["cost"].sum() == 0
    # From off the lane the expert steers back: k=2 with no drift -> action -1.
    assert comp.expert_action(np.array([2, -2, 0]), np.array([0, 0, 1])).tolist() == [-1, 1, -1]


def test_reaction_lag_counts_steps_until_the_heading_turns_halfway():
    rec = {"push_step": 2, "theta_before": 0.0, "theta_after": math.pi / 2}  # from +x to +y
    headings = [
        0.0,
        0.0,
        0.0,
        0.1,
        0.5,
        1.0,
        1.5,
    ]  # executed action headings; index 3 is the first after the push
    actions = np.array([[math.cos(h), math.sin(h)] for h in headings])
    assert reaction_lag(actions, rec, window=10) == 2  # 1.0 rad is the first nearer pi/2 than 0
    assert reaction_lag(actions, rec, window=2) is None  # censored within 2 steps
    assert reaction_lag(actions[:4], rec, window=10) is None  # the episode ended first


def test_wilson_matches_the_harness():
    ci = wilson(40, 40)
    assert ci["low"] == pytest.approx(0.9124, abs=1e-4) and ci["high"] == pytest.approx(1.0) and ci["k"] == 40


# -- compounding end to end, tiny ------------------------------------------------------------------------------
TINY = ["horizons=[3,6,12]", "rounds=2", "labels_per_round=600", "train_steps=60", "eval_episodes=1500",
        "bootstrap=100", "width=16"]  # fmt: skip


def test_compounding_tiny_writes_a_seeded_report(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["experiment", "compounding", *TINY, f"out={a}"]) == 0
    out = capsys.readouterr().out
    assert "report" in out and "slope" in out
    assert (a / "report.md").is_file() and (a / "compounding.png").stat().st_size > 1000
    rep = json.loads((a / "report.json").read_text())
    assert rep["experiment"] == "compounding" and rep["horizons"] == [3, 6, 12]
    assert rep["expert_cost"] == [0.0, 0.0, 0.0]
    for name in ("bc", "dagger"):
        m = rep["methods"][name]
        assert len(m["excess_cost"]) == 3
        assert all(c["low"] <= c["mean"] <= c["high"] for c in m["excess_cost"])
        assert all(0.0 <= e <= 1.0 for e in m["eps_on_expert_states"])
    assert "slope" in (a / "report.md").read_text()
    # Same seed, same numbers.
    assert main(["experiment", "compounding", *TINY, f"out={b}"]) == 0
    rep_b = json.loads((b / "report.json").read_text())
    assert rep_b["methods"] == rep["methods"]
