"""Public names of a package imported when first used (PEP 562).

``import jaxflight`` then costs nothing until a name is used, so the command
line builds its parser (and answers ``--help``) without importing JAX, which
takes over a second; the names themselves are listed in each package's
``__init__.py`` as before.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Iterable, Mapping


def attach(
    package: str, submodules: Iterable[str] = (), names: Mapping[str, Iterable[str]] | None = None, first: Iterable[str] = ()
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for the package ``package``.

    Args:
        package: the package's ``__name__``.
        submodules: its subpackages and modules served as themselves
            (``jaxflight.f16``).
        names: module (absolute name) -> the names served from it
            (``{"jaxflight.wind": ("Wind",)}``).
        first: modules imported before the first name is served, for what
            importing them does (the sweep's built-in tasks register
            themselves).
    """
    where = {name: f"{package}.{name}" for name in submodules}
    for module, served in (names or {}).items():
        where.update({name: module for name in served})
    pending = list(first)

    def __getattr__(name: str) -> object:
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        while pending:
            importlib.import_module(pending.pop(0))
        module = importlib.import_module(where[name])
        value = module if where[name] == f"{package}.{name}" else getattr(module, name)
        setattr(sys.modules[package], name, value)  # later uses do not come here
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(where))

    return __getattr__, __dir__
