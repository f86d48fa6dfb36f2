"""lerobot_embodied.seeds: disjoint named ranges, the one-line refusal naming both, and their use by DAgger and the
demo (issue 33: training seeds shared demos and evaluation seeds; the demo's reload overlapped DAgger's round 1)."""

import pytest

from lerobot_embodied import seeds
from lerobot_embodied.dagger.config import DaggerRunError


def test_layout_is_disjoint_and_seed_zero_keeps_the_suites_old_seeds():
    named = {r.name: range(r.offset, r.offset + r.size) for r in seeds.LAYOUT}
    seeds.check_disjoint(named)
    assert seeds.DEMOS.seeds(0, 3) == range(0, 3)
    assert seeds.collection(2).first(0) == 200_000
    assert seeds.EVALUATION.first(0) == 1_000_000 and seeds.COMPARISON.first(0) == 1000
    assert seeds.EVALUATION.first(3) == 31_000_000  # training seed 3's own block


def test_overlap_is_refused_with_one_line_naming_both():
    with pytest.raises(seeds.SeedRangeError) as e:
        seeds.check_disjoint({"a": range(0, 10), "b": range(20, 30), "c": range(25, 40)})
    msg = str(e.value)
    assert "\n" not in msg and "b [20, 30)" in msg and "c [25, 40)" in msg and "share 5 seeds" in msg
    seeds.check_disjoint({"a": range(0, 10), "b": range(10, 20), "empty": range(5, 5)})  # touching is fine
    with pytest.raises(seeds.SeedRangeError, match="has no env-seed block"):
        seeds.EVALUATION.first(200)
    with pytest.raises(seeds.SeedRangeError, match="do not fit the 'demos' seed range"):
        seeds.DEMOS.seeds(0, 1001)


def _cfg(**kw):
    from dagger_helpers import tiny_run

    return tiny_run("/tmp/unused_dagger_out", **kw)


def test_dagger_runs_of_two_training_seeds_share_no_env_seed():
    a, b = _cfg(seed=0), _cfg(seed=1)
    used = {}
    for cfg in (a, b):
        for name, r in cfg.seed_ranges().items():
            used[name] = r
    seeds.check_disjoint(used)
    assert a.episode_seeds(0) == [0, 1] and b.episode_seeds(0) == [10_000_000, 10_000_001]
    assert b.episode_seeds(2) == [10_200_000, 10_200_001] and b.first_eval_seed == 11_000_000


def test_dagger_refuses_an_eval_seed_on_its_own_collection_seeds_and_too_many_rounds():
    with pytest.raises(
        DaggerRunError, match=r"seed ranges overlap: dagger round 1 \(training seed 0\) \[100000, 100002\)"
    ):
        _cfg(eval_seed=100_001)
    with pytest.raises(DaggerRunError, match="round 10 would collect on the evaluation seeds"):
        _cfg(rounds=10, beta="constant:0.5")
    with pytest.raises(DaggerRunError, match="training seed 200 has no env-seed block"):
        _cfg(seed=200)


def test_demo_steps_use_disjoint_ranges_and_the_reload_left_dagger_round_1():
    from lerobot_embodied.demo import DemoConfig

    cfg = DemoConfig()
    ranges = cfg.seed_ranges()
    seeds.check_disjoint(ranges)  # does not raise
    reload = ranges["reload evaluation"]
    assert (
        reload.start == cfg.reload_seed == 1_100_000
    )  # was 100000 + seed: DAgger's round-1 collection seeds
    assert not set(reload) & set(ranges["dagger round 1 (training seed 0)"])
    assert cfg.compare_seed == 1000 and cfg.demo_seed == 0  # seed 0's compare and demos as before
    assert DemoConfig(seed=2).compare_seed == 20_001_000
