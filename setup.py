"""Build hook: ship the top-level models/ and diagrams/ data inside the wheel.

The metadata lives in pyproject.toml. models/ and diagrams/ stay at the top of the
repository (the source of truth); a non-editable build copies the files that
drakeft/resources.py's PACKAGE_DATA names into the built package as
drakeft/_data/models and drakeft/_data/diagrams, where drakeft.resources finds
them through importlib.resources. An editable install reads the top-level folders
directly, so nothing is copied then. MANIFEST.in puts the same files in the sdist.
"""

import importlib.util
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent


def _load_resources():
    # drakeft/resources.py imports the standard library only, so it loads here,
    # before (and without) drakeft's dependencies: one list of shipped files.
    spec = importlib.util.spec_from_file_location(
        "_drakeft_resources_for_build", ROOT / "drakeft" / "resources.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class BuildPyWithData(build_py):
    """build_py, then copy the shipped data into <build_lib>/drakeft/_data."""

    def _data_files(self):
        resources = _load_resources()
        files = resources.shipped_files(ROOT)
        missing = sorted(set(resources.REQUIRED_FILES) - set(files))
        if missing:
            raise SystemExit(f"drakeft build: missing data files {missing} in {ROOT}")
        target = Path(self.build_lib) / "drakeft" / resources.PACKAGED_DIR
        return target, [(ROOT / f, target / f) for f in files]

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # the source tree's models/ and diagrams/ are used directly
        target, pairs = self._data_files()
        # A reused build/ folder may hold files deleted since: start clean.
        shutil.rmtree(target, ignore_errors=True)
        for src, dst in pairs:
            self.mkpath(str(dst.parent))
            self.copy_file(str(src), str(dst), preserve_mode=False)

    def get_outputs(self, include_bytecode=True):
        outputs = super().get_outputs(include_bytecode)
        if getattr(self, "editable_mode", False):
            return outputs
        return outputs + [str(dst) for _, dst in self._data_files()[1]]


setup(cmdclass={"build_py": BuildPyWithData})
