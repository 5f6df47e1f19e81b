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


def convex_hull(p: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of points ``p`` (n, 2) (monotone chain)."""
    pts = sorted(map(tuple, np.asarray(p, dtype=float)))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):  # noqa: ANN001
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for q in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    upper: list = []
    for q in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


HULL_SIDES = 48  # sides of each circle's polygon in a hull of circles


def circles_hull(circles: list[tuple[float, float, float]], sides: int = HULL_SIDES) -> np.ndarray:
    """The convex hull of circles ``(x, y, r)`` as a counter-clockwise polygon (m, 2), each circle drawn as a
    polygon round it (circumscribed), so no point of a circle is outside: the outline cadgen cuts a lever or
    plate to, and the one the mechanism's clearances are measured from."""
    pts = []
    for cx, cy, r in circles:
        rr = r / np.cos(np.pi / sides)
        a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
        pts.append(np.stack([cx + rr * np.cos(a), cy + rr * np.sin(a)], axis=1))
    return convex_hull(np.concatenate(pts))


def _to_segments(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance from points ``c`` (n, 2) to the nearest of the segments from ``a`` to ``b`` (m, 2 each), and
    the points from each segment's start (n, m, 2) and the segments (1, m, 2)."""
    a = a[None, :, :]
    ab = b[None, :, :] - a
    q = c[:, None, :] - a
    t = np.clip(np.einsum("nmk,nmk->nm", q, ab) / np.maximum(np.einsum("nmk,nmk->nm", ab, ab), 1e-18), 0.0, 1.0)
    return np.linalg.norm(q - t[..., None] * ab, axis=2).min(axis=1), q, ab


def segments_distance(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``c`` (n, 2) to the nearest of the segments from ``a`` to ``b`` (m, 2 each)."""
    return _to_segments(c, a, b)[0]


def edge_distance(c: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance from points ``c`` (n, 2) to the nearest edge of the closed polygon ``poly`` (m, 2), of any
    shape (unsigned: inside or out)."""
    return segments_distance(c, poly, np.roll(poly, -1, axis=0))


def polygon_distance(c: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Signed distance from points ``c`` (n, 2) to a convex counter-clockwise polygon ``poly`` (m, 2): the
    distance to its nearest edge outside, minus the distance to it inside."""
    edge, q, ab = _to_segments(c, poly, np.roll(poly, -1, axis=0))
    inside = ((ab[..., 0] * q[..., 1] - ab[..., 1] * q[..., 0]) >= 0).all(axis=1)
    return np.where(inside, -edge, edge)
