"""``lerobot eval backend=serial|ray``: seeded, independent episodes give the same records on every backend."""

import json
import sys

import pytest
from lerobot_env_embodied import FetchEnv

from lerobot_embodied.args import CliError
from lerobot_embodied.cli import main
from lerobot_embodied.durable import read_log
from lerobot_embodied.rollouts.backends import BackendOptions, split_backend_args
from lerobot_embodied.rollouts.episodes import SerialRollouts
from lerobot_embodied.rollouts.evaluate import eval_tasks


def test_backend_keys_are_taken_out_of_the_tokens():
    rest, opts = split_backend_args(["env=fetch", "backend=ray", "workers=3", "ray_address=auto", "seed=1"])
    assert rest == ["env=fetch", "seed=1"]
    assert opts == BackendOptions(kind="ray", workers=3, address="auto")
    assert split_backend_args(["env=fetch"]) == (["env=fetch"], BackendOptions())


@pytest.mark.parametrize(
    ("tokens", "message"),
    [
        (["backend=spark"], "backend must be serial or ray; got 'spark'"),
        (["backend=ray", "workers=0"], "workers must be a positive integer"),
        (["backend=ray", "workers=two"], "workers='two': Couldn't parse"),
        (["workers=2"], "workers=2 needs backend=ray"),
        (["backend=serial", "ray_address=auto"], "ray_address=auto needs backend=ray"),
    ],
)
def test_bad_backend_keys_say_the_fix(tokens, message):
    with pytest.raises(CliError, match=message):  # BackendError is the front door's CliError
        split_backend_args(tokens)


def test_ray_without_the_extra_is_one_line_naming_it(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError, as without the extra
    code = main(["eval", "backend=ray", "workers=2", f"policy.path={tmp_path}", "env=fetch"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert "backend=ray needs Ray" in err and "lerobot_embodied[ray]" in err


def test_episode_records_do_not_depend_on_the_order(reach_checkpoint):
    """Each episode reseeds LeRobot's RNG from its own seed, so running the manifest backwards changes nothing."""
    tasks = eval_tasks(reach_checkpoint, seed=7, n_episodes=3)
    with SerialRollouts(FetchEnv(task="FetchReach-v4")) as pool:
        forward = dict((t.key, r) for t, r in pool.map(tasks))
        backward = dict((t.key, r) for t, r in pool.map(list(reversed(tasks))))
    assert forward == backward
    assert len({r["actions_sha1"] for r in forward.values()}) == 3  # the digest tells the episodes apart


def test_serial_and_ray_give_the_same_episodes(reach_checkpoint, tmp_path, capsys):
    common = [f"policy.path={reach_checkpoint}", "env=fetch", "env.task=FetchReach-v4", "eval.n_episodes=6",
              "seed=20"]  # fmt: skip
    assert main(["eval", "backend=serial", *common, f"output_dir={tmp_path / 'serial'}"]) == 0
    assert main(["eval", "backend=ray", "workers=2", *common, f"output_dir={tmp_path / 'ray'}"]) == 0
    printed = capsys.readouterr().out
    serial = {r["seed"]: r for r in read_log(tmp_path / "serial" / "episodes.jsonl")}
    ray = {r["seed"]: r for r in read_log(tmp_path / "ray" / "episodes.jsonl")}
    assert sorted(serial) == sorted(ray) == list(range(20, 26))
    for seed in serial:  # episode by episode: outcome, return, length and the executed actions' digest
        assert ray[seed] == serial[seed], seed
    assert len({r["actions_sha1"] for r in serial.values()}) == 6
    summaries = [json.loads((tmp_path / b / "summary.json").read_text()) for b in ("serial", "ray")]
    assert [s["backend"] for s in summaries] == ["serial", "ray"] and summaries[1]["workers"] == 2
    for key in ("n_success", "ci_low", "ci_high", "floor", "beyond_floor"):
        assert summaries[0][key] == summaries[1][key]
    assert printed.count("(95% Wilson); do-nothing floor") == 2


def test_a_rerun_resumes_and_refuses_another_evaluation(reach_checkpoint, tmp_path, capsys):
    out = tmp_path / "eval"
    common = [f"policy.path={reach_checkpoint}", "env=fetch", "env.task=FetchReach-v4", "backend=serial",
              f"output_dir={out}"]  # fmt: skip
    assert main(["eval", *common, "eval.n_episodes=2", "seed=3"]) == 0
    first = read_log(out / "episodes.jsonl")
    with open(out / "episodes.jsonl", "a") as f:
        f.write('{"episode": 2, "se')  # a write torn by a crash
    capsys.readouterr()
    assert main(["eval", *common, "eval.n_episodes=2", "seed=3"]) == 0
    assert "resuming: 2 episodes" in capsys.readouterr().out
    assert read_log(out / "episodes.jsonl") == first
    assert main(["eval", *common, "eval.n_episodes=2", "seed=4"]) == 2
    assert "holds another evaluation (differs in seed)" in capsys.readouterr().err
