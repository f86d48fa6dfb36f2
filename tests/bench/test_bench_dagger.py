"""bench/dagger.py: the target verdict of the one-seed DAgger-vs-BC measurement."""

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "bench_dagger", Path(__file__).resolve().parents[2] / "bench" / "dagger.py"
)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)


def _row(labels, rate, low):
    return {
        "expert_labels_total": labels,
        "success_rate": rate,
        "ci_low": low,
        "ci_high": min(1.0, 2 * rate - low),
    }


def test_target_verdict_needs_90_percent_lower_bound_80_and_a_third_of_bc_labels():
    dagger = [_row(250, 0.86, 0.74), _row(500, 0.98, 0.90), _row(750, 1.0, 0.93)]
    # BC meets >= 0.9 with LB >= 0.8 at 250 labels: half of DAgger's 500, so the target is not met.
    bc = [_row(250, 0.92, 0.81), _row(500, 0.94, 0.84), _row(750, 0.94, 0.84)]
    verdict = bench.target_verdict(dagger, bc)
    assert "not met" in verdict and "0.5x" in verdict
    # BC meeting it only at 1500 labels (3x) meets the target.
    assert bench.target_verdict(dagger, [_row(500, 0.5, 0.4), _row(1500, 0.92, 0.81)]).endswith(
        "target is met."
    )
    # BC at 0.9 with a lower bound under 0.8 has not met the criterion.
    assert "Target met" in bench.target_verdict(dagger, [_row(1500, 0.9, 0.7)])
    # BC never meeting it within less than 3x DAgger's labels: not shown.
    assert "not shown" in bench.target_verdict(dagger, [_row(750, 0.5, 0.4)])
    # DAgger at 0.9 with a lower bound under 0.8 is not the target.
    assert "not met" in bench.target_verdict([_row(100, 0.9, 0.6)], bc)


def test_overlapping_or_oversized_seed_ranges_are_refused_before_anything_runs(tmp_path):
    import pytest

    out = tmp_path / "out"
    with pytest.raises(SystemExit, match="round 10 would collect on the evaluation seeds"):
        bench.main(["--rounds", "10", "--out", str(out)])
    with pytest.raises(SystemExit, match="do not fit the 'demos' seed range"):
        bench.main(
            ["--demo-episodes", "600", "--rounds", "1", "--episodes-per-round", "500", "--out", str(out)]
        )
    with pytest.raises(SystemExit, match="training seed 300 has no env-seed block"):
        bench.main(["--seeds", "300", "--out", str(out)])
    with pytest.raises(SystemExit, match="multi-seed study"):
        bench.main(["--seeds", "0", "1", "--out", str(out)])
    assert not out.exists()


def test_task_picks_fetch_or_metaworld_env_with_its_expert(tmp_path):
    from lerobot_env_embodied import EmbodiedMetaworldEnv, FetchEnv

    args = bench.parser(bench.__doc__).parse_args(["--task", "stick-push-v3", "--learner", "mlp"])
    cfg = bench._config(args, tmp_path / "run", rounds=1, demo_episodes=2, steps=10)
    assert isinstance(cfg.env, EmbodiedMetaworldEnv) and cfg.env.task == "stick-push-v3"
    assert cfg.env.obs_type == "state" and (cfg.rounds, cfg.demo_episodes) == (1, 2)
    fetch = bench._env(bench.parser(bench.__doc__).parse_args(["--expert", "recovering"]))
    assert isinstance(fetch, FetchEnv) and (fetch.task, fetch.expert) == ("FetchPush-v4", "recovering")
    with pytest.raises(SystemExit, match=r"--expert recovering: Meta-World.*--expert scripted"):
        bench._env(bench.parser(bench.__doc__).parse_args(["--task", "push-v3", "--expert", "recovering"]))
