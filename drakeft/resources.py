"""Where drakeft's shipped data lives: the one place that resolves its paths.

drakeft ships two folders of data with its code:

- ``models/``: the robot descriptions (``baxter_left_arm.urdf``) and the published
  numbers they are generated from (``baxter_left_arm_facts.json``);
- ``diagrams/``: the paper's experiment configs (``kinematic_estimation.yaml``,
  ``dynamic_estimation.yaml``), the paper's excitation
  (``dynamic_excitation.yaml``) and the designed excitations of the registered
  robots (``excitations/NAME.yaml``).

The folders stay at the top of the repository (they are the source of truth). A
built wheel carries copies of them as the package data ``drakeft/_data/models`` and
``drakeft/_data/diagrams`` (setup.py copies the files :data:`PACKAGE_DATA` names
at build time). :func:`data_root` finds them through :mod:`importlib.resources`,
and falls back to the source tree in a checkout or an editable install, so a path
relative to the repository top (``diagrams/dynamic_excitation.yaml``, as the
configs write it) resolves the same way in both: ``data_path(relative)``.

This module imports the standard library only: setup.py loads it by file path,
before drakeft's dependencies are installed, to read :data:`PACKAGE_DATA`.
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path, PurePosixPath

__all__ = [
    "PACKAGE_DATA",
    "PACKAGED_DIR",
    "REQUIRED_FILES",
    "data_path",
    "data_root",
    "diagrams_dir",
    "excitations_dir",
    "models_dir",
    "shipped_files",
]

#: Glob patterns, relative to the repository top, of the files a wheel ships as
#: package data. The diagrams/*.py scripts are scripts, not data: not shipped.
PACKAGE_DATA: tuple[str, ...] = (
    "models/*.urdf",
    "models/*.json",
    "diagrams/*.yaml",
    "diagrams/excitations/*.yaml",
)

#: Files drakeft reads by name (a subset of what PACKAGE_DATA matches); a data
#: folder without them is not drakeft's.
REQUIRED_FILES: tuple[str, ...] = (
    "models/baxter_left_arm.urdf",
    "models/baxter_left_arm_facts.json",
    "diagrams/kinematic_estimation.yaml",
    "diagrams/dynamic_estimation.yaml",
    "diagrams/dynamic_excitation.yaml",
)

#: The package-data folder inside the installed drakeft package.
PACKAGED_DIR = "_data"

#: The repository top when this file is drakeft/resources.py of a source checkout.
_SOURCE_ROOT = Path(__file__).resolve().parents[1]


def _holds_data(root: Path) -> bool:
    return all((root / f).is_file() for f in REQUIRED_FILES)


@functools.cache
def data_root() -> Path:
    """The folder that holds ``models/`` and ``diagrams/``.

    In an installed wheel this is the package data ``drakeft/_data`` (found with
    ``importlib.resources.files("drakeft")``); in a source checkout or an editable
    install, the repository top. Raises FileNotFoundError when neither holds
    :data:`REQUIRED_FILES` (e.g. a wheel built without its data).
    """
    packaged = resources.files("drakeft").joinpath(PACKAGED_DIR)
    # Drake's parsers and yaml_load_typed need real files: a package imported from
    # a zip archive has no such folder, and then the source tree is the only hope.
    if isinstance(packaged, Path) and _holds_data(packaged):
        return packaged
    if _holds_data(_SOURCE_ROOT):
        return _SOURCE_ROOT
    raise FileNotFoundError(
        f"drakeft cannot find its data ({', '.join(REQUIRED_FILES[:2])}, ...): "
        f"neither {packaged} nor the source tree {_SOURCE_ROOT} holds them; "
        "reinstall drakeft (`pip install drakeft-*.whl`, or `pip install -e .` "
        "from a source checkout)"
    )


def data_path(relative: str | PurePosixPath) -> Path:
    """The shipped file ``relative`` (a path relative to the repository top, e.g.
    ``"diagrams/dynamic_excitation.yaml"``), as an absolute path. The file need not
    exist (callers report a missing one in their own words); ``relative`` must be
    relative and stay inside the data folder, else ValueError."""
    rel = PurePosixPath(str(relative).replace("\\", "/"))
    if rel.is_absolute() or not rel.parts or ".." in rel.parts:
        raise ValueError(
            f"data_path: expected a path relative to drakeft's data folder "
            f"(e.g. 'diagrams/dynamic_estimation.yaml'), got {str(relative)!r}"
        )
    return data_root().joinpath(*rel.parts)


def models_dir() -> Path:
    """The robot descriptions: models/ (URDFs and their published numbers)."""
    return data_root() / "models"


def diagrams_dir() -> Path:
    """The experiment configs and excitations: diagrams/ (its YAML files)."""
    return data_root() / "diagrams"


def excitations_dir() -> Path:
    """The registered robots' designed excitations: diagrams/excitations/."""
    return diagrams_dir() / "excitations"


def shipped_files(root: Path | None = None) -> list[str]:
    """The files under ``root`` (default :func:`data_root`) that
    :data:`PACKAGE_DATA` matches, as sorted POSIX paths relative to ``root``.
    setup.py copies exactly these from the source tree into the wheel."""
    root = data_root() if root is None else Path(root)
    found = {
        p.relative_to(root).as_posix()
        for pattern in PACKAGE_DATA
        for p in root.glob(pattern)
        if p.is_file()
    }
    return sorted(found)
