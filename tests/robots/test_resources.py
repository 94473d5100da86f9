"""drakeft.resources: the shipped data exists; a built wheel and sdist carry it."""

import email
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

from drakeft import resources
from drakeft.configs import PAPER_CONFIGS
from drakeft.robots import ROBOTS

ROOT = Path(__file__).resolve().parents[2]


def test_every_promised_file_is_in_the_source_tree():
    dut = resources.shipped_files(ROOT)
    for f in resources.REQUIRED_FILES:
        assert (ROOT / f).is_file(), f
        assert f in dut, f
    for name in ROBOTS:
        assert f"diagrams/excitations/{name}.yaml" in dut, name
    for path in PAPER_CONFIGS.values():
        assert path.is_file(), path
    # Scripts are not data; every pattern matches something.
    assert not [f for f in dut if f.endswith(".py")]
    for pattern in resources.PACKAGE_DATA:
        assert list(ROOT.glob(pattern)), pattern


def test_source_checkout_resolves_to_the_top_level_folders():
    if resources.data_root() != ROOT:
        pytest.skip(f"drakeft is imported from an install: {resources.data_root()}")
    assert resources.models_dir() == ROOT / "models"
    assert resources.diagrams_dir() == ROOT / "diagrams"
    assert resources.excitations_dir() == ROOT / "diagrams" / "excitations"
    dut = resources.data_path("diagrams/dynamic_excitation.yaml")
    assert dut == ROOT / "diagrams" / "dynamic_excitation.yaml"


@pytest.mark.parametrize("bad", ["/etc/passwd", "../README.md", "models/../../x", ""])
def test_data_path_rejects_paths_outside_the_data_folder(bad):
    with pytest.raises(ValueError, match="data_path"):
        resources.data_path(bad)


# ---- built distributions ------------------------------------------------------------


def _can_build_without_isolation() -> bool:
    import setuptools

    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    # setuptools >= 70.1 has bdist_wheel itself; older ones need the wheel package.
    return (major, minor) >= (70, 1) or importlib.util.find_spec("wheel") is not None


def _run_build(cmd: list[str], cwd: Path, isolated: bool):
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600)
    if r.returncode and isolated:
        offline = ("Could not find a version", "No matching distribution", "network")
        if any(s in r.stdout + r.stderr for s in offline):
            pytest.skip("the build needs setuptools and wheel from an index: offline")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]


def _wheel(src: Path, out: Path) -> Path:
    isolated = not _can_build_without_isolation()
    cmd = [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-q"]
    cmd += ["-w", str(out)] + ([] if isolated else ["--no-build-isolation"])
    _run_build(cmd, src, isolated)
    (wheel,) = out.glob("drakeft-*.whl")
    return wheel


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A wheel built from a copy of the source tree, and the sdist with the wheel
    built from it (so MANIFEST.in is checked too)."""
    tmp = tmp_path_factory.mktemp("dist")
    src = tmp / "src"
    junk = ("build", "dist", "results", "out*", ".*", "*.egg-info", "__pycache__")
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*junk))
    wheel = _wheel(src, tmp / "wheel")
    cmd = [sys.executable, "setup.py", "-q", "egg_info", "--egg-base", str(tmp)]
    cmd += ["sdist", "-d", str(tmp / "sdist")]
    _run_build(cmd, src, isolated=False)
    (sdist,) = (tmp / "sdist").glob("drakeft-*.tar.gz")
    with tarfile.open(sdist) as t:
        t.extractall(tmp / "unpacked", filter="data")
    (unpacked,) = (tmp / "unpacked").iterdir()
    return {
        "wheel": wheel,
        "sdist": sdist,
        "wheel_from_sdist": _wheel(unpacked, tmp / "wheel_from_sdist"),
        "tmp": tmp,
    }


def _data_in(wheel: Path) -> list[str]:
    prefix = f"drakeft/{resources.PACKAGED_DIR}/"
    with zipfile.ZipFile(wheel) as z:
        return sorted(n[len(prefix) :] for n in z.namelist() if n.startswith(prefix))


@pytest.mark.parametrize("which", ["wheel", "wheel_from_sdist"])
def test_wheel_ships_models_and_diagram_yamls(built, which):
    dut = _data_in(built[which])
    assert dut == resources.shipped_files(ROOT)
    assert "models/baxter_left_arm.urdf" in dut
    assert "diagrams/dynamic_estimation.yaml" in dut
    with zipfile.ZipFile(built[which]) as z:
        names = z.namelist()
        assert "drakeft/resources.py" in names
        (meta,) = [n for n in names if n.endswith(".dist-info/METADATA")]
        requires = email.message_from_bytes(z.read(meta)).get_all("Requires-Dist")
    (drake,) = [r for r in requires if r.startswith("drake")]
    assert "==" not in drake and ">=" in drake and "<" in drake, drake


def test_sdist_carries_the_data_and_the_build_hook(built):
    with tarfile.open(built["sdist"]) as t:
        names = {n.split("/", 1)[1] for n in t.getnames() if "/" in n}
    for f in resources.shipped_files(ROOT) + ["setup.py", "MANIFEST.in"]:
        assert f in names, f


def test_unpacked_wheel_finds_its_data_outside_the_source_tree(built):
    """The wheel's drakeft, on sys.path from a folder with no models/ or
    diagrams/ near it, resolves every path to its own package data."""
    site = built["tmp"] / "site"
    with zipfile.ZipFile(built["wheel"]) as z:
        z.extractall(site)
    code = (
        "import json, drakeft, drakeft.resources as r\n"
        "from drakeft.configs import PAPER_CONFIGS, load_paper_config\n"
        "from drakeft.experiments.dynamic import excitation_path\n"
        "from drakeft.models import baxter_urdf_path\n"
        "from drakeft.robots import load_robot\n"
        "c = load_paper_config('dynamic')\n"
        "print(json.dumps({'pkg': drakeft.__file__, 'root': str(r.data_root()),\n"
        "  'urdf': str(baxter_urdf_path()), 'excitation': str(excitation_path(c)),\n"
        "  'paper': [str(p) for p in PAPER_CONFIGS.values()],\n"
        "  'baxter_excitation': str(load_robot('baxter').excitation_file)}))\n"
    )
    env = dict(os.environ, PYTHONPATH=str(site))
    cwd = built["tmp"] / "elsewhere"
    cwd.mkdir()
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr[-2000:]
    dut = json.loads(r.stdout.splitlines()[-1])
    data = site / "drakeft" / resources.PACKAGED_DIR
    assert Path(dut["pkg"]).parent == site / "drakeft"
    assert Path(dut["root"]) == data
    paths = [dut["urdf"], dut["excitation"], dut["baxter_excitation"], *dut["paper"]]
    for p in paths:
        assert Path(p).is_file() and Path(p).is_relative_to(data), p
