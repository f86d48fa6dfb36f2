"""Each ``lerobot experiment`` at its default settings (slow tier: minutes each on one thread).

The checks are on the fields each claim rests on, with their intervals, not on a single lucky number: the report
files exist and agree with each other, the quantities are finite and inside their intervals, and where the claim is
a comparison the intervals are compared (e.g. MSE's collision rate above rh_diffusion's with disjoint Wilson
intervals). The measured numbers are in docs/notes/bench-findings.md ("Experiments").
"""

import json
import math

import pytest

from lerobot_embodied.cli import main

# At its defaults an experiment takes 1.5-4 CPU-minutes; on a shared, busy machine the wall time can be 3-4x that.
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1800)]


def _run(name: str, tmp_path, capsys) -> dict:
    out = tmp_path / name
    assert main(["experiment", name, f"out={out}"]) == 0
    printed = capsys.readouterr().out
    assert f"{name}: report" in printed
    rep = json.loads((out / "report.json").read_text())
    assert rep["experiment"] == name
    assert (out / "report.md").read_text().startswith("# Experiment")
    assert (out / f"{name}.png").stat().st_size > 5000
    return rep


def _inside(ci: dict) -> bool:
    return ci["low"] - 1e-12 <= ci["rate"] <= ci["high"] + 1e-12


def test_compounding_defaults(tmp_path, capsys):
    rep = _run("compounding", tmp_path, capsys)
    bc, dg = rep["methods"]["bc"], rep["methods"]["dagger"]
    assert rep["horizons"] == [5, 10, 20, 40, 80] and rep["expert_cost"] == [0.0] * 5
    for m in (bc, dg):
        assert math.isfinite(m["slope"]) and m["slope_ci95"] is not None
        assert m["slope_ci95"][0] <= m["slope"] <= m["slope_ci95"][1]
        assert m["bootstrap_valid"] == rep["config"]["bootstrap"]
    # The claim: BC's cost grows faster with T than DAgger's (disjoint slope intervals), and BC pays more at the
    # longest horizon (disjoint intervals of the mean excess cost).
    assert bc["slope_ci95"][0] > dg["slope_ci95"][1], (bc, dg)
    assert bc["excess_cost"][-1]["low"] > dg["excess_cost"][-1]["high"]
    # Both learners err at a similar rate on the expert's states: the gap is covariate shift, not a worse fit.
    for e_bc, e_dg in zip(bc["eps_on_expert_states"], dg["eps_on_expert_states"], strict=True):
        assert 0 < e_bc < 0.05 and 0 < e_dg < 0.05


def test_multimodality_defaults(tmp_path, capsys):
    rep = _run("multimodality", tmp_path, capsys)
    rh, mse = rep["arms"]["rh_diffusion"], rep["arms"]["mse"]
    for arm in (rh, mse):
        assert _inside(arm["success"]) and _inside(arm["collision"])
        assert arm["left"] + arm["right"] <= arm["episodes"]
    # The claim: the MSE policy collides more often than rh_diffusion, intervals disjoint, and rh_diffusion uses
    # both detours.
    assert mse["collision"]["low"] > rh["collision"]["high"], rep["arms"]
    assert rh["left"] > 0 and rh["right"] > 0 and _inside(rh["left_share"])
    assert rep["fisher_collision_mse_greater"]["pvalue"] < 0.01
    assert 0.5 < rep["parameters"]["mse"] / rep["parameters"]["rh_diffusion"] < 2.0  # similar size


def test_ensembling_defaults(tmp_path, capsys):
    rep = _run("ensembling", tmp_path, capsys)
    settings = rep["settings"]
    assert [s["m"] for s in settings] == list(rep["config"]["decays"])
    for s in [*settings, rep["receding_horizon"]]:
        assert s["pushed"] > 0 and 0 <= s["censored"] <= s["pushed"]
        for key in ("lag_steps", "smoothness_before_push", "smoothness_episode"):
            ci = s[key]
            assert ci is not None and math.isfinite(ci["mean"]) and ci["low"] <= ci["mean"] <= ci["high"]
    # The claim, as a trade-off between the two ends of the sweep (intervals, not a threshold): the smallest m
    # averages old plans, so it is smoother before the push than the largest m and at least as slow after it.
    lo_m, hi_m = settings[0], settings[-1]
    assert lo_m["smoothness_before_push"]["high"] < hi_m["smoothness_before_push"]["low"], (lo_m, hi_m)
    assert lo_m["lag_steps"]["mean"] >= hi_m["lag_steps"]["mean"], (lo_m, hi_m)


def test_randomization_defaults(tmp_path, capsys):
    rep = _run("randomization", tmp_path, capsys)
    frictions = list(rep["config"]["eval_frictions"])
    for name in ("nominal", "randomized"):
        a = rep["arms"][name]
        assert [p["friction"] for p in a["sweep"]] == frictions
        rates = [p["success"]["rate"] for p in a["sweep"]]
        assert all(_inside(p["success"]) for p in a["sweep"])
        assert a["peak"]["rate"] == max(rates) and a["worst"]["rate"] == min(rates)
        assert a["mean_success"] == pytest.approx(sum(rates) / len(rates))
    assert rep["arms"]["randomized"]["train_friction"] == list(rep["config"]["train_friction"])
    assert rep["arms"]["nominal"]["train_friction"] is None
    # Beyond self-consistency: friction reaches the dynamics and the training data. The closed-loop expert solves
    # every coefficient on the same seeds (the sweep is solvable, docs/notes/bench-findings.md: 20/20 each), the
    # nominal policy's mean episode length changes with friction (an ignored coefficient would give one length on
    # the same seeds), and the two arms, trained on differently randomized demos, differ somewhere on the sweep.
    n = rep["config"]["eval_episodes"]
    assert all(p["success"]["k"] >= n - 1 for p in rep["expert"]), rep["expert"]
    assert len({round(p["mean_steps"], 6) for p in rep["arms"]["nominal"]["sweep"]}) > 1
    assert [p["mean_steps"] for p in rep["arms"]["nominal"]["sweep"]] != [
        p["mean_steps"] for p in rep["arms"]["randomized"]["sweep"]
    ]
