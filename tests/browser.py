"""Render a local HTML file in headless Chromium: a screenshot, or the DOM after scripts ran.

A small shared test helper (meshcat animations, HTML reports). WebGL runs on SwiftShader,
Chromium's bundled software renderer, so no GPU and no display are needed; the page gets no
network (every host name fails to resolve and every proxied request goes to a closed port),
so a page that renders here renders offline.

Debian/Ubuntu: ``apt-get install -y chromium`` (done automatically when the tests run as
root on a machine that has apt-get and no Chromium).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

#: Executable names tried, in order, on the PATH.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
INSTALL_HINT = (
    "headless Chromium is needed to render HTML in the browser tests and was not found "
    f"(tried {', '.join(CHROMIUM_NAMES)} on the PATH); install it with "
    "`apt-get update && apt-get install -y chromium` (Debian/Ubuntu; CI does this in .ci/run)"
)

#: Flags that make WebGL work without a GPU: ANGLE on SwiftShader, opted in explicitly
#: (Chromium no longer falls back to software WebGL on its own).
WEBGL_FLAGS = ("--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader")
#: Flags that keep the browser quiet and offline.
QUIET_FLAGS = (
    "--no-sandbox",  # tests run as root in containers
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-default-apps",
    "--no-first-run",
    "--no-default-browser-check",
    "--mute-audio",
    "--hide-scrollbars",
    "--host-resolver-rules=MAP * ~NOTFOUND",
    "--proxy-server=127.0.0.1:9",
)


class ChromiumNotFound(FileNotFoundError):
    """No Chromium executable on the PATH."""


class ChromiumFailed(RuntimeError):
    """Chromium exited with an error, timed out, or wrote no output."""


def find_chromium() -> str:
    """Return the path of a Chromium executable, or raise :class:`ChromiumNotFound`.

    On a Debian machine where the tests run as root (a fresh CI or development machine),
    a missing Chromium is installed with apt-get first, once, under a file lock shared by
    the test workers; elsewhere the error says how to install it.
    """
    found = _on_path()
    if found is None and os.geteuid() == 0 and shutil.which("apt-get"):
        _apt_install_chromium()
        found = _on_path()
    if found is None:
        raise ChromiumNotFound(INSTALL_HINT)
    return found


def _on_path() -> str | None:
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def _apt_install_chromium() -> None:
    import fcntl

    with open(Path(tempfile.gettempdir()) / "fbl_pin-chromium-install.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if _on_path() is not None:  # another worker installed it while we waited
            return
        environment = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        for command in (
            ["apt-get", "update", "-qq"],
            ["apt-get", "install", "-y", "-qq", "chromium"],
        ):
            subprocess.run(command, env=environment, capture_output=True, check=False)


def chromium_command(
    page: Path,
    action: Sequence[str],
    profile: Path,
    *,
    width: int = 800,
    height: int = 600,
    budget_ms: int = 3000,
) -> list[str]:
    """Command line that loads ``page`` headless, lets it run ``budget_ms`` and does ``action``.

    ``--virtual-time-budget`` advances the page's clock (timers, animation frames) by
    ``budget_ms`` of virtual time as fast as the machine allows, then takes the action.
    """
    return [
        find_chromium(),
        "--headless",
        *WEBGL_FLAGS,
        *QUIET_FLAGS,
        f"--user-data-dir={profile}",
        f"--window-size={width},{height}",
        f"--virtual-time-budget={budget_ms}",
        *action,
        page.resolve().as_uri(),
    ]


def _run(page: Path, action: Sequence[str], timeout_s: float, **sizes: int) -> str:
    if not page.is_file():
        raise FileNotFoundError(f"no page to render at {page}")
    with tempfile.TemporaryDirectory(prefix="fbl-chromium-") as profile:
        command = chromium_command(page, action, Path(profile), **sizes)
        # A session of its own, so that a timeout can stop the browser and all its helpers.
        process = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        try:
            stdout, stderr = process.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired as error:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
            raise ChromiumFailed(f"Chromium took more than {timeout_s} s: {command}") from error
    if process.returncode != 0:
        raise ChromiumFailed(
            f"Chromium exited with {process.returncode}: {command}\n{stderr[-3000:]}"
        )
    return stdout


def screenshot(
    page: Path,
    png: Path,
    *,
    width: int = 800,
    height: int = 600,
    budget_ms: int = 3000,
    timeout_s: float = 120.0,
) -> Path:
    """Screenshot ``page`` into ``png`` after ``budget_ms`` of virtual time; return ``png``."""
    png = png.resolve()
    png.unlink(missing_ok=True)
    _run(
        page,
        [f"--screenshot={png}"],
        timeout_s,
        width=width,
        height=height,
        budget_ms=budget_ms,
    )
    if not png.is_file():
        raise ChromiumFailed(f"Chromium wrote no screenshot at {png}")
    return png


def dump_dom(
    page: Path,
    *,
    width: int = 800,
    height: int = 600,
    budget_ms: int = 3000,
    timeout_s: float = 120.0,
) -> str:
    """Serialized DOM of ``page`` after ``budget_ms`` of virtual time (scripts have run)."""
    return _run(page, ["--dump-dom"], timeout_s, width=width, height=height, budget_ms=budget_ms)


def read_png(png: Path) -> NDArray[np.uint8]:
    """Pixels of a PNG file as an (H, W, 3) RGB array."""
    from PIL import Image

    with Image.open(png) as image:
        return np.asarray(image.convert("RGB"), dtype=np.uint8)
