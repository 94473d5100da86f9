"""The ``--meshcat`` and ``--html`` options of ``drakeft reproduce`` and
``drakeft run``: a live Meshcat and its static replay.
"""

from __future__ import annotations

import sys
from pathlib import Path


class MeshcatOutput:
    """Starts Meshcat on localhost when asked, and saves a static replay.

    ``--html`` follows drakeft.io's file rules, checked here, before any
    simulation: an existing file is replaced only with ``--force``; a folder,
    a path under a file, /proc, /sys or /dev are refused. A file inside
    ``--out`` is written into the output folder (and listed in its manifest).
    """

    def __init__(self, live: bool, html: Path | None, out: Path, force: bool):
        from drakeft.io import OutputError, check_output_file

        self.meshcat = None
        self.html = html
        self.force = force
        self.inside = None  # the replay's path inside --out, if it is there
        if html is not None:
            try:
                target = Path(html).expanduser().resolve()
                out_dir = Path(out).expanduser().resolve()
            except (OSError, RuntimeError):
                target = out_dir = None  # check_output_file says why
            if target is not None and target == out_dir:
                raise OutputError(f"--html {html} is the --out folder; name a file")
            if target is not None and out_dir in target.parents:
                self.inside = target.relative_to(out_dir)
            else:
                check_output_file(html, force, "--html")
        if live or html is not None:
            from pydrake.geometry import StartMeshcat

            self.meshcat = StartMeshcat()
            if live:
                print(f"Meshcat: {self.meshcat.web_url()}", file=sys.stderr)
            if html is not None:
                self.meshcat.StartRecording()

    def output(self):
        """A context for the replay file outside --out: yields its temporary
        path, renamed into place when the block ends without an error (enter
        it before the output folder's block, so that it ends after it)."""
        import contextlib

        from drakeft.io import atomic_output_file

        if self.html is None or self.inside is not None:
            return contextlib.nullcontext(None)
        return atomic_output_file(self.html, self.force, "--html")

    def save(self, html_tmp: Path | None, out_tmp: Path) -> None:
        """Writes the replay: to ``html_tmp`` (from :meth:`output`), or into
        the output folder's temporary ``out_tmp`` if --html is inside --out."""
        if self.meshcat is None or self.html is None:
            return
        from drakeft.io import OutputError
        from drakeft.visualization import static_html

        if self.inside is not None:
            path = out_tmp / self.inside
            if path.exists() or any(p.is_file() for p in path.parents):
                raise OutputError(
                    f"--html {self.html}: drakeft writes {self.inside} in --out "
                    "itself; name another file"
                )
            path.parent.mkdir(parents=True, exist_ok=True)
        else:
            path = html_tmp
        path.write_text(static_html(self.meshcat))

    def report(self) -> None:
        if self.meshcat is not None and self.html is not None:
            print(f"wrote {self.html}", file=sys.stderr)
