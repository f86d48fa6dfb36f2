"""Screenshots of a web page in headless Chromium (the Debian ``chromium`` package), for viewer checks.

Talks to Chromium over its DevTools protocol on a pipe (``--remote-debugging-pipe``: fd 3 in, fd 4 out,
NUL-separated JSON), so nothing beyond the standard library is needed. WebGL runs on SwiftShader, Chromium's CPU
rasterizer, which is what Rerun's web viewer renders with here (it shows "Software rasterizer").
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path


def chromium() -> str | None:
    """The Chromium executable, or None when it is not installed."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(
    url: str, out: Path, *, wait: float = 20.0, settle: float = 120.0, size: tuple[int, int] = (1280, 800)
) -> Path:
    """Open ``url`` in headless Chromium and save a PNG of the page at ``out`` once it has settled.

    After ``wait`` seconds, takes a screenshot every 5 s until two in a row are identical (a page that streams its
    data, like Rerun's viewer, is done) or ``settle`` more seconds have passed, and keeps the last one.
    """
    exe = chromium()
    if exe is None:
        raise FileNotFoundError("chromium is not installed (apt-get install chromium)")
    r_in, w_in = os.pipe()  # we write commands, Chromium reads fd 3
    r_out, w_out = os.pipe()  # Chromium writes fd 4, we read

    # In the child: the pipe ends onto fds 3 and 4 (via copies, should they already be 3 or 4).
    def _child_fds() -> None:
        a, b = os.dup(r_in), os.dup(w_out)
        os.dup2(a, 3)
        os.dup2(b, 4)

    profile = tempfile.mkdtemp(prefix="chromium_profile_")
    args = [exe, "--headless=new", "--no-sandbox", "--remote-debugging-pipe", "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader", f"--window-size={size[0]},{size[1]}", f"--user-data-dir={profile}",
            "about:blank"]  # fmt: skip
    proc = subprocess.Popen(args, preexec_fn=_child_fds, pass_fds=(3, 4, r_in, w_out), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    os.close(r_in)
    os.close(w_out)
    state = {"id": 0, "buf": b""}

    def call(method: str, params: dict | None = None, session: str | None = None) -> dict:
        state["id"] += 1
        msg = {"id": state["id"], "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(w_in, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in state["buf"]:
                chunk = os.read(r_out, 1 << 20)
                if not chunk:
                    raise RuntimeError(f"chromium closed the DevTools pipe during {method}")
                state["buf"] += chunk
            raw, state["buf"] = state["buf"].split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == state["id"]:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    try:
        target = call("Target.createTarget", {"url": url})["targetId"]
        session = call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        time.sleep(wait)
        png, deadline = b"", time.monotonic() + settle
        while True:
            shot = base64.b64decode(call("Page.captureScreenshot", {"format": "png"}, session)["data"])
            if shot == png or time.monotonic() > deadline:
                break
            png = shot
            time.sleep(5.0)
        png = shot
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(png)
        call("Browser.close")
        proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(w_in)
        os.close(r_out)
        shutil.rmtree(profile, ignore_errors=True)
    return out
