"""Replay a run's ``.rrd`` in rerun's own web viewer in headless Chromium and screenshot it.

``python -m gaitlab.tools.viewcheck [RRD] [--out PNG] [--timeout S]``

1. ``rerun --serve-web --bind 127.0.0.1`` loads the recording and serves the web viewer
   and its gRPC proxy on free ports of the loopback interface only.
2. ``chromedriver`` starts headless Chromium (software WebGL, a fresh profile, no
   background networking, every host name except 127.0.0.1 unresolvable, so the viewer
   cannot call out) and opens the viewer with ``renderer=webgl`` and the proxy URL.
   It is driven through the W3C WebDriver protocol over HTTP with ``urllib``: four
   requests (new session, navigate, screenshot, delete) need no client library.
3. Screenshots are taken every ``poll_s`` until the recording is on screen: one of
   the recording's own colours (the gait-phase lanes' heel-strike orange, foot-flat
   green, push-off purple; the left/right series' blue and red) covers enough pixels
   (neither the dark loading screen nor an empty viewer shows them), and two
   consecutive frames agree (the panels have settled). The viewer is an egui canvas:
   its DOM holds no entity names to look for, so the check reads pixels.
4. The last screenshot is saved (default: ``viewer.png`` beside the recording).

Exit status 0 when the recording was seen, 1 when it was not within the timeout (the
last frame is saved anyway, for a look), 2 for bad input or a missing browser.
Chromium and chromedriver come from the system (Debian: ``apt-get install chromium
chromium-driver``); set ``GAITLAB_CHROMIUM`` / ``GAITLAB_CHROMEDRIVER`` to use others.
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gaitlab.errors import GaitlabError, InputError
from gaitlab.output.rundir import atomic_path
from gaitlab.output.style import PHASE_RGB, SIDE_RGB

LOOPBACK = "127.0.0.1"
SCREENSHOT_FILE = "viewer.png"
WINDOW_PX = (1600, 1000)

#: Colours the recording draws with (record.py): the phase lanes and the left/right series (RGB).
RECORDING_RGB = {"phase_heel_strike": PHASE_RGB[1], "phase_foot_flat": PHASE_RGB[2],
                 "phase_push_off": PHASE_RGB[3], "left": SIDE_RGB["l"], "right": SIDE_RGB["r"]}
#: The viewer draws some of them translucent over its background: a pixel has colour c when it
#: lies on the line from the background to c at opacity MIN_OPACITY or more, within COLOUR_TOLERANCE.
MIN_OPACITY = 0.6
COLOUR_TOLERANCE = 12.0
#: The recording is on screen when one of its colours covers this many pixels (a phase lane
#: segment at the default layout is about 270 x 20 px; the stand run shows only foot-flat green).
MIN_PIXELS_PER_COLOUR = 1000
#: Two frames agree when this fraction of pixels (or more) is unchanged.
SETTLED_FRACTION = 0.995

CHROMIUM_ARGS = (
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-default-apps", "--disable-extensions", "--metrics-recording-only", "--mute-audio",
    "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
    f"--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE {LOOPBACK}",
    f"--window-size={WINDOW_PX[0]},{WINDOW_PX[1]}",
)


@dataclass
class ViewCheck:
    """The outcome of one check."""

    rrd: Path
    screenshot: Path
    loaded: bool
    seconds: float
    colours_on_screen: dict[str, int] = field(default_factory=dict)
    frames: int = 0

    def summary(self) -> str:
        seen = ", ".join(f"{k} {v} px" for k, v in self.colours_on_screen.items() if v >= MIN_PIXELS_PER_COLOUR)
        state = "recording on screen" if self.loaded else "recording NOT seen"
        return (f"{state} after {self.seconds:.1f} s ({self.frames} frames; {seen or 'none of its colours'}): "
                f"{self.screenshot}")


# ---------------------------------------------------------------------- pixels
def decode_png(data: bytes) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a PNG."""
    from PIL import Image
    with Image.open(io.BytesIO(data)) as image:
        return np.asarray(image.convert("RGB"))


