"""Screenshot of the Rerun web viewer showing a recording, with headless Chromium.

    python docs/screenshot_web_viewer.py RECORDING.rrd docs/figures/web_viewer.png [--wait-s 40]

Serves the recording with `telehaptic.telemetry.viewer.serve_web` (the `rerun` web viewer
on 127.0.0.1, analytics off), opens it in Debian's `chromium` (`apt-get install
chromium`) with WebGL on SwiftShader, waits for the viewer to load and draw,
and saves a PNG. Chromium is driven over its DevTools pipe (fd 3/4, NUL-
separated JSON), so nothing but the standard library is needed. The page is
opened on the "rerun" timeline's end (`time` in the URL is not needed: the
viewer follows the recording to its last frame).
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from telehaptic.telemetry.viewer import serve_web


class DevTools:
    """The Chrome DevTools protocol over --remote-debugging-pipe."""

    def __init__(self, argv: list[str]) -> None:
        to_chrome_r, self._w = os.pipe()
        self._r, from_chrome_w = os.pipe()

        def child_fds() -> None:  # Chromium reads commands on fd 3 and writes on fd 4
            r, w = os.dup(to_chrome_r), os.dup(from_chrome_w)  # out of the way of 3 and 4 first
            os.dup2(r, 3)
            os.dup2(w, 4)

        # close_fds=False: subprocess closes the fds it was not told to keep *after*
        # preexec_fn, which would close the 3 and 4 made here
        self.proc = subprocess.Popen(
            argv, close_fds=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=child_fds
        )
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buf = b""
        self._id = 0

    def call(self, method: str, session: str | None = None, **params) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self._buf:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    raise RuntimeError("chromium closed the DevTools pipe")
                self._buf += chunk
            raw, self._buf = self._buf.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording")
    ap.add_argument("png")
    ap.add_argument("--wait-s", type=float, default=40.0, help="time for the viewer to load and draw")
    ap.add_argument("--web-port", type=int, default=9099)
    ap.add_argument("--size", default="1600,1000")
    args = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if not chromium:
        print("screenshot: chromium is not installed (apt-get install chromium)", file=sys.stderr)
        return 2
    viewer = serve_web(args.web_port, recordings=[str(Path(args.recording).resolve())])
    profile = tempfile.mkdtemp(prefix="telehaptic-chromium-")
    w, h = (int(x) for x in args.size.split(","))
    tools = DevTools(
        [
            chromium,
            "--headless=new",
            "--no-sandbox",
            "--remote-debugging-pipe",
            "--enable-unsafe-swiftshader",
            "--use-angle=swiftshader",
            "--ignore-gpu-blocklist",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            f"--window-size={w},{h}",
            "about:blank",
        ]
    )
    try:
        page = next(t for t in tools.call("Target.getTargets")["targetInfos"] if t["type"] == "page")
        session = tools.call("Target.attachToTarget", targetId=page["targetId"], flatten=True)["sessionId"]
        tools.call("Emulation.setDeviceMetricsOverride", session, width=w, height=h, deviceScaleFactor=1, mobile=False)
        tools.call("Page.navigate", session, url=viewer.web_url)
        time.sleep(args.wait_s)
        shot = tools.call("Page.captureScreenshot", session, format="png")
        Path(args.png).write_bytes(base64.b64decode(shot["data"]))
        print(f"{args.png}: {w}x{h} screenshot of {viewer.web_url}")
    finally:
        tools.close()
        viewer.stop()
        shutil.rmtree(profile, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
