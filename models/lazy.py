"""Lazy re-exports for a package ``__init__``: public names imported on first use.

>>> __getattr__, __dir__ = lazy_exports("pkg", {"thing": "pkg.module"})  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def by_module(modules: Mapping[str, tuple[str, ...]]) -> dict[str, str]:
    """{name: module} of {module: (names, ...)}: each module listed once.

    >>> by_module({"pkg.a": ("f", "g")})
    {'f': 'pkg.a', 'g': 'pkg.a'}
    """
    return {name: module for module, names in modules.items() for name in names}


def lazy_exports(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of ``package`` for ``exports`` (name -> module,
    e.g. made by :func:`by_module`).

    A name that maps to ``f"{package}.{name}"`` is that submodule itself.
    ``__getattr__`` imports the module that holds a name on first use and caches the value in
    the package's namespace; ``__dir__`` lists the package's names, the lazy ones included
    before their first use, sorted.
    """
    names = sorted(exports)

    def __getattr__(name: str) -> Any:
        mod = exports.get(name)
        if mod is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module = importlib.import_module(mod)
        value = module if mod == f"{package}.{name}" else getattr(module, name)  # a submodule
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(names).union(vars(sys.modules[package])))

    return __getattr__, __dir__
