"""Samples of a sweep flown again with all their states, and the worst of them as a Tacview replay.

A sweep stores one row of results per sample and its positions once a
``trajectory_interval``; a sample's draws are a function of the seed and its
index alone (:func:`jaxflight.sweep.draw`), so any sample can be flown again,
whole, after the sweep::

    flights = jaxflight.sweep.replay(sweep, [17, 942])      # Flight, a leading axis of 2
    jaxflight.sweep.write_worst_acmi(sweep, "out/approach")  # out/approach/worst.acmi
"""

from __future__ import annotations

import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxflight.sweep import _store
from jaxflight.sweep._config import Sweep
from jaxflight.sweep._run import _timing, check_dtype, draw
from jaxflight.sweep._tasks import Flight, get_task

WORST = 5
"""Samples :func:`write_worst_acmi` writes by default."""


def replay(sweep: Sweep, indices) -> Flight:
    """Fly the samples ``indices`` of ``sweep`` again, with every saved state.

    Args:
        sweep: the sweep that was run (:func:`jaxflight.sweep.load_sweep`; its samples, chunking
            and batch do not matter).
        indices: sample indices (0 to ``sweep.samples - 1``); -1 is the calm-air nominal flight.

    Returns:
        The :class:`~jaxflight.sweep.Flight` of each (NumPy arrays with a leading axis of
        ``len(indices)``): times (s), the task's states in SI at every saved time, envelope and
        status. They are the flights the sweep stored, to round-off (a batch of another size
        may vectorise differently).
    """
    check_dtype(sweep)
    rows = np.asarray(indices)
    if rows.ndim != 1 or rows.size == 0 or not np.issubdtype(rows.dtype, np.integer):
        raise ValueError(f"indices must be a non-empty 1-D sequence of sample indices (integers), got {np.asarray(indices)!r}")
    bad = rows[(rows < -1) | (rows >= sweep.samples)]
    if bad.size:
        raise ValueError(f"sample index {int(bad[0])} is not in this sweep: give 0 to {sweep.samples - 1}, or -1 for the nominal flight")
    task = get_task(sweep.model, sweep.maneuver)
    timing = _timing(sweep)

    @jax.jit
    def fly(rows):
        return jax.vmap(lambda i: task.fly(sweep.settings, draw(sweep, i), timing))(rows)

    return jax.device_get(fly(jnp.asarray(rows, jnp.int32)))


def worst_samples(results: _store.Results, count: int = WORST, by: str = "max_deviation") -> np.ndarray:
    """The indices of the ``count`` samples with the largest ``by`` (a numeric result column), largest
    first; a sample whose value is not finite (a flight that failed) counts as worst of all."""
    if by not in results:
        raise ValueError(f"no result column {by!r}; the columns: {', '.join(results)}")
    values = np.asarray(results[by], float)
    if values.ndim != 1:
        raise ValueError(f"{by!r} holds {values.ndim}-D values per sample: give a column of one number per sample")
    order = np.argsort(-np.where(np.isfinite(values), values, np.inf), kind="stable")
    return np.asarray(results["index"])[order[: max(0, int(count))]]


def write_worst_acmi(sweep: Sweep, out: str | os.PathLike, count: int = WORST, *, by: str = "max_deviation",
                     path: str | os.PathLike | None = None) -> Path:  # fmt: skip
    """Fly the nominal flight and the ``count`` worst samples of the results folder ``out`` again and
    write them as one Tacview replay (ACMI 2.2 text file).

    Args:
        sweep: the sweep the folder holds (checked against its manifest).
        out: the results folder of :func:`jaxflight.sweep.run`.
        count: how many samples (default :data:`WORST`).
        by: the result column that ranks them, largest worst (default ``max_deviation``, m).
        path: the file to write (default ``out/worst.acmi``).

    Each sample's track ends at its touchdown (``end_time``); the nominal flight is grey, each
    sample named with its index and ``by`` value. Returns the path written.
    """
    from jaxflight import tacview

    out = Path(out)
    results = _store.load(out)
    if results.manifest.get("digest") != sweep.digest:
        raise _store.SweepFolderError(f"{out} holds another sweep's results ({results.manifest.get('name')!r}): "
                                      f"{_store._difference(results.manifest.get('sweep', {}), sweep.identity())}")  # fmt: skip
    chosen = worst_samples(results, count, by)
    flights = replay(sweep, np.concatenate([[-1], chosen]).astype(np.int64))
    row = {int(i): k for k, i in enumerate(np.asarray(results["index"]))}
    unit = results.unit(by)
    tracks = []
    for k, index in enumerate([-1, *chosen.tolist()]):
        time = np.asarray(flights.time[k])
        state = {name: np.asarray(v[k]) for name, v in flights.state.items()}
        if index < 0:
            name, color, keep = "nominal (calm air)", "Grey", time.size
        else:
            r = row[index]
            value = float(results[by][r])
            name = f"sample {index}: {by} {value:.4g}{' ' + unit if unit else ''}"
            color = None
            keep = max(1, int(np.searchsorted(time, float(results["end_time"][r]), side="right")))
        tracks.append(tacview.track(name, {n: v[:keep] for n, v in state.items()}, time[:keep], color=color))
    target = out / "worst.acmi" if path is None else Path(path)
    return tacview.write_acmi(target, tracks, title=f"jaxflight sweep {sweep.name}: the nominal flight and {len(chosen)} "
                                                    f"worst samples by {by}")  # fmt: skip
