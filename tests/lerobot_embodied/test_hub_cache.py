"""The Hub-style local cache: layout the Hub client accepts offline, revisions, id validation, crash safety."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import save_file

from lerobot_embodied import hub

PUSH_SCRIPT = """
import sys
from pathlib import Path
from lerobot_embodied import hub
src = Path(sys.argv[1])
files = {p.name: p for p in src.iterdir()}
print(hub.push_folder(files, sys.argv[2], message=sys.argv[3]), flush=True)
"""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hub"))
    return tmp_path / "hub"


def _make_files(folder: Path, value: float) -> dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    save_file({"w": torch.full((4,), value)}, str(folder / "model.safetensors"))
    (folder / "config.json").write_text(json.dumps({"value": value}))
    return {p.name: p for p in folder.iterdir()}


def _snapshot_download(repo_id, revision=None):
    from huggingface_hub import snapshot_download

    return Path(
        snapshot_download(repo_id, revision=revision, cache_dir=hub.hub_cache(), local_files_only=True)
    )


def test_layout_is_what_the_hub_client_resolves_offline(cache, tmp_path):
    c1 = hub.push_folder(_make_files(tmp_path / "a", 1.0), "org/model", message="first")
    folder = cache / "models--org--model"
    ref = (folder / "refs" / "main").read_bytes()
    assert ref == c1.encode() and len(c1) == 40  # exactly the commit, no newline
    snap = _snapshot_download("org/model")
    assert snap.name == c1
    assert json.loads((snap / "config.json").read_text()) == {"value": 1.0}
    # Content-addressed blobs: the file name is the sha256 of the content.
    for blob in (folder / "blobs").iterdir():
        assert hub._sha256(blob) == blob.name

    from huggingface_hub import hf_hub_download

    path = hf_hub_download("org/model", "config.json", cache_dir=hub.hub_cache(), local_files_only=True)
    assert json.loads(Path(path).read_text()) == {"value": 1.0}


def test_second_push_is_a_new_revision_and_the_first_stays_reachable(cache, tmp_path):
    c1 = hub.push_folder(_make_files(tmp_path / "a", 1.0), "org/model", message="first")
    c2 = hub.push_folder(_make_files(tmp_path / "b", 2.0), "org/model", message="second")
    assert c1 != c2
    revs = hub.revisions("org/model")
    assert [r.commit for r in revs] == [c1, c2] and revs[1].parent == c1
    assert json.loads((_snapshot_download("org/model") / "config.json").read_text())["value"] == 2.0
    assert (
        json.loads((_snapshot_download("org/model", revision=c1) / "config.json").read_text())["value"] == 1.0
    )
    assert hub.resolve_revision("org/model", c1[:8]).name == c1
    with pytest.raises(hub.HubError, match="Unknown revision"):
        hub.resolve_revision("org/model", "deadbeef")


def test_identical_content_shares_blobs(cache, tmp_path):
    files = _make_files(tmp_path / "a", 1.0)
    hub.push_folder(files, "org/model")
    hub.push_folder(files, "org/model")
    assert len(list((cache / "models--org--model" / "blobs").iterdir())) == 2
    assert len(hub.revisions("org/model")) == 2


@pytest.mark.parametrize(
    "bad",
    [
        "../evil",
        "org/../../etc",
        "/abs/path",
        "org/name/extra",
        "org--x/name",
        "org/na..me",
        "org/",
        "noslash",
        "org/.hidden",
        "org/name.git",
        "o rg/name",
        "org/" + "x" * 97,
    ],
)
def test_repo_ids_that_could_escape_or_break_the_cache_are_refused(cache, bad):
    with pytest.raises(hub.HubError, match="Invalid repo id"):
        hub.repo_folder(bad)
    assert not cache.exists() or not any(cache.iterdir())


def test_only_safetensors_and_json_are_pushed(tmp_path):
    folder = tmp_path / "p"
    _make_files(folder, 1.0)
    (folder / "optimizer.pkl").write_bytes(b"\x80\x04N.")
    with pytest.raises(hub.HubError, match="never pickles"):
        hub._collect(folder, hub.MODEL_SUFFIXES)


def test_remove_a_revision_moves_main_back_and_drops_unused_blobs(cache, tmp_path):
    c1 = hub.push_folder(_make_files(tmp_path / "a", 1.0), "org/model")
    c2 = hub.push_folder(_make_files(tmp_path / "b", 2.0), "org/model")
    hub.remove("org/model", revision=c2)
    assert hub.resolve_revision("org/model").name == c1
    assert len(list((cache / "models--org--model" / "blobs").iterdir())) == 2
    hub.remove("org/model")
    assert hub.list_repos() == []


def _push_proc(src: Path, repo_id: str, message: str, pause: str | None = None) -> subprocess.Popen:
    env = {**os.environ}
    if pause:
        env["LEROBOT_EMBODIED_HUB_PAUSE"] = pause
    return subprocess.Popen(
        [sys.executable, "-c", PUSH_SCRIPT, str(src), repo_id, message],
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.parametrize("stage", ["blobs", "snapshot"])
def test_a_push_killed_midway_leaves_the_previous_revision_loadable(cache, tmp_path, stage):
    c1 = hub.push_folder(_make_files(tmp_path / "a", 1.0), "org/model", message="good")
    _make_files(tmp_path / "b", 2.0)
    proc = _push_proc(tmp_path / "b", "org/model", "killed", pause=stage)
    folder = cache / "models--org--model"
    # Wait until the push announces the pause point (its new blobs, or its snapshot, are written), then kill it.
    assert proc.stdout.readline().strip() == f"paused:{stage}"
    assert len(list((folder / "blobs").iterdir())) == 4
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (folder / "refs" / "main").read_text() == c1
    assert [r.commit for r in hub.revisions("org/model")] == [c1]
    assert json.loads((_snapshot_download("org/model") / "config.json").read_text())["value"] == 1.0
    # The next push works normally.
    c3 = hub.push_folder(_make_files(tmp_path / "c", 3.0), "org/model", message="after")
    assert hub.resolve_revision("org/model").name == c3


def test_two_concurrent_pushes_both_land_as_separate_revisions(cache, tmp_path):
    _make_files(tmp_path / "a", 1.0)
    _make_files(tmp_path / "b", 2.0)
    procs = [_push_proc(tmp_path / n, "org/model", n, pause="blobs") for n in ("a", "b")]
    # Both pushes are mid-way (blobs written, no snapshot or ref yet) before either is let go.
    for p in procs:
        assert p.stdout.readline().strip() == "paused:blobs"
    commits = []
    for p in procs:
        out, err = p.communicate(input="\n", timeout=120)
        assert p.returncode == 0, err
        commits.append(out.strip())
    revs = {r.commit: r for r in hub.revisions("org/model")}
    assert set(commits) == set(revs)
    assert hub.resolve_revision("org/model").name in commits
    values = {
        json.loads((_snapshot_download("org/model", c) / "config.json").read_text())["value"] for c in commits
    }
    assert values == {1.0, 2.0}


def test_rm_of_a_revision_spares_a_push_in_flight(cache, tmp_path, capsys):
    """Issue 35: `hub rm ID --revision R` takes gc's live-writer check. A push paused with its new blobs written
    (no record or ref yet) keeps them through the rm, and then lands as a loadable revision; removing the whole
    repo meanwhile is refused."""
    from lerobot_embodied.cli import main

    c1 = hub.push_folder(_make_files(tmp_path / "a", 1.0), "org/model", message="one")
    c2 = hub.push_folder(_make_files(tmp_path / "b", 2.0), "org/model", message="two")
    _make_files(tmp_path / "c", 3.0)
    proc = _push_proc(tmp_path / "c", "org/model", "in flight", pause="blobs")
    try:
        assert proc.stdout.readline().strip() == "paused:blobs"
        assert main(["hub", "rm", "org/model", "--revision", c1]) == 0
        assert "a push of org/model is in flight" in capsys.readouterr().out
        assert main(["hub", "rm", "org/model"]) == 2
        assert "in flight" in capsys.readouterr().err
        out, err = proc.communicate(input="\n", timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    c3 = out.strip()
    assert [r.commit for r in hub.revisions("org/model")] == [c2, c3]
    assert hub.verify_revision("org/model", c3) == []
    assert json.loads((_snapshot_download("org/model", c3) / "config.json").read_text())["value"] == 3.0
    assert hub.resolve_revision("org/model").name == c3


def test_cli_pull_ls_rm(cache, tmp_path, capsys):
    from lerobot_embodied.cli import main

    c1 = hub.push_folder(_make_files(tmp_path / "a", 1.0), "org/model", message="one")
    c2 = hub.push_folder(_make_files(tmp_path / "b", 2.0), "org/model", message="two")
    assert main(["pull", "org/model", "--revision", c1[:8], "--to", str(tmp_path / "copy")]) == 0
    assert json.loads((tmp_path / "copy" / "config.json").read_text())["value"] == 1.0
    assert not (tmp_path / "copy" / "config.json").is_symlink()
    capsys.readouterr()
    assert main(["hub", "ls", "org/model"]) == 0
    out = capsys.readouterr().out
    assert c1 in out and c2 in out and "main" in out.splitlines()[1]
    assert main(["hub", "ls"]) == 0
    assert "org/model" in capsys.readouterr().out
    assert main(["pull", "org/other"]) == 2
    assert "not in the local cache" in capsys.readouterr().err
    assert main(["hub", "rm", "org/model"]) == 0
    assert hub.list_repos() == []


def test_tokenizer_push_and_load_by_id(cache, tmp_path, capsys):
    import numpy as np
    from lerobot_policy_tok_vla.tokenizers import load_tokenizer, make_tokenizer

    from lerobot_embodied.cli import main
    from lerobot_embodied.commands.hub import pull

    chunks = np.random.default_rng(0).uniform(-1, 1, size=(32, 8, 4)).astype(np.float32)  # (B, H, A)
    tok = make_tokenizer("uniform", n_bins=256).fit(chunks)
    tok.save_pretrained(tmp_path / "tok")
    assert main(["push", str(tmp_path / "tok"), "org/tok_uniform", "-m", "v1"]) == 0
    assert "Pushed org/tok_uniform" in capsys.readouterr().out
    loaded = load_tokenizer(pull("org/tok_uniform"))
    np.testing.assert_array_equal(loaded.encode(chunks), tok.encode(chunks))
    assert "action-tokenizer" in (pull("org/tok_uniform") / "README.md").read_text()