def colour_pixels(rgb: np.ndarray, colours: dict[str, tuple[int, int, int]] = RECORDING_RGB, *,
                  tolerance: float = COLOUR_TOLERANCE, min_opacity: float = MIN_OPACITY) -> dict[str, int]:
    """Number of pixels showing each colour, opaque or blended over the frame's background.

    The background is the frame's most common colour. A pixel p shows colour c when
    p = bg + a (c - bg) + e with opacity a in [min_opacity, 1.05] and |e| <= tolerance levels.
    """
    pixels = rgb.reshape(-1, 3).astype(float)
    values, counts = np.unique(rgb.reshape(-1, 3), axis=0, return_counts=True)
    background = values[np.argmax(counts)].astype(float)
    out = {}
    for name, colour in colours.items():
        direction = np.asarray(colour, float) - background
        offset = pixels - background
        opacity = offset @ direction / float(direction @ direction)
        residual = np.linalg.norm(offset - opacity[:, None] * direction, axis=1)
        out[name] = int(np.count_nonzero((opacity >= min_opacity) & (opacity <= 1.05) & (residual <= tolerance)))
    return out


def recording_on_screen(counts: dict[str, int]) -> bool:
    """True when one of the recording's colours covers MIN_PIXELS_PER_COLOUR or more."""
    return max(counts.values(), default=0) >= MIN_PIXELS_PER_COLOUR


def frames_agree(a: np.ndarray, b: np.ndarray, fraction: float = SETTLED_FRACTION) -> bool:
    """True when the two frames have the same shape and ``fraction`` of their pixels are equal."""
    return a.shape == b.shape and float(np.mean(np.all(a == b, axis=2))) >= fraction


# ------------------------------------------------------------------- processes
def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((LOOPBACK, 0))
        return int(s.getsockname()[1])


