"""``lerobot_embodied.durable``: atomic writes, the episode log, the folder swap and the pause hook."""

import json
import subprocess
import sys

import pytest

from lerobot_embodied import durable
from lerobot_embodied.durable import EpisodeLog, atomic_write, atomic_write_json, read_log, swap_in


def test_a_failed_write_leaves_the_previous_file_and_no_temporary(tmp_path):
    path = tmp_path / "a.json"
    atomic_write_json(path, {"v": 1})

    def torn(p):
        p.write_text('{"v": 2, "half')
        raise KeyboardInterrupt  # a crash mid-write

    with pytest.raises(KeyboardInterrupt):
        atomic_write(path, torn)
    assert json.loads(path.read_text()) == {"v": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_json_is_strict(tmp_path):
    path = atomic_write_json(tmp_path / "x" / "r.json", {"a": float("nan"), "b": [float("-inf"), 2.0]})
    assert json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(c)) == {
        "a": None,
        "b": [None, 2.0],
    }


def test_the_episode_log_drops_a_torn_line_and_appends_on_a_fresh_one(tmp_path):
    log = EpisodeLog(tmp_path, "run_config.json")
    with log.appender() as append:
        append({"seed": 0})
        append({"seed": 1})
    with open(log.path, "a") as f:
        f.write('{"seed": 2, "succ')  # killed mid-append
    assert read_log(log.path) == [{"seed": 0}, {"seed": 1}]
    assert log.repair() == [{"seed": 0}, {"seed": 1}]
    with log.appender() as append:
        append({"seed": 2})
    assert log.read() == [{"seed": 0}, {"seed": 1}, {"seed": 2}]
    assert log.path.read_text().count("\n") == 3


def test_the_identity_is_claimed_once_and_a_different_run_refused(tmp_path):
    log = EpisodeLog(tmp_path, "run_config.json")
    assert log.check_identity(lambda old: ValueError("never called")) is None
    log.claim({"seed": 0})
    log.claim({"seed": 1})  # the first claim stays
    assert log.recorded_identity() == {"seed": 0}
    with pytest.raises(ValueError, match="another run: seed 0"):
        log.check_identity(
            lambda old: ValueError(f"another run: seed {old['seed']}") if old["seed"] != 1 else None
        )
    assert log.check_identity(lambda old: None) == {"seed": 0}


@pytest.mark.parametrize("exchange", [True, False])
def test_swap_in_replaces_the_folder_whole(tmp_path, monkeypatch, exchange):
    if not exchange:  # a filesystem without renameat2(RENAME_EXCHANGE): two renames
        monkeypatch.setattr(durable.swap, "exchange_dirs", lambda a, b: False)
    target, ready, old = tmp_path / "data", tmp_path / ".data.ready", tmp_path / ".data.old"
    target.mkdir()
    (target / "v1").write_text("old")
    ready.mkdir()
    (ready / "v2").write_text("new")
    seen = []
    swap_in(ready, target, old=old, on_swapped=lambda: seen.append(sorted(p.name for p in target.iterdir())))
    assert seen == [["v2"]] and [p.name for p in tmp_path.iterdir()] == ["data"]
    fresh = tmp_path / ".new.ready"
    fresh.mkdir()
    swap_in(fresh, tmp_path / "new", old=tmp_path / ".new.old")  # no target yet: a rename
    assert (tmp_path / "new").is_dir() and not fresh.exists()


def test_pause_point_stops_at_the_nth_visit(tmp_path):
    code = ("from lerobot_embodied.durable import pause_point\n"
            "for i in range(3):\n    print(f'at {i}', flush=True)\n    pause_point('step')\nprint('done')")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], input="\n", capture_output=True, text=True, timeout=60,
                          env={"LEROBOT_DAGGER_PAUSE": "step@2", "PATH": ""})  # fmt: skip
    assert proc.stdout.split("\n")[:5] == ["at 0", "at 1", "paused:step", "at 2", "done"]
