"""``lerobot hub ls`` lists both caches and sizes refs/main's revision (issue 18 item 6)."""

from __future__ import annotations

import json

import pytest

from lerobot_embodied import hub
from lerobot_embodied.cli import main


@pytest.fixture
def caches(tmp_path, monkeypatch):
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hub"))
    monkeypatch.setenv("HF_LEROBOT_HOME", str(tmp_path / "lerobot"))
    return tmp_path


def _file(path, text: str):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_ls_lists_pushed_datasets_from_lerobots_cache(caches, capsys):
    info = _file(caches / "ds" / "meta" / "info.json", json.dumps({"codebase_version": "v3.0"}))
    hub.push_folder({"meta/info.json": info}, "org/demos", repo_type="dataset", message="d")
    assert (caches / "lerobot" / "hub" / "datasets--org--demos").is_dir()  # where datasets go
    assert hub.list_repos() == [("dataset", "org/demos")]
    capsys.readouterr()
    assert main(["hub", "ls"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("dataset") and "org/demos" in line


def test_ls_sizes_the_main_revision_not_the_newest(caches, capsys):
    small = _file(caches / "a" / "config.json", json.dumps({"v": 1}))  # 8 bytes
    big = _file(caches / "b" / "config.json", json.dumps({"v": "x" * 5000}))  # ~5 kB
    c1 = hub.push_folder({"config.json": small}, "org/model", message="one")
    c2 = hub.push_folder({"config.json": big}, "org/model", message="two", refs=("dev",))
    revs = hub.revisions("org/model")
    assert [r.commit for r in revs] == [c1, c2] and revs[-1].size > revs[0].size
    assert hub.main_revision("org/model").commit == c1
    capsys.readouterr()
    assert main(["hub", "ls"]) == 0
    out = capsys.readouterr().out
    assert "org/model" in out and out.rstrip().endswith(f"main {hub_cli_human(revs[0].size)}")


def hub_cli_human(n: int) -> str:
    """The size text ``lerobot hub ls`` prints (its own formatter)."""
    from lerobot_embodied.commands.hub import _human

    return _human(n)
