"""Frozen dataclasses registered as JAX PyTrees.

Fields are PyTree children (arrays that ``jit``, ``vmap`` and ``grad`` see)
unless declared with :func:`static`, in which case they are part of the tree's
structure (hashable configuration such as table breakpoints or a model name).
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import jax
import jax.numpy as jnp
import numpy as np

T = TypeVar("T")


def _like(old: Any, new: Any) -> Any:
    """``new`` cast to the dtype of the array ``old`` where ``new`` is a Python number or a weakly
    typed JAX array (``jnp.asarray(0.35)``) put in place of a floating-point array (or an int in place
    of an integer one); anything else unchanged. A replaced field then has the dtype of the one it
    replaces and no weak type, so that the copy compiles to the same program as the original
    (``params.replace(xcg=0.35)`` does not compile the model again)."""
    if isinstance(new, bool) or not isinstance(old, (jax.Array, np.ndarray)):
        return new
    number = isinstance(new, (int, float)) and not isinstance(new, np.generic)  # np.float64 is a float, with its own dtype
    weak = number or (isinstance(new, jax.Array) and getattr(new, "weak_type", False))
    if not weak:
        return new
    if jnp.issubdtype(old.dtype, jnp.floating) or (jnp.issubdtype(old.dtype, jnp.integer) and number and isinstance(new, int)):
        return jnp.asarray(new, old.dtype)
    return new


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
        """A copy with the named fields replaced (a Python number or weakly typed scalar in place of
        an array takes that array's dtype)."""
        changes = {name: _like(getattr(self, name, None), value) for name, value in changes.items()}
        return dataclasses.replace(self, **changes)

    cls.replace = replace  # type: ignore[attr-defined]
    return cls


def field_names(obj: Any) -> tuple[str, ...]:
    """Names of the PyTree-leaf (non-static) fields of a pytree dataclass."""
    return tuple(f.name for f in dataclasses.fields(obj) if not f.metadata.get("static", False))


def stack(items) -> Any:
    """The PyTrees ``items`` (all of one structure) stacked on a new leading axis, in NumPy: on the
    host, so that no program is compiled per shape (a batch to ``vmap`` over)."""
    return jax.tree.map(lambda *a: np.stack(a), *items)