def _wait_for_port(port: int, proc: subprocess.Popen, what: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise GaitlabError(f"{what} exited with status {proc.returncode} before listening on port {port}")
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(0.5)
            if s.connect_ex((LOOPBACK, port)) == 0:
                return
        time.sleep(0.1)
    raise GaitlabError(f"{what} did not listen on {LOOPBACK}:{port} within {timeout_s:.0f} s")


def _binary(env_var: str, names: tuple[str, ...], package: str) -> str:
    if os.environ.get(env_var):
        return os.environ[env_var]
    for name in names:
        found = shutil.which(name)
        if found:
            return found
    raise InputError(f"{names[0]} not found: install it (Debian: apt-get install {package}) "
                     f"or set {env_var}")


def _start(argv: list[str], **kwargs) -> subprocess.Popen:
    """Start a helper in its own process group (``python -m rerun`` runs the viewer as a child)."""
    return subprocess.Popen(argv, start_new_session=True, **kwargs)


def _stop(proc: subprocess.Popen | None) -> None:
    """Terminate a helper started by :func:`_start` and everything in its process group."""
    if proc is None:
        return
    for sig, wait_s in ((signal.SIGTERM, 10.0), (signal.SIGKILL, 10.0)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            continue
        time.sleep(0.2)  # let the group's other members exit
    proc.wait()


class _WebDriver:
    """The few W3C WebDriver calls used here, over HTTP with urllib."""

    def __init__(self, port: int):
        self.base = f"http://{LOOPBACK}:{port}"
        self.session: str | None = None

    def _call(self, method: str, path: str, body: dict | None = None, timeout_s: float = 120.0):
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.base + path, data=data, method=method,
                                         headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(request, timeout=timeout_s) as response:
                return json.loads(response.read() or b"{}").get("value")
        except urllib.error.HTTPError as error:
            detail = json.loads(error.read() or b"{}").get("value", {})
            raise GaitlabError(f"chromedriver {method} {path}: {detail.get('error')}: "
                               f"{str(detail.get('message', '')).splitlines()[0:1]}") from error

    def start(self, chromium: str, user_data_dir: Path) -> None:
        options = {"binary": chromium, "args": [*CHROMIUM_ARGS, f"--user-data-dir={user_data_dir}"]}
        value = self._call("POST", "/session", {"capabilities": {"alwaysMatch": {
            "browserName": "chrome", "goog:chromeOptions": options, "pageLoadStrategy": "eager"}}})
        self.session = value["sessionId"]

    def open(self, url: str) -> None:
        self._call("POST", f"/session/{self.session}/url", {"url": url})

    def screenshot(self) -> bytes:
        return base64.b64decode(self._call("GET", f"/session/{self.session}/screenshot"))

    def quit(self) -> None:
        if self.session is not None:
            try:
                self._call("DELETE", f"/session/{self.session}", timeout_s=30.0)
            except (GaitlabError, OSError):
                pass
            self.session = None


def _quiet_rerun_env(folder: Path) -> dict:
    """Environment for the rerun server: analytics off in a private config folder."""
    env = {**os.environ, "XDG_CONFIG_HOME": str(folder)}
    subprocess.run([sys.executable, "-m", "rerun", "analytics", "disable"], env=env, capture_output=True,
                   timeout=60, check=False)
    return env


# ------------------------------------------------------------------------ check
def check(rrd: Path | str, out: Path | str | None = None, *, timeout_s: float = 180.0,
          poll_s: float = 2.0) -> ViewCheck:
    """Serve ``rrd`` with rerun's web viewer, load it in headless Chromium, save a screenshot.

    Parameters
    ----------
    rrd : the recording (``recording.rrd`` of a run).
    out : PNG path (default ``viewer.png`` beside ``rrd``).
    timeout_s : how long to wait for the recording to appear on screen, s.
    poll_s : time between screenshots, s.
    """
    rrd = Path(rrd)
    if not rrd.is_file():
        raise InputError(f"{rrd}: no such recording: give a run's recording.rrd")
    if not (np.isfinite(timeout_s) and timeout_s > 0):
        raise InputError(f"--timeout {timeout_s}: give a positive number of seconds")
    out = Path(out) if out is not None else rrd.with_name(SCREENSHOT_FILE)
    chromium = _binary("GAITLAB_CHROMIUM", ("chromium", "chromium-browser", "google-chrome"), "chromium")
    chromedriver = _binary("GAITLAB_CHROMEDRIVER", ("chromedriver",), "chromium-driver")
    t0 = time.monotonic()
    server = driver_proc = None
    driver: _WebDriver | None = None
    with tempfile.TemporaryDirectory(prefix="gaitlab-viewcheck-") as scratch:
        scratch = Path(scratch)
        try:
            grpc_port, web_port, driver_port = _free_port(), _free_port(), _free_port()
            server = _start(
                [sys.executable, "-m", "rerun", "--serve-web", "--bind", LOOPBACK, "--port", str(grpc_port),
                 "--web-viewer-port", str(web_port), "--hide-welcome-screen", str(rrd)],
                env=_quiet_rerun_env(scratch / "config"), stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL)
            _wait_for_port(web_port, server, "rerun --serve-web", 60.0)
            _wait_for_port(grpc_port, server, "rerun's gRPC proxy", 60.0)
            driver_proc = _start([chromedriver, f"--port={driver_port}", f"--allowed-ips={LOOPBACK}"],
                                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            _wait_for_port(driver_port, driver_proc, "chromedriver", 30.0)
            driver = _WebDriver(driver_port)
            driver.start(chromium, scratch / "profile")
            proxy = f"rerun+http://{LOOPBACK}:{grpc_port}/proxy"
            driver.open(f"http://{LOOPBACK}:{web_port}/?" + urllib.parse.urlencode({"url": proxy,
                                                                                   "renderer": "webgl"}))
            png, previous, counts, frames, loaded = b"", None, {}, 0, False
            deadline = t0 + timeout_s
            while True:
                png = driver.screenshot()
                frames += 1
                rgb = decode_png(png)
                counts = colour_pixels(rgb)
                if recording_on_screen(counts) and previous is not None and frames_agree(previous, rgb):
                    loaded = True
                    break
                previous = rgb
                if time.monotonic() + poll_s > deadline:
                    break
                time.sleep(poll_s)
            with atomic_path(out) as tmp:
                tmp.write_bytes(png)
            return ViewCheck(rrd, out, loaded, time.monotonic() - t0, counts, frames)
        finally:
            if driver is not None:
                driver.quit()
            _stop(driver_proc)
            _stop(server)


def _newest_recording() -> Path:
    found = sorted(Path("runs").glob("*/*/recording.rrd"), key=lambda p: p.stat().st_mtime)
    if not found:
        raise InputError("no recording under runs/: run `make experiment-2` first, or give RRD")
    return found[-1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gaitlab.tools.viewcheck",
                                     description="Replay a recording in rerun's web viewer in headless Chromium "
                                                 "and save a screenshot (viewer.png beside it).")
    parser.add_argument("rrd", nargs="?", type=Path, default=None, help="recording (default: newest under runs/)")
    parser.add_argument("--out", type=Path, default=None, metavar="PNG", help="screenshot path")
    parser.add_argument("--timeout", type=float, default=180.0, metavar="S",
                        help="seconds to wait for the recording to show (default 180; software WebGL is slow)")
    args = parser.parse_args(argv)
    try:
        result = check(args.rrd or _newest_recording(), args.out, timeout_s=args.timeout)
    except InputError as exc:
        sys.stderr.write(f"viewcheck: error: {exc}\n")
        return 2
    except GaitlabError as exc:
        sys.stderr.write(f"viewcheck: failed: {exc}\n")
        return 1
    print(result.summary())
    return 0 if result.loaded else 1


if __name__ == "__main__":
    sys.exit(main())
