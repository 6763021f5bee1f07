"""Unit conversion factors to SI (exact by definition unless noted).

jaxflight works in SI inside (m, s, kg, N, rad). These factors are used only at
the edges: reading the Stevens & Lewis tables (published in ft, slug, lbf, deg)
and the book-compatible interface :func:`jaxflight.f16.stevens_lewis_xdot`.
Multiply a value in the named unit by the factor to get SI.
"""

import math

FT = 0.3048
"""metres per foot (international foot, exact)."""
LBF = 4.4482216152605
"""newtons per pound-force (exact)."""
SLUG = LBF / FT
"""kilograms per slug (1 lbf s^2 / ft)."""
SLUG_FT2 = SLUG * FT**2
"""kg m^2 per slug ft^2."""
SLUG_PER_FT3 = SLUG / FT**3
"""kg/m^3 per slug/ft^3."""
RANKINE = 5.0 / 9.0
"""kelvin per degree Rankine."""
DEG = math.pi / 180.0
"""radians per degree."""
KNOT = 1852.0 / 3600.0
"""m/s per knot."""
