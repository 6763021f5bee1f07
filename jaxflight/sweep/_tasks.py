"""The task registry: how one sample of a (model, maneuver) pair is flown.

A task is registered by name for a model with :func:`register_task`. The
sweep runner draws each sample's inputs, builds its wind, and calls the
task's ``fly(settings, sample, timing) -> Flight`` for one aircraft (the
runner ``vmap``s it over a chunk and shards the chunk over the devices).
Everything the runner computes afterwards (touchdown, deviations, load
factor peak, status, stored trajectories) comes from the :class:`Flight`,
so a new model or a closed-loop task plugs in by registering one function
and the tables of inputs it accepts.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Hashable

import jax
import jax.numpy as jnp

from jaxflight._pytree import pytree_dataclass
from jaxflight.wind import Wind


@pytree_dataclass
class Sample:
    """One sample's drawn inputs (scalars; the runner batches them with ``vmap``).

    Attributes:
        index: the sample's index (int32).
        inputs: column name -> drawn value in SI (``initial_airspeed`` m/s,
            ``initial_gamma`` rad, ``params_mass`` kg, ...); only the
            columns the sweep file sets (fixed or drawn).
        wind: the full wind of the sample (mean wind plus turbulence).
        mean_wind: the wind without turbulence (what a trim should use).
        key: a ``jax.random`` key of the sample for the task's own draws.
    """

    index: jnp.ndarray
    inputs: dict
    wind: Wind
    mean_wind: Wind
    key: jax.Array


def envelope_of(limit: jnp.ndarray) -> jnp.ndarray:
    """The envelope status (``OK`` / ``LEFT_ENVELOPE``, int32) of limit codes (0 inside)."""
    from jaxflight.status import Status

    return jnp.where(limit == 0, Status.OK, Status.LEFT_ENVELOPE).astype(jnp.int32)


@pytree_dataclass
class Flight:
    """What a task returns for one sample: its states at the saved times.

    Attributes:
        time: (n + 1,) saved times (s), from 0 to the duration.
        state: state field name -> (n + 1,) values in SI; must hold the
            position ``x`` (north, m), ``y`` (east, m) and ``h`` (altitude, m).
        load_factor: (n + 1,) normal load factor (g) at the saved times.
        envelope: (n + 1,) int32 :class:`~jaxflight.Status` of each saved
            state against the model's envelope (``LEFT_ENVELOPE`` outside;
            the runner ignores the state at and after touchdown).
        status: int32 status of the rollout (e.g. ``NONFINITE``).
        status_time: time (s) the rollout status was set (NaN if ok).
        trim_status: int32 status of the initial trim (OK if none).
        limit: (n + 1,) int32 limit code of each saved state (0 inside the envelope, else which
            limit: :data:`jaxflight.envelope.LIMITS`), or None where a task does not say.
    """

    time: jnp.ndarray
    state: dict
    load_factor: jnp.ndarray
    envelope: jnp.ndarray
    status: jnp.ndarray
    status_time: jnp.ndarray
    trim_status: jnp.ndarray
    limit: jnp.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class Timing:
    """The rollout's static settings.

    Attributes:
        duration: flight time (s).
        dt: RK4 step (s).
        n_steps: number of steps.
        save_every: steps between saved states.
        dtype: the floating dtype name (``"float64"`` or ``"float32"``).
        checkpoint: reverse-mode memory of a task's rollout, as
            :func:`jaxflight.integrate.rollout`'s (``"auto"``: each step rematerialised);
            None (the runner's: it only flies forward) stores nothing for a gradient.
            Tasks that differentiate nothing may ignore it.
    """

    duration: float
    dt: float
    n_steps: int
    save_every: int
    dtype: str
    checkpoint: int | str | None = None


FlyFn = Callable[[Hashable, Sample, Timing], Flight]
ParseFn = Callable[[dict, Any, float], Hashable]


@dataclasses.dataclass(frozen=True)
class Task:
    """A registered task (see :func:`register_task`)."""

    name: str
    model: str
    fly: FlyFn
    parse: ParseFn
    initial: dict
    params: dict
    state_units: dict
    description: str = ""


_TASKS: dict[tuple[str, str], Task] = {}


def register_task(
    name: str,
    fly: FlyFn,
    *,
    model: str,
    parse: ParseFn,
    initial: dict,
    params: dict,
    state_units: dict,
    description: str = "",
) -> None:
    """Make ``[maneuver] kind = name`` fly ``model`` with ``fly``.

    Args:
        name: the task's name in sweep files.
        fly: ``fly(settings, sample, timing) -> Flight`` for one aircraft; a
            pure JAX function of the :class:`Sample` (``vmap``ped by the runner).
        model: the ``[sweep] model`` it belongs to.
        parse: ``parse(document, locator, duration) -> settings``: validates
            the ``[maneuver]`` table (and any cross-field rule of the whole
            TOML ``document``), raising ``locator.error(path, problem)``;
            returns hashable settings (tuples, numbers, text) in SI.
        initial: ``[initial]`` key -> :class:`~jaxflight.sweep._config.Field`.
        params: ``[params]`` key -> :class:`~jaxflight.sweep._config.Field`.
        state_units: the :attr:`Flight.state` field names and their units,
            for the results' column descriptions.
        description: one line for the plan.
    """
    if not callable(fly) or not callable(parse):
        raise TypeError("register_task: fly and parse must be callable")
    for required in ("x", "y", "h"):
        if required not in state_units:
            raise ValueError(f"register_task: state_units must include {required!r} (the runner's metrics use it)")
    _TASKS[(model, name)] = Task(name, model, fly, parse, dict(initial), dict(params), dict(state_units), description)


def models() -> set[str]:
    """The models some task is registered for."""
    return {model for model, _ in _TASKS}


def task_names(model: str) -> list[str]:
    """The tasks registered for ``model``."""
    return sorted(name for m, name in _TASKS if m == model)


def get_task(model: str, name: str) -> Task:
    """The task ``name`` of ``model``; ``KeyError`` naming the registered ones."""
    try:
        return _TASKS[(model, name)]
    except KeyError:
        raise KeyError(f"no task {name!r} for model {model!r}; registered: {', '.join(task_names(model)) or 'none'}") from None


def as_dtype(timing: Timing):
    """The JAX dtype of a :class:`Timing`."""
    return jnp.dtype(timing.dtype)
