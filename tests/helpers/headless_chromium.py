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
    out = Path(out)
    with (
        tempfile.TemporaryDirectory(prefix="chromium_profile_") as profile,
        _DevTools(exe, profile, size) as call,
    ):
        target = call("Target.createTarget", {"url": url})["targetId"]
        session = call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        time.sleep(wait)  # the page's own start-up (Rerun's viewer: fetching and compiling its WebAssembly)
        previous, deadline = None, time.monotonic() + settle
        while True:
            shot = base64.b64decode(call("Page.captureScreenshot", {"format": "png"}, session)["data"])
            if shot == previous or time.monotonic() > deadline:
                break
            previous = shot
            time.sleep(5.0)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(shot)
    return out


class _DevTools:
    """Headless Chromium with its DevTools protocol on a pipe; the context value sends one command and returns its
    result."""

    def __init__(self, exe: str, profile: str, size: tuple[int, int]):
        self.args = [exe, "--headless=new", "--no-sandbox", "--remote-debugging-pipe", "--use-angle=swiftshader",
                     "--enable-unsafe-swiftshader", f"--window-size={size[0]},{size[1]}",
                     f"--user-data-dir={profile}", "about:blank"]  # fmt: skip
        self.id, self.buf = 0, b""

    def __enter__(self):
        r_in, self.w_in = os.pipe()  # we write commands, Chromium reads fd 3
        self.r_out, w_out = os.pipe()  # Chromium writes fd 4, we read

        def child_fds() -> None:  # the pipe ends onto fds 3 and 4 (via copies, should they already be 3 or 4)
            a, b = os.dup(r_in), os.dup(w_out)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen(self.args, preexec_fn=child_fds, pass_fds=(3, 4, r_in, w_out),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        os.close(r_in)
        os.close(w_out)
        return self.call

    def call(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self.id += 1
        msg = {"id": self.id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.w_in, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self.buf:
                chunk = os.read(self.r_out, 1 << 20)
                if not chunk:
                    raise RuntimeError(f"chromium closed the DevTools pipe during {method}")
                self.buf += chunk
            raw, self.buf = self.buf.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self.id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def __exit__(self, *exc) -> None:
        try:
            if exc[0] is None:
                self.call("Browser.close")
                self.proc.wait(timeout=20)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            os.close(self.w_in)
            os.close(self.r_out)
