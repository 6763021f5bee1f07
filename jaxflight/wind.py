"""Wind: the air's velocity relative to the ground, in the inertial frame.

A :class:`Wind` is a PyTree: its array ``data`` is what ``vmap`` and ``grad``
see, its function ``fn`` is static. Evaluated at time ``t`` (s) and position
``(north, east, down)`` (m) it returns the wind velocity (north, east, down)
in m/s. Both models take the inertial velocity as state; the aerodynamics use
the velocity relative to the air, which is the inertial velocity minus the
wind. A wind that varies in time or space needs nothing else.
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp

from jaxflight._pytree import pytree_dataclass, static

WindFn = Callable[[Any, jnp.ndarray, jnp.ndarray], jnp.ndarray]


def _constant(data: jnp.ndarray, t: jnp.ndarray, position: jnp.ndarray) -> jnp.ndarray:
    del t, position
    return data


@pytree_dataclass
class Wind:
    """An inertial wind field.

    Attributes:
        data: PyTree of arrays the wind function reads (e.g. the constant
            wind vector); batched along a leading axis for sweeps.
        fn: static function ``fn(data, t, position) -> (3,)`` giving the wind
            (north, east, down) in m/s at time ``t`` (s) and inertial
            position ``(north, east, down)`` (m).
        name: a label for messages.
    """

    data: Any
    fn: WindFn = static()
    name: str = static(default="wind")

    def __call__(self, t: jnp.ndarray, position: jnp.ndarray) -> jnp.ndarray:
        """Wind velocity (north, east, down), m/s, at ``t`` (s) and ``position`` (m, NED)."""
        return self.fn(self.data, t, position)

    @classmethod
    def constant(cls, north: float = 0.0, east: float = 0.0, down: float = 0.0) -> "Wind":
        """A uniform, steady wind with the given velocity components (m/s).

        ``north`` is the velocity *towards* north: a wind from the west at
        10 m/s is ``Wind.constant(east=10.0)``. Arrays of equal shape give a
        batch of winds to ``vmap`` over (leading axis).
        """
        n, e, d = jnp.broadcast_arrays(*(jnp.asarray(c, dtype=jnp.result_type(float)) for c in (north, east, down)))
        return cls(data=jnp.stack([n, e, d], axis=-1), fn=_constant, name="constant")

    @classmethod
    def calm(cls) -> "Wind":
        """No wind."""
        return cls.constant()

    @classmethod
    def from_function(cls, fn: WindFn, data: Any = None, name: str = "custom") -> "Wind":
        """A wind given by ``fn(data, t, position) -> (north, east, down)`` m/s.

        ``fn`` must be a pure JAX function; ``data`` holds its parameters as
        arrays (so a batch of them can be ``vmap``ped and differentiated).
        """
        if not callable(fn):
            raise TypeError(f"Wind.from_function: fn must be callable, got {type(fn).__name__}")
        return cls(data=data, fn=fn, name=name)


def check_wind(wind: Any, argument: str = "wind") -> Wind:
    """Return ``wind`` if it is a :class:`Wind` giving a (3,) vector, else raise.

    The check runs at trace time (shapes only), so it is free under ``jit``.
    """
    if wind is None:
        return Wind.calm()
    if not isinstance(wind, Wind):
        raise TypeError(
            f"{argument} must be a jaxflight.Wind (for example Wind.constant(north=0.0, east=10.0, down=0.0)), "
            f"got {type(wind).__name__}"
        )
    try:
        out = jax.eval_shape(wind, jnp.zeros(()), jnp.zeros(3))
    except Exception as exc:  # report the user's function failing, with its own error
        raise ValueError(f"{argument}: evaluating the wind at t=0, position (0, 0, 0) failed: {exc}") from exc
    if getattr(out, "shape", None) != (3,):
        raise ValueError(
            f"{argument} must give a (north, east, down) vector of shape (3,) for one aircraft, got shape "
            f"{getattr(out, 'shape', type(out).__name__)}; batch winds with vmap rather than inside one Wind"
        )
    return wind
