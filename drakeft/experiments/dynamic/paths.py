"""Where the dynamic experiment's files are: the source or data tree and the
excitation file of a config.

Layer: builders.
"""

from pathlib import Path

from drakeft.experiments.robot import load_robot
from drakeft.resources import data_root
from drakeft.schema import ConfigError

__all__ = ["PAPER_EXCITATION_FILE", "excitation_path", "repo_root"]


def repo_root() -> Path:
    """The folder holding diagrams/ and models/: the installed package data, or
    the source tree (see drakeft.resources)."""
    return data_root()


#: The paper's excitation (Baxter's default).
PAPER_EXCITATION_FILE = "diagrams/dynamic_excitation.yaml"


def excitation_path(config) -> Path:
    """The excitation file of ``config`` (see DynamicExperimentConfig)."""
    name = config.excitation_file
    if not name:
        robot = load_robot(config.robot).name
        name = (
            PAPER_EXCITATION_FILE
            if robot == "baxter"
            else f"diagrams/excitations/{robot}.yaml"
        )
        if not (repo_root() / name).is_file():
            raise ConfigError(
                None,
                "excitation_file",
                f"robot {robot} has no shipped excitation; write "
                f"one with `drakeft design-excitation --robot {robot} --out "
                "FILE.yaml` and set excitation_file: FILE.yaml",
            )
    p = Path(name)
    return p if p.is_absolute() else repo_root() / p
