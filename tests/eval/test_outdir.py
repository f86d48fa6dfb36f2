"""The output-folder rule (issue 35): a command writes into a missing or empty folder, or one carrying the suite's
marker for the same command; anything else is refused and left as it was."""

import json

import pytest
from lerobot_embodied_eval import outdir


def test_missing_empty_and_own_folders_are_writable(tmp_path):
    assert outdir.why_not_writable(tmp_path / "new", "stats report") is None
    (tmp_path / "empty").mkdir()
    assert outdir.why_not_writable(tmp_path / "empty", "stats report") is None
    run = outdir.claim(tmp_path / "a" / "run", "stats report")
    (run / "report.md").write_text("ours")
    assert outdir.why_not_writable(run, "stats report") is None
    assert json.loads((run / outdir.RUN_MARKER).read_text()) == {"command": "stats report"}


def test_user_files_another_command_a_file_and_a_symlink_are_refused(tmp_path):
    user = tmp_path / "u"
    user.mkdir()
    (user / "report.md").write_text("mine")
    other = outdir.claim(tmp_path / "c", "compare")
    (tmp_path / "f").write_text("x")
    (tmp_path / "link").symlink_to(other)
    cases = [
        (user, "files the suite did not write (report.md; no .lerobot_embodied_run.json marker)"),
        (other, "the output of `lerobot compare`, not of `lerobot stats report`"),
        (tmp_path / "f", "is a file"),
        (tmp_path / "link", "is a symlink"),
    ]
    for path, reason in cases:
        with pytest.raises(ValueError, match="refusing to write into") as err:
            outdir.check_writable(path, "stats report", hint="--out NEW_DIR")
        assert reason in str(err.value) and "--out NEW_DIR" in str(err.value) and "\n" not in str(err.value)
    assert (user / "report.md").read_text() == "mine" and sorted(p.name for p in user.iterdir()) == [
        "report.md"
    ]
    (user / outdir.RUN_MARKER).write_text("{torn")  # an unreadable marker claims nothing
    assert outdir.why_not_writable(user, "stats report") is not None
