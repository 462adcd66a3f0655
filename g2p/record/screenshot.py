"""Screenshot a recording in Rerun's web viewer with headless Chromium (the README's picture).

    python -m g2p.record.screenshot reports/recordings/cyclical/trial_0.rrd reports/screenshot.png

The viewer is served on the configured local address (`record.view`); Chromium is driven over
its DevTools pipe (`--remote-debugging-pipe`, JSON messages ending in NUL on fds 3 and 4), so no
extra Python package is needed. The page gets real time to compile the viewer and stream the
recording before the capture, which Chromium's own `--screenshot` flag does not wait for.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from g2p.record.settings import RecordError

# Chromium flags for a quiet, sandbox-free headless run that talks to nothing but the local viewer.
_CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                   "--disable-background-networking", "--disable-component-update", "--disable-sync",
                   "--enable-unsafe-swiftshader", "--remote-debugging-pipe")


class _DevTools:
    """Minimal DevTools client over the pipe: send a command, wait for its reply."""

    def __init__(self, write_fd: int, read_fd: int):
        self.w, self.r, self.next_id, self.buf = write_fd, read_fd, 0, b""

    def call(self, method: str, session: str | None = None, timeout: float = 60.0, **params: Any) -> dict:
        self.next_id += 1
        msg: dict[str, Any] = {"id": self.next_id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self.w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            while b"\0" in self.buf:
                raw, self.buf = self.buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self.next_id:
                    if "error" in reply:
                        raise RecordError(f"Chromium DevTools {method} failed: {reply['error']}")
                    return reply.get("result", {})
            chunk = os.read(self.r, 1 << 20)
            if not chunk:
                raise RecordError(f"Chromium closed its DevTools pipe during {method}")
            self.buf += chunk
        raise RecordError(f"Chromium did not answer {method} within {timeout} s")


def _wait_http(url: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            urllib.request.urlopen(url, timeout=1).close()
            return
        except (urllib.error.URLError, OSError):
            time.sleep(0.2)
    raise RecordError(f"the Rerun web viewer did not come up at {url} within {timeout} s")


def viewer_url(view_cfg: Mapping[str, Any]) -> str:
    """The web viewer's address, pointed at the local gRPC proxy that streams the recording."""
    bind = view_cfg["bind"]
    proxy = f"rerun+http://{bind}:{view_cfg['grpc_port']}/proxy"
    return f"http://{bind}:{view_cfg['web_viewer_port']}/?url={urllib.parse.quote(proxy, safe='')}"


def serve_command(rrd: str | Path, view_cfg: Mapping[str, Any]) -> list[str]:
    """`rerun --web-viewer` on the configured local address (the bundled binary, via rerun_cli)."""
    return [sys.executable, "-m", "rerun_cli", "--web-viewer", "--bind", str(view_cfg["bind"]),
            "--web-viewer-port", str(view_cfg["web_viewer_port"]), "--port", str(view_cfg["grpc_port"]), str(rrd)]


def screenshot(rrd: str | Path, png: str | Path, cfg: Mapping[str, Any]) -> Path:
    """Serve `rrd` in the web viewer, load it in headless Chromium and save a PNG of the screen."""
    rrd, png = Path(rrd), Path(png)
    if not rrd.exists():
        raise RecordError(f"recording {rrd} does not exist")
    vc = cfg["record"]["view"]
    sc = vc["screenshot"]
    browser = shutil.which(sc["browser"])
    if browser is None:
        raise RecordError(f"browser {sc['browser']!r} not found on PATH (install it, e.g. apt-get install chromium)")
    width, height = (int(v) for v in sc["window"])
    server = subprocess.Popen(serve_command(rrd, vc), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    profile = tempfile.mkdtemp(prefix="g2p-chromium-")
    to_chrome_r, to_chrome_w = os.pipe()
    from_chrome_r, from_chrome_w = os.pipe()

    def _pipes() -> None:
        # Chromium reads DevTools commands from fd 3 and writes replies to fd 4.
        os.dup2(to_chrome_r, 3, inheritable=True)
        os.dup2(from_chrome_w, 4, inheritable=True)

    chrome = None
    try:
        _wait_http(f"http://{vc['bind']}:{vc['web_viewer_port']}/", float(sc["server_timeout"]))
        chrome = subprocess.Popen([browser, *_CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                                   f"--window-size={width},{height}", "about:blank"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, close_fds=False,
                                  preexec_fn=_pipes, start_new_session=True)
        dt = _DevTools(to_chrome_w, from_chrome_r)
        page = next(t for t in dt.call("Target.getTargets")["targetInfos"] if t["type"] == "page")
        session = dt.call("Target.attachToTarget", targetId=page["targetId"], flatten=True)["sessionId"]
        dt.call("Emulation.setDeviceMetricsOverride", session, width=width, height=height, deviceScaleFactor=1,
                mobile=False)
        dt.call("Page.navigate", session, url=viewer_url(vc))
        time.sleep(float(sc["wait"]))
        shot = dt.call("Page.captureScreenshot", session, format="png")
        png.parent.mkdir(parents=True, exist_ok=True)
        png.write_bytes(base64.b64decode(shot["data"]))
    finally:
        for proc in (chrome, server):
            if proc is not None and proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(timeout=10)
        for fd in (to_chrome_r, to_chrome_w, from_chrome_r, from_chrome_w):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(profile, ignore_errors=True)
    return png


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m g2p.record.screenshot", description=__doc__.splitlines()[0])
    parser.add_argument("rrd")
    parser.add_argument("png")
    parser.add_argument("--data", default="data", help="pipeline data folder (for its config snapshot)")
    args = parser.parse_args(argv)
    from g2p.record.settings import load_config

    try:
        out = screenshot(args.rrd, args.png, load_config(args.data))
    except RecordError as exc:
        print(f"screenshot: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
