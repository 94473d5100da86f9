"""The layers' rules that import-linter does not check (issue 19).

`lint-imports` (pyproject's [tool.importlinter], run by .ci/run) checks the layer
order, the circles and the Drake-free lower layers. This file checks that no
drakeft module reaches into another module's private names: neither
``from drakeft.x import _name`` nor ``x._name`` on an imported drakeft module.
A name a second module needs is public in the module that defines it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import drakeft

PACKAGE = Path(drakeft.__file__).resolve().parent


def _module_name(path: Path, package: Path) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_uses(path: Path, package: Path = PACKAGE) -> list[str]:
    """The private cross-module uses in one source file, as 'file:line: text'."""
    me = _module_name(path, package)
    tree = ast.parse(path.read_text(), filename=str(path))
    found, aliases = [], {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if not node.module.startswith("drakeft") or node.module == me:
                continue
            for alias in node.names:
                if _private(alias.name):
                    found.append(
                        f"{node.lineno}: from {node.module} import {alias.name}"
                    )
                elif f"{node.module}.{alias.name}" != me:
                    aliases[alias.asname or alias.name] = f"{node.module}.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("drakeft") and alias.name != me:
                    aliases[alias.asname or alias.name.split(".")[0]] = alias.name
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
            and _private(node.attr)
        ):
            found.append(f"{node.lineno}: {node.value.id}.{node.attr}")
    rel = path.relative_to(package.parent)
    return [f"{rel}:{line}" for line in found]


def test_no_module_uses_another_modules_private_names():
    offences = [
        use
        for path in sorted(PACKAGE.rglob("*.py"))
        if "__pycache__" not in path.parts
        for use in private_uses(path)
    ]
    assert not offences, "private names used across modules:\n" + "\n".join(offences)


def test_the_check_finds_private_uses_and_allows_public_and_own(tmp_path):
    # The rule can fail: each kind of private use is reported, nothing else is.
    probe = tmp_path / "drakeft" / "sub" / "probe.py"
    probe.parent.mkdir(parents=True)
    probe.write_text(
        "from drakeft.io import _partial_name\n"
        "import drakeft.io as io\n"
        "x = io._secret\n"
        "from drakeft import laws\n"
        "y = laws._step\n"
        "from drakeft.io import check_output_file\n"
        "from drakeft.sub.probe import _mine\n"
        "z = io.__name__\n"
    )
    found = private_uses(probe, tmp_path / "drakeft")
    assert found == [
        "drakeft/sub/probe.py:1: from drakeft.io import _partial_name",
        "drakeft/sub/probe.py:3: io._secret",
        "drakeft/sub/probe.py:5: laws._step",
    ]
