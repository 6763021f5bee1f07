"""The rigid body against the book's own printed check case.

Stevens & Lewis, *Aircraft Control and Simulation*, Table 3.5-2: one state and
control vector at xcg = 0.4 and the 13 state derivatives the book's subroutine
F prints for them, to 7 significant digits. The values are read from
``tests/data/f16_book_check_case.json``; the book code's rounded inertia
constants c1..c9 are used, as in the book.

The point (alpha 28.6 deg, beta -11.5 deg, elevator 20 deg, aileron -15 deg,
rudder -20 deg, p, q, r of order 1 rad/s) reads every aerodynamic table, the
damping terms and the cg offset: the cells at alpha 25 and 30 deg with
elevator 12 and 24 deg, |beta| 10 and 15 deg (CL, CN) and beta -20 and -10 deg
(the aileron and rudder tables). A wrong value in one of those cells moves
the derivatives off the printed ones; cells elsewhere are not tested here.
"""

from __future__ import annotations

import json
import pathlib

import numpy as np

from jaxflight import f16

CASE = json.loads((pathlib.Path(__file__).parent / "data" / "f16_book_check_case.json").read_text())
TOLERANCE = 2e-6
"""Relative, per component: the printed values carry 7 significant digits
(half a unit in the last one is at most 5e-7 relative for all 13)."""


def test_reproduces_printed_check_case():
    assert CASE["xcg"] == 0.4
    printed = np.asarray(CASE["xdot_printed"], dtype=float)
    out = np.asarray(f16.stevens_lewis_xdot(CASE["x"], CASE["u"], xcg=CASE["xcg"], book_inertia=True))
    assert out.shape == printed.shape == (13,)
    rel = np.abs(out - printed) / np.abs(printed)
    worst = {name: f"{err:.1e}" for name, err in zip(CASE["state_names"], rel) if err > TOLERANCE}
    assert not worst, f"off the printed check case by more than {TOLERANCE:g} relative: {worst}"

