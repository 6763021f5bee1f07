"""The fidelity map's cost and figures: maneuvers 1-3 and the approaches over the shipped grid.

What is measured (one process, float64, dt 0.01 s, no persistent compilation cache): the whole
``jaxflight.study.fidelity_map`` of the shipped calibration (28 conditions: 15 nodes, 8 cell
centres, 5 approach starts; 79 flights of 65 s per model), its wall time, the time to the first
condition (the compilations) and per condition after it, then a rerun in the same folder (the
resume: nothing is flown again). The summary per maneuver is saved beside the timings.

Run:
    python benchmarks/fidelity_map.py --tables scheduled --json benchmarks/results/fidelity_map.json
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # the benchmark's edge: float64

from optimize_bryson import _machine, write_json  # noqa: E402

from jaxflight.study import fidelity_map  # noqa: E402


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tables", default="scheduled", choices=("scheduled", "calibrated", "paper"))
    ap.add_argument("--out", type=Path, default=None, help="map folder (default a temporary one)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="fidelity-map-"))
    marks = []
    start = time.perf_counter()
    doc = fidelity_map(out, tables=args.tables, progress=lambda done, total, name: marks.append(time.perf_counter() - start))
    whole = time.perf_counter() - start
    t = time.perf_counter()
    again = fidelity_map(out, tables=args.tables)
    resumed = time.perf_counter() - t
    per = (marks[-1] - marks[0]) / max(1, len(marks) - 1)
    result = {"machine": _machine(), "jax": jax.__version__, "backend": jax.default_backend(), "tables": args.tables,
              "conditions": len(marks), "flights_per_model": len(doc["records"]), "seconds": whole,
              "seconds_to_first_condition": marks[0], "seconds_per_condition_after": per,
              "rerun_seconds": resumed, "rerun_conditions_flown": again["conditions_flown_this_run"],
              "summary": doc["summary"], "folder": str(out)}  # fmt: skip
    print(f"fidelity map ({args.tables}): {len(marks)} conditions, {len(doc['records'])} flights per model in {whole:.1f} s "
          f"(first condition at {marks[0]:.1f} s, then {per:.2f} s each); rerun {resumed:.1f} s, "
          f"{again['conditions_flown_this_run']} flown again")  # fmt: skip
    for name, e in doc["summary"].items():
        print(f"  {name}: largest horizontal {e['max_horizontal_distance_m']:.1f} m, median {e['median_horizontal_distance_m']:.1f} m; "
              f"largest vertical {e['max_vertical_distance_m']:.1f} m")  # fmt: skip
    if args.json:
        write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()
