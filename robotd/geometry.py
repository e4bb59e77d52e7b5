"""Small planar geometry used for support polygons."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (K×2) of planar points; degenerate sets come back as given."""
    pts = np.asarray(points, dtype=float)[:, :2]
    if len(pts) < 3:
        return pts
    try:
        return pts[ConvexHull(pts).vertices]
    except QhullError:
        return pts


def polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
