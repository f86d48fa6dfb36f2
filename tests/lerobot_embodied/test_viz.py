"""lerobot_embodied.viz directly: image layouts, entity names, task logging and the stream's refusal (issue 17 item
6). The dataset viewer and the rollout overlays are read back from real ``.rrd`` files in
``tests/test_e2e_fetch.py::test_view_dataset_episode_in_rerun`` and ``test_viz_plans.py``."""

from __future__ import annotations

import numpy as np
import pytest
from rerun_readback import rrd_rows

from lerobot_embodied.args import CliError
from lerobot_embodied.viz import _names, _stream, log_image, log_task, log_vector, set_frame


def test_names_fall_back_to_indices_when_they_do_not_fit():
    assert _names(2, ["x", "y"]) == ["x", "y"]
    assert _names(3, ["x", "y"]) == ["0", "1", "2"] and _names(2, None) == ["0", "1"]


def test_a_stream_needs_a_file_or_a_viewer():
    with pytest.raises(CliError, match=r"save=PATH.rrd .* spawn=true"):
        _stream("t", None, False)


def test_logged_frames_read_back_per_entity(tmp_path):
    rrd = tmp_path / "x.rrd"
    rec = _stream("t", rrd, False)
    task = None
    for frame in range(3):
        set_frame(rec, frame, fps=25)
        log_image(rec, "cam_chw", np.full((3, 4, 5), 0.5, dtype=np.float32))  # (C, Hi, Wi) float in [0, 1]
        log_image(rec, "cam_hwc", np.zeros((4, 5, 3), dtype=np.uint8))  # (Hi, Wi, C) uint8
        log_vector(rec, "state", [1.0, 2.0], ["x", "y"])
        task = log_task(rec, "push" if frame < 2 else "reach", task)
    rec.flush()
    rec.disconnect()
    rows = rrd_rows(rrd)
    assert rows["/cam_chw"] == rows["/cam_hwc"] == 3
    assert rows["/state/x"] == rows["/state/y"] == 3
    assert rows["/task"] == 1 and rows["/task_log"] == 2  # the document once; the log at every change
