"""Lazy package namespaces: public names that are imported from their submodule on first use.

A package ``__init__`` lists where each of its public names lives and installs the module-level
``__getattr__`` and ``__dir__`` (PEP 562) made here, so that ``import scara_control`` costs
almost nothing and ``from scara_control import simulate`` loads the simulator (and its compiled
kernels) only then::

    __getattr__, __dir__ = lazy_exports(__name__, {"simulate": "scara_control.sim.simulate", ...})

The value is cached in the package's namespace after the first access.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(package: str, where: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: each name of ``where`` is read from the module
    ``where[name]`` when first asked for."""
    where = dict(where)

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(where))

    return __getattr__, __dir__
