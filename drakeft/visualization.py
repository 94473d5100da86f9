"""Meshcat: live view on localhost, and self-contained HTML replays.

Also a check that a saved replay really renders, in a headless Chromium.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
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
    html: str | Path, png: str | Path, size=(800, 600), timeout=90
) -> Path:
    """Renders an HTML file in headless Chromium (software WebGL) into a PNG."""
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("no chromium found (Debian: apt-get install chromium)")
    html, png = Path(html).resolve(), Path(png).resolve()
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            exe,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-quic",
            "--no-first-run",
            f"--user-data-dir={profile}",
            f"--window-size={size[0]},{size[1]}",
            "--virtual-time-budget=5000",
            f"--screenshot={png}",
            html.as_uri(),
        ]
        subprocess.run(cmd, check=True, capture_output=True, timeout=timeout)
    if not png.is_file():
        raise RuntimeError(f"chromium wrote no screenshot for {html}")
    return png


def count_arm_pixels(png: str | Path) -> int:
    """Number of pixels of the arm's red links in a screenshot (rgba 0.75 0.1 0.1)."""
    from matplotlib import image

    img = np.asarray(image.imread(str(png)), dtype=float)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.count_nonzero((r > 0.45) & (g < 0.25) & (b < 0.25)))
