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
import fcntl
import json
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from g2p.record.settings import RecordError, verified_recording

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
        while True:
            while b"\0" in self.buf:
                raw, self.buf = self.buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self.next_id:
                    if "error" in reply:
                        raise RecordError(f"Chromium DevTools {method} failed: {reply['error']}")
                    return reply.get("result", {})
            left = deadline - time.monotonic()
            # Wait for a reply no longer than the deadline: a Chromium that hangs must not hang us.
            if left <= 0 or not select.select([self.r], [], [], left)[0]:
                raise RecordError(f"Chromium did not answer {method} within {timeout} s")
            chunk = os.read(self.r, 1 << 20)
            if not chunk:
                raise RecordError(f"Chromium closed its DevTools pipe during {method}")
            self.buf += chunk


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


def check_ports_free(view_cfg: Mapping[str, Any]) -> None:
    """RecordError unless the viewer's two ports are free on its address. Rerun's server only warns
    when a port is taken and exits 0, and the page already served there (another viewer's) would show
    that viewer's recording, not ours."""
    bind = str(view_cfg["bind"])
    for key in ("web_viewer_port", "grpc_port"):
        port = int(view_cfg[key])
        with socket.socket(socket.AF_INET6 if ":" in bind else socket.AF_INET, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a closed socket's TIME_WAIT is no owner
            try:
                s.bind((bind, port))
            except OSError as exc:
                flag = "--port" if key == "web_viewer_port" else "--grpc-port"
                raise RecordError(f"record.view.{key} {port} on {bind} cannot be used ({exc.strerror}): another viewer "
                                  f"(g2p view, a screenshot, rerun) may hold it; stop it, or give a free port with "
                                  f"{flag} N (1..65535)") from None


def with_ports(view_cfg: Mapping[str, Any], port: int | None, grpc_port: int | None) -> dict:
    """`record.view` with the command line's --port / --grpc-port in place of the config's, checked."""
    vc = dict(view_cfg)
    for key, flag, value in (("web_viewer_port", "--port", port), ("grpc_port", "--grpc-port", grpc_port)):
        if value is not None:
            if not 1 <= value <= 65535:
                raise RecordError(f"{flag} {value}: allowed: a TCP port 1..65535")
            vc[key] = value
    if vc["web_viewer_port"] == vc["grpc_port"]:
        raise RecordError(f"the web viewer's port and the recording's gRPC port are both {vc['grpc_port']}; allowed: "
                          f"two different ports (--port for the page, --grpc-port for the recording)")
    return vc


def serve_command(rrd: str | Path, view_cfg: Mapping[str, Any]) -> list[str]:
    """`rerun --web-viewer` on the configured local address (the bundled binary, via rerun_cli)."""
    return [sys.executable, "-m", "rerun_cli", "--web-viewer", "--bind", str(view_cfg["bind"]),
            "--web-viewer-port", str(view_cfg["web_viewer_port"]), "--port", str(view_cfg["grpc_port"]), str(rrd)]


@contextmanager
def stopped_on_signals() -> Iterator[None]:
    """SIGTERM and SIGHUP end the process through SystemExit while inside, so `finally` blocks run
    and stop the viewer server and Chromium (their own process groups would otherwise outlive us
    and keep their ports). Outside the main thread signals cannot be set, and nothing changes."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum: int, frame: object) -> None:
        raise SystemExit(128 + signum)

    old = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def screenshot(rrd: str | Path, png: str | Path, cfg: Mapping[str, Any]) -> Path:
    """Serve `rrd` in the web viewer, load it in headless Chromium and save a PNG of the screen."""
    with stopped_on_signals():
        return _screenshot(Path(rrd), Path(png), cfg)


def _screenshot(rrd: Path, png: Path, cfg: Mapping[str, Any]) -> Path:
    verified_recording(rrd)
    vc = cfg["record"]["view"]
    sc = vc["screenshot"]
    browser = shutil.which(sc["browser"])
    if browser is None:
        raise RecordError(f"browser {sc['browser']!r} not found on PATH (install it, e.g. apt-get install chromium)")
    width, height = (int(v) for v in sc["window"])
    check_ports_free(vc)
    server = subprocess.Popen(serve_command(rrd, vc), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    profile = tempfile.mkdtemp(prefix="g2p-chromium-")
    chrome_log = tempfile.TemporaryFile()  # Chromium's stderr, quoted when it fails
    to_chrome_r, to_chrome_w = os.pipe()
    from_chrome_r, from_chrome_w = os.pipe()

    def _pipes() -> None:
        _onto_fds((to_chrome_r, from_chrome_w), (3, 4))  # Chromium reads commands on fd 3, replies on fd 4

    chrome = None
    try:
        _wait_http(f"http://{vc['bind']}:{vc['web_viewer_port']}/", float(sc["server_timeout"]))
        chrome = subprocess.Popen([browser, *_CHROMIUM_FLAGS, f"--user-data-dir={profile}",
                                   f"--window-size={width},{height}", "about:blank"],
                                  stdout=subprocess.DEVNULL, stderr=chrome_log, close_fds=False,
                                  preexec_fn=_pipes, start_new_session=True)
        for fd in (to_chrome_r, from_chrome_w):  # Chromium's ends: a Chromium that exits closes the pipe
            os.close(fd)
        dt = _DevTools(to_chrome_w, from_chrome_r)
        try:
            page = next(t for t in dt.call("Target.getTargets")["targetInfos"] if t["type"] == "page")
        except (RecordError, OSError) as exc:
            raise RecordError(f"{exc}; {_chromium_said(chrome, chrome_log)}") from None
        session = dt.call("Target.attachToTarget", targetId=page["targetId"], flatten=True)["sessionId"]
        dt.call("Emulation.setDeviceMetricsOverride", session, width=width, height=height, deviceScaleFactor=1,
                mobile=False)
        dt.call("Page.navigate", session, url=viewer_url(vc))
        print(f"screenshot: {rrd} loading in the viewer; capturing in {float(sc['wait']):g} s "
              "(record.view.screenshot.wait)", file=sys.stderr, flush=True)
        time.sleep(float(sc["wait"]))
        shot = dt.call("Page.captureScreenshot", session, format="png")
        png.parent.mkdir(parents=True, exist_ok=True)
        png.write_bytes(base64.b64decode(shot["data"]))
    finally:
        for proc in (chrome, server):
            if proc is not None:
                stop_group(proc)
        for fd in (to_chrome_r, to_chrome_w, from_chrome_r, from_chrome_w):
            try:
                os.close(fd)
            except OSError:
                pass
        chrome_log.close()
        shutil.rmtree(profile, ignore_errors=True)
    return png


def stop_group(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """Stop `proc`'s whole process group (it was started with start_new_session) and wait until
    every member is gone, not only `proc`: `python -m rerun_cli` runs the viewer binary as a child,
    which holds the ports until it has exited. SIGKILL after `timeout` s."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        if _group_gone(proc, timeout):
            break
    proc.wait()


def _group_gone(proc: subprocess.Popen, timeout: float) -> bool:
    """Whether `proc`'s process group has no member left within `timeout` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        proc.poll()  # reap the leader, so the group empties once its children are gone
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def _onto_fds(sources: tuple[int, ...], targets: tuple[int, ...]) -> None:
    """In a child before exec: make `targets[i]` a copy of `sources[i]` that survives the exec.

    The sources are first copied above every target, so a source that already is one target
    (os.pipe may hand out fd 3) or another's target is neither clobbered nor left close-on-exec:
    os.dup2(3, 3) would change nothing, and Chromium would find fd 3 closed."""
    high = [fcntl.fcntl(fd, fcntl.F_DUPFD, max(targets) + 1) for fd in sources]
    for fd, target in zip(high, targets):
        os.dup2(fd, target, inheritable=True)
        os.close(fd)


def _chromium_said(chrome: subprocess.Popen, log: Any) -> str:
    """Chromium's state for an error: its exit code if it ended, and the last line it printed."""
    try:
        chrome.wait(timeout=2)
    except subprocess.TimeoutExpired:
        pass
    log.seek(0)
    lines = [ln.strip() for ln in log.read().decode(errors="replace").splitlines() if ln.strip()]
    state = "still running" if chrome.returncode is None else f"exited with code {chrome.returncode}"
    return f"Chromium {state}" + (f", its last line: {lines[-1]}" if lines else "")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m g2p.record.screenshot", description=__doc__.splitlines()[0])
    parser.add_argument("rrd")
    parser.add_argument("png")
    parser.add_argument("--data", default="data", help="pipeline data folder (for its config snapshot)")
    from g2p.cli import add_port_options

    add_port_options(parser)
    args = parser.parse_args(argv)
    from g2p.artifacts.parquet import CorruptArtifactError
    from g2p.record.settings import load_config

    try:
        cfg = load_config(args.data)
        cfg["record"]["view"] = with_ports(cfg["record"]["view"], args.port, args.grpc_port)
        out = screenshot(args.rrd, args.png, cfg)
    except (RecordError, CorruptArtifactError) as exc:
        print(f"screenshot: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
