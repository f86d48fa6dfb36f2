"""bench/dagger_probe_mlp.py (the FetchPush expert probe) runs in every mode and counts labels as documented."""

import re

import lerobot_env_embodied  # noqa: F401
import pytest


def _labels(out: str) -> list[int]:
    return [int(m) for m in re.findall(r"labels (\d+) success", out)]


def test_probe_modes_count_labels(load_bench, capsys):
    probe = load_bench("dagger_probe_mlp")
    tiny = ["--rounds", "1", "--episodes-per-round", "1", "--steps", "5", "--eval-episodes", "1"]
    labels = {}
    for mode in ("bc", "dagger", "hg"):
        assert probe.main([*tiny, "--mode", mode]) == 0
        labels[mode] = _labels(capsys.readouterr().out)
    # Round 0 is one 50-step expert episode for every mode; BC and DAgger then label every step of one more episode.
    assert labels["bc"] == [50, 100] and labels["dagger"] == [50, 100]
    # HG-DAgger labels only the takeover steps of round 1: between 0 and 50 more.
    assert labels["hg"][0] == 50 and 50 <= labels["hg"][1] <= 100


def test_probe_refuses_other_tasks(load_bench):
    with pytest.raises(SystemExit, match="FetchPush-v4"):
        load_bench("dagger_probe_mlp").main(["--task", "FetchReach-v4"])
