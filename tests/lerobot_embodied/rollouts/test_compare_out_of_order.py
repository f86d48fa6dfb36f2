"""``lerobot compare backend=ray``: results that arrive out of order give the serial run's sequential decision.

The LeRobot side is faked as in ``tests/eval/test_compare_protocol.py`` (outcomes a fixed function of seed and
arm); the Ray stream is replaced by the same episodes in a shuffled completion order, so the test is about the
driver: it decides on the completed prefix of the blocks, whatever order the workers finish in.
"""

import json

import numpy as np
import pytest
from lerobot_embodied_eval.sequential import SequentialDesign
from rollout_helpers import SEQUENTIAL_COMPARE_ARGS

from lerobot_embodied import compare
from lerobot_embodied.compare import parse_args, replay_sequential, run_compare, schedule
from lerobot_embodied.durable import read_log
from lerobot_embodied.rollouts.backends import BackendOptions

RATES = {"a": 0.9, "b": 0.3}


class FakeEnv:
    def close(self):
        pass


def fake_episode(env, bundle, seed):
    arm = "a" if bundle["arm"].endswith("A") else "b"
    u = np.random.default_rng([seed, ord(arm)]).random()
    return {"success": bool(u < RATES[arm]), "return": float(u), "length": 50}


@pytest.fixture
def fake_lerobot(monkeypatch):
    monkeypatch.setattr(compare, "_make_env", lambda args: (None, FakeEnv()))
    monkeypatch.setattr(compare, "_load_policy", lambda spec, env_cfg, device: {"arm": spec})
    monkeypatch.setattr(compare, "run_episode", fake_episode)
    closed = []

    def shuffled_stream(args, backend, done_keys):
        """The schedule's episodes, finishing in a shuffled order (windows of 7: a worker pool's reordering)."""
        todo = [
            (o, b, s, a)
            for o, (b, s, a) in enumerate(schedule(args.trials, args.seed))
            if (b, a) not in done_keys
        ]
        rng = np.random.default_rng(5)
        arrived = []
        for i in range(0, len(todo), 7):
            window = todo[i : i + 7]
            arrived += [window[j] for j in rng.permutation(len(window))]
        assert arrived != todo  # out of order indeed
        gen = ((o, b, s, a, fake_episode(None, {"arm": args.policy_a if a == "a" else args.policy_b}, s))
               for o, b, s, a in arrived)  # fmt: skip
        return gen, lambda: closed.append(True)

    monkeypatch.setattr(compare, "_ray_stream", shuffled_stream)
    return closed


BASE = SEQUENTIAL_COMPARE_ARGS


def test_sequential_stop_on_out_of_order_results_matches_the_serial_run(fake_lerobot, tmp_path):
    serial_args = parse_args([*BASE, f"out={tmp_path / 'serial'}"])
    ray_args = parse_args([*BASE, f"out={tmp_path / 'ray'}"])
    an_s, test_s, _ = run_compare(serial_args, log=lambda *_: None)
    an_r, test_r, _ = run_compare(ray_args, backend=BackendOptions("ray", 2), log=lambda *_: None)
    assert test_s.stopped and test_s.n_pairs < 60  # the design stops early on these rates
    assert (
        test_r.to_dict() == test_s.to_dict()
    )  # same pairs fed in the same order: the same decision and path
    assert an_r.comparisons == an_s.comparisons
    assert fake_lerobot == [True]  # the workers were stopped
    serial = {(r["block"], r["arm"]): r for r in read_log(tmp_path / "serial" / "episodes.jsonl")}
    ray = {(r["block"], r["arm"]): r for r in read_log(tmp_path / "ray" / "episodes.jsonl")}
    assert all(ray[k] == serial[k] for k in serial.keys() & ray.keys())
    # Blocks past the stop that finished out of order are kept in the file but not analysed.
    rep_s = json.loads((tmp_path / "serial" / "report.json").read_text())
    rep_r = json.loads((tmp_path / "ray" / "report.json").read_text())
    assert rep_r["comparisons"] == rep_s["comparisons"] and rep_r["sequential"] == rep_s["sequential"]


def test_replay_stops_at_the_first_missing_block():
    """A crash of an out-of-order run can leave a gap: the resumed test sees only the blocks before it."""
    records = []
    for block in (0, 1, 3):
        for arm in ("a", "b"):
            records.append({"block": block, "arm": arm, "success": arm == "a", "seed": block})
    test = replay_sequential(SequentialDesign.create(20, alpha=0.05, power=0.8), records, trials=10)
    assert test.n_pairs == 2
