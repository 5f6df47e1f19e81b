"""Plane geometry shared by the solver's layouts (numbers only)."""

from __future__ import annotations

import numpy as np


def capsule_distance(c: np.ndarray, a: np.ndarray, b: np.ndarray, r1: float, r2: float) -> np.ndarray:
    """Distance from points ``c`` (n, 2) to the convex hull of a circle of r1 round ``a`` and one of r2 round
    ``b`` (each (n, 2)): a bar with its bosses. The uneven capsule's exact distance (negative inside)."""
    ab = b - a
    h = np.maximum(np.linalg.norm(ab, axis=1), 1e-9)
    u = ab / h[:, None]
    q = c - a
    y = np.einsum("ij,ij->i", q, u)  # along the bar
    x = np.abs(u[:, 0] * q[:, 1] - u[:, 1] * q[:, 0])  # across it
    k = np.clip((r1 - r2) / h, -1.0, 1.0)
    w = np.sqrt(1.0 - k * k)
    t = -k * x + w * y
    side = w * x + k * y - r1
    return np.where(t < 0, np.hypot(x, y) - r1, np.where(t > w * h, np.hypot(x, y - h) - r2, side))
