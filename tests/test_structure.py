"""The shape of the package: no private name imported across modules, and the lazy public
namespaces (``scara_control``, ``experiments.config``, ``experiments.sweep``) complete and sound."""

from __future__ import annotations

import ast
import importlib
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "scara_control"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(node: ast.ImportFrom, here: str, is_package: bool) -> str:
    """The absolute module name of ``from <module> import ...`` written in module ``here``."""
    if node.level == 0:
        return node.module or ""
    base = here.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _is_submodule(module: str, name: str) -> bool:
    """``from module import name`` imports a module (a private *module*, e.g. ``_kernels``, is allowed)."""
    folder = SRC.joinpath(*module.split("."))
    return (folder / f"{name}.py").is_file() or (folder / name / "__init__.py").is_file()


def private_imports() -> list[str]:
    """Every ``from scara_control.x import _name`` (absolute or relative) of a private non-module name."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        here = _module_name(path)
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom):
                continue
            module = _resolve(node, here, path.name == "__init__.py")
            if not module.startswith("scara_control"):
                continue
            for alias in node.names:
                name = alias.name
                if name.startswith("_") and not name.startswith("__") and not _is_submodule(module, name):
                    found.append(f"{path.relative_to(SRC)}:{node.lineno}: from {module} import {name}")
    return found


def test_no_private_name_is_imported_across_modules():
    assert private_imports() == []


def test_the_private_import_check_finds_one(tmp_path, monkeypatch):
    """The check itself: a planted ``from .schema import _hidden`` (relative) and an absolute one are found."""
    fake = tmp_path / "scara_control" / "pkg"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "schema.py").write_text("_hidden = 1\n")
    (fake / "_kernels.py").write_text("")
    (fake / "user.py").write_text("from .schema import _hidden\nfrom scara_control.pkg.schema import _hidden as h\n"
                                  "from scara_control.pkg import _kernels\nfrom .schema import __doc__\n")
    monkeypatch.setattr(sys.modules[__name__], "SRC", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", tmp_path / "scara_control")
    assert private_imports() == ["scara_control/pkg/user.py:1: from scara_control.pkg.schema import _hidden",
                                 "scara_control/pkg/user.py:2: from scara_control.pkg.schema import _hidden"]


@pytest.mark.parametrize("name", ["scara_control", "scara_control.experiments.config",
                                  "scara_control.experiments.sweep"])
def test_lazy_namespaces_are_complete(name):
    module = importlib.import_module(name)
    assert sorted(n for n in module.__all__ if n != "__version__") == sorted(module._WHERE)
    for attr in module.__all__:
        assert getattr(module, attr) is not None
    assert set(module.__all__) <= set(dir(module))
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        module.nope  # noqa: B018
