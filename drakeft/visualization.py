"""Meshcat: live view on localhost, and self-contained HTML replays.

Also a check that a saved replay really renders, in a headless Chromium.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role


def add_meshcat_visualizer(
    builder, scene_graph, meshcat: Meshcat, publish_period=1 / 30
):
    """Adds an illustration-role MeshcatVisualizer (the arm's simple shapes)."""
    params = MeshcatVisualizerParams(
        role=Role.kIllustration, publish_period=publish_period
    )
    return MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)


def static_html(meshcat: Meshcat) -> str:
    """Publishes the recording (if any) and returns ``meshcat.StaticHtml()``."""
    meshcat.StopRecording()
    meshcat.PublishRecording()
    return meshcat.StaticHtml()


def save_static_html(
    meshcat: Meshcat, path: str | Path, force: bool = False, flag: str = "--html"
) -> Path:
    """Writes :func:`static_html` to ``path`` by drakeft.io's file rules: an
    existing file is replaced only if ``force``, the file appears whole or not
    at all (no partial file is left behind, on any error or signal).

    Raises:
        drakeft.io.OutputError: the place cannot or must not be written (one
            line naming ``flag`` and the path).
    """
    from drakeft.io import atomic_output_file

    with atomic_output_file(path, force, flag) as tmp:
        tmp.write_text(static_html(meshcat))
    return Path(path)


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        exe = shutil.which(name)
        if exe:
            return exe
    return None


def screenshot_html(
    html: str | Path, png: str | Path, size=(800, 600), timeout=120, attempts=2
) -> Path:
    """Renders an HTML file in headless Chromium (software WebGL) into a PNG.

    Headless Chromium sometimes writes its screenshot and then never exits (seen
    once in CI, where it was killed after 90 s). So the screenshot goes to a
    private folder, a whole PNG there (its IEND chunk written) is taken as the
    result whether or not the browser has exited, the browser's process group
    is then ended, and an attempt that gives no PNG within ``timeout`` seconds
    is retried with a fresh profile, ``attempts`` times in all. ``png`` is
    written only once a whole screenshot exists.

    Raises:
        FileNotFoundError: no Chromium on this machine.
        RuntimeError: no attempt gave a screenshot (the last stderr lines).
    """
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("no chromium found (Debian: apt-get install chromium)")
    html, png = Path(html).resolve(), Path(png).resolve()
    errors = []
    for _ in range(attempts):
        with tempfile.TemporaryDirectory() as work:
            shot = Path(work) / "shot.png"
            cmd = [
                exe,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-dev-shm-usage",
                "--enable-unsafe-swiftshader",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--disable-quic",
                "--no-first-run",
                f"--user-data-dir={Path(work) / 'profile'}",
                f"--window-size={size[0]},{size[1]}",
                "--virtual-time-budget=5000",
                f"--screenshot={shot}",
                html.as_uri(),
            ]
            if _run_until_png(cmd, shot, Path(work) / "stderr.txt", timeout):
                shutil.copyfile(shot, png)
                return png
            errors.append((Path(work) / "stderr.txt").read_text(errors="replace"))
    tail = " | ".join(errors[-1].strip().splitlines()[-3:]) if errors else ""
    raise RuntimeError(
        f"chromium wrote no screenshot for {html} in {attempts} attempts of "
        f"{timeout:g} s: {tail}"
    )


def _whole_png(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            if f.read(8) != b"\x89PNG\r\n\x1a\n":
                return False
            f.seek(-12, 2)
            return f.read(12)[4:8] == b"IEND"
    except OSError:
        return False


def _run_until_png(cmd, shot: Path, stderr_path: Path, timeout: float) -> bool:
    """Runs ``cmd`` until it exits or ``shot`` is a whole PNG; then ends its
    process group. True if the PNG is whole."""
    with open(stderr_path, "wb") as err:
        proc = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True
        )
        deadline = time.monotonic() + timeout
        try:
            while time.monotonic() < deadline:
                if proc.poll() is not None or _whole_png(shot):
                    break
                time.sleep(0.2)
            if proc.poll() is None and _whole_png(shot):
                try:  # the PNG is whole: a moment to exit on its own
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    pass
        finally:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            proc.wait()
    return _whole_png(shot)


def count_arm_pixels(png: str | Path) -> int:
    """Number of pixels of the arm's red links in a screenshot (rgba 0.75 0.1 0.1)."""
    from matplotlib import image

    img = np.asarray(image.imread(str(png)), dtype=float)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.count_nonzero((r > 0.45) & (g < 0.25) & (b < 0.25)))
