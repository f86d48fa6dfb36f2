"""Rerun's web viewer: ``lerobot view rrd=PATH web=true`` serves a rollout recording, and (slow) headless Chromium
shows it with the camera and the plots.

The recording is a seeded FetchReach-v4 rollout of an untrained tiny rh_diffusion policy (state only), so it holds
the rendered camera, the executed action, the expert's label and the planned chunks.
"""

import urllib.request

import numpy as np
import pytest
from headless_chromium import chromium, screenshot
from lerobot_env_embodied import FetchEnv
from lerobot_policy_rh_diffusion import RhDiffusionConfig
from tiny import TINY_RH_DIFFUSION, save_untrained

from lerobot_embodied.args import CliError
from lerobot_embodied.commands.view import main as view_main
from lerobot_embodied.viz import record_rollout, serve_web


@pytest.fixture(scope="module")
def rollout_rrd(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("web")
    env_cfg = FetchEnv(task="FetchReach-v4")
    ckpt = save_untrained(RhDiffusionConfig(**TINY_RH_DIFFUSION), env_cfg, tmp / "pretrained_model")
    rrd = tmp / "rollout.rrd"
    record_rollout(str(ckpt), env_cfg, seed=3, save=rrd)
    return rrd


def test_serve_web_hosts_the_viewer_for_a_recording(rollout_rrd):
    viewer = serve_web(rollout_rrd, web_port=0, grpc_port=0)
    try:
        page = urllib.request.urlopen(viewer.url, timeout=10).read().decode()
        assert "rerun" in page.lower()  # Rerun's own web-viewer page
        assert "url=rerun%2Bhttp" in viewer.url  # it opens the recording served over gRPC
    finally:
        viewer.stop()
    assert viewer.process.poll() is not None
    with pytest.raises(OSError):  # the rerun binary under the wrapper is gone too
        urllib.request.urlopen(viewer.url, timeout=5)


def test_view_names_what_is_missing(tmp_path):
    with pytest.raises(CliError, match=r"rrd=PATH\.rrd"):
        view_main([])
    with pytest.raises(CliError, match="is not a file"):
        view_main([f"rrd={tmp_path / 'nope.rrd'}", "web=true"])
    with pytest.raises(CliError, match="not both"):
        view_main([f"rrd={tmp_path / 'a.rrd'}", "dataset.repo_id=local/x"])


@pytest.mark.slow
@pytest.mark.skipif(chromium() is None, reason="needs the chromium package (apt-get install chromium)")
def test_headless_chromium_shows_camera_and_plots(rollout_rrd, tmp_path):
    from PIL import Image

    viewer = serve_web(rollout_rrd, web_port=0, grpc_port=0)
    try:
        png = screenshot(viewer.url, tmp_path / "viewer.png", wait=20)
    finally:
        viewer.stop()
    img = np.asarray(Image.open(png).convert("RGB"))  # (800, 1280, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 500, "the page is blank or still loading"
    # The blueprint's layout: the camera top left (the rendered Fetch scene is far from the panel's flat colour)
    # and the executed action's orange line in the plots on the right.
    camera = img[60:340, 20:420].reshape(-1, 3).astype(int)
    assert camera.std(axis=0).mean() > 20, "no camera image in the camera panel"
    right = img[40:680, 430:].reshape(-1, 3).astype(int)
    orange = np.abs(right - np.array([230, 120, 20])).max(axis=1) < 40
    assert orange.sum() > 200, "no executed-action line in the action plots"


@pytest.fixture
def other_server():
    """Another program's HTTP server on a port (what `lerobot view web=true` must not mistake for Rerun)."""
    import http.server
    import threading

    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.server_address[1]
    server.shutdown()
    server.server_close()


@pytest.fixture
def tiny_rrd(tmp_path):
    import rerun as rr

    rec = rr.RecordingStream("tiny")
    rec.save(tmp_path / "tiny.rrd")
    rec.log("x", rr.Scalars([1.0]))
    rec.flush()
    rec.disconnect()
    return tmp_path / "tiny.rrd"


def test_a_busy_port_is_refused_and_only_rerun_counts_as_ready(tiny_rrd, other_server, monkeypatch):
    """Issue 35: with another server on web_port, `view web=true` printed the URL of that server. A busy port is
    refused before anything starts; and an answer that is not Rerun's page (a program that took the port after the
    check) never counts as ready."""
    with pytest.raises(
        CliError, match=rf"web_port={other_server} is in use by another program; .* web_port=0"
    ):
        serve_web(tiny_rrd, web_port=other_server, grpc_port=0)
    with pytest.raises(CliError, match=f"grpc_port={other_server} is in use"):
        serve_web(tiny_rrd, web_port=0, grpc_port=other_server)
    monkeypatch.setattr(
        "lerobot_embodied.viz.port_in_use", lambda port: False
    )  # the race: taken after the check
    with pytest.raises(CliError, match=r"exited with status|another program answers on it"):
        serve_web(tiny_rrd, web_port=other_server, grpc_port=0, timeout=60)
