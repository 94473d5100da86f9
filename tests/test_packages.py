"""The packages drakeft.dynamics, drakeft.robots and drakeft.kinematics (issue 19)
keep every public name of the modules they replace, re-exported with __all__,
and no file of theirs is over ~500 lines."""

import importlib
from pathlib import Path

import pytest

#: The public names the single modules defined before the split.
OLD_PUBLIC = {
    "drakeft.dynamics": [
        "ALONE", "BaseParameters", "COMBINED", "COMPLEX_STEP", "DynamicRegressor",
        "INFORMATION_RTOL", "InertialRegressor", "JOINT_PARAMETER_LABELS",
        "JointModel", "LINK_PARAMETER_LABELS", "MomentumFilter", "REGRESSOR_RTOL",
        "UNIDENTIFIABLE", "acceleration_kernel", "check_regressor_and_base",
        "slotine_li_kernel",
    ],
    "drakeft.robots": [
        "ALIGNMENT_TOLERANCE", "AXIS_LENGTH_SCALE", "INERTIA_TOLERANCE",
        "INSTALL_HINT", "ROBOTS", "RobotConfig", "RobotError", "RobotModel",
        "example_robot_data_dir", "load_robot", "read_robot_yaml", "robot_config",
        "yaml_error_line",
    ],
    "drakeft.kinematics": [
        "BAXTER_DH", "DHChain", "JointFrameChain", "PAPER_TABLE_II_THETA",
        "batch_least_squares", "batch_ls_final_abs_error", "position_measurements",
        "velocity_unidentifiable",
    ],
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(OLD_PUBLIC))
def test_package_reexports_every_old_public_name(name):
    dut = importlib.import_module(name)
    assert hasattr(dut, "__path__"), f"{name} is a package"
    missing = [n for n in OLD_PUBLIC[name] if n not in dut.__all__]
    assert not missing, f"{name}.__all__ lacks {missing}"
    for n in dut.__all__:
        assert getattr(dut, n) is not None
        # defined in one of the package's modules, in drakeft.kernels or in
        # drakeft.schema (the one YAML reader and its error line)
        module = getattr(getattr(dut, n), "__module__", name) or name
        origins = (name, "drakeft.kernels", "drakeft.schema", "builtins", "numba")
        assert module.startswith(origins), (
            n,
            module,
        )


@pytest.mark.parametrize("name", sorted(OLD_PUBLIC))
def test_no_file_of_the_package_is_over_500_lines(name):
    folder = Path(importlib.import_module(name).__file__).parent
    sizes = {p.name: len(p.read_text().splitlines()) for p in folder.glob("*.py")}
    assert len(sizes) > 2
    assert max(sizes.values()) <= 500, sizes


def test_the_moved_kernels_are_in_drakeft_kernels():
    from drakeft.dynamics import acceleration_kernel, slotine_li_kernel
    from drakeft.kernels import dh, joint_terms, momentum, slotine_li

    assert acceleration_kernel is joint_terms.acceleration_core
    assert slotine_li_kernel is slotine_li.slotine_li_kernel
    for kernel in (
        joint_terms.joint_columns,
        momentum.momentum_core,
        momentum.momentum_filter_packed,
        momentum.momentum_filter_state,
        dh.dh_kernel,
        dh.frame_chain_kernel,
    ):
        assert type(kernel).__name__ == "CPUDispatcher", kernel


def test_no_file_of_drakeft_is_over_500_lines():
    root = Path(importlib.import_module("drakeft").__file__).parent
    sizes = {
        str(p.relative_to(root)): len(p.read_text().splitlines())
        for p in root.rglob("*.py")
    }
    assert len(sizes) > 100
    assert {k: n for k, n in sizes.items() if n > 500} == {}


def test_every_test_file_has_its_own_basename():
    """pytest (rootdir mode, no __init__.py) refuses to collect two test files
    of the same name in different folders: the whole run stops at collection."""
    names = [p.name for p in Path(__file__).parent.rglob("test_*.py")]
    assert len(names) > 50
    assert sorted({n for n in names if names.count(n) > 1}) == []
