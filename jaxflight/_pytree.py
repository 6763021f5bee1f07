"""Frozen dataclasses registered as JAX PyTrees.

Fields are PyTree children (arrays that ``jit``, ``vmap`` and ``grad`` see)
unless declared with :func:`static`, in which case they are part of the tree's
structure (hashable configuration such as table breakpoints or a model name).
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import jax

T = TypeVar("T")


def static(default: Any = dataclasses.MISSING, **kwargs: Any) -> Any:
    """A dataclass field that is static configuration, not a PyTree leaf."""
    metadata = {"static": True}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=metadata, **kwargs)
    return dataclasses.field(default=default, metadata=metadata, **kwargs)


def pytree_dataclass(cls: type[T]) -> type[T]:
    """Make ``cls`` a frozen dataclass and register it as a PyTree node."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    meta = [f.name for f in fields if f.metadata.get("static", False)]
    data = [f.name for f in fields if not f.metadata.get("static", False)]
    jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)

    def replace(self: T, **changes: Any) -> T:
        """A copy with the named fields replaced."""
        return dataclasses.replace(self, **changes)

    cls.replace = replace  # type: ignore[attr-defined]
    return cls


def field_names(obj: Any) -> tuple[str, ...]:
    """Names of the PyTree-leaf (non-static) fields of a pytree dataclass."""
    return tuple(f.name for f in dataclasses.fields(obj) if not f.metadata.get("static", False))
