"""The crank-rocker four-bar of an oscillation module (DESIGN.md section 2).

Coordinates are those of the parent link: the input crank's pivot (gear
``A_i``'s axle) at the origin, the output pivot ``J_i`` at ``(g, 0)``. The
input crank of length ``b`` points at angle ``theta``; the output crank of
length ``c`` at angle ``phi`` (both from the ground line ``A -> J``); the
coupler of length ``h`` joins their ends:

    |J + c (cos phi, sin phi) - b (cos theta, sin theta)| = h.

With ``d = P - J`` (``P`` the input crank's end) and ``delta = |d|``, the
output angle in closed form is

    phi(theta) = atan2(d) + branch * arccos((c^2 + delta^2 - h^2) / (2 c delta)),

``branch = +1`` or ``-1`` being the two assembly modes (one is the mirror
image of the other across the ground line, so they also stand for the two
senses in which the four-bar can be mounted). This is the paper's eq. 1 in
another, equivalent form.

Freudenstein's equation for the same linkage is
``K1 cos phi - K2 cos theta + K3 = cos(theta - phi)`` with ``K1 = g / b``,
``K2 = g / c``, ``K3 = (g^2 + b^2 + c^2 - h^2) / (2 b c)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ArrayLike = float | np.ndarray


@dataclass(frozen=True)
class FourBar:
    """A four-bar linkage (lengths in any one unit).

    Attributes:
        b: Input crank length.
        c: Output crank (rocker) length.
        g: Ground length, input pivot to output pivot.
        h: Coupler length.
        branch: Assembly mode, +1 or -1.
    """

    b: float
    c: float
    g: float
    h: float
    branch: int = 1

    def phi(self, theta: ArrayLike) -> np.ndarray:
        """Output angle at input angle(s) ``theta``, radians."""
        return output_angle(theta, self.b, self.c, self.g, self.h, self.branch)

    def is_crank_rocker(self, margin: float = 0.0) -> bool:
        """True when the input crank turns fully and the output rocks."""
        return bool(np.all(grashof_margins(self.b, self.c, self.g, self.h) >= margin))

    def scaled(self, s: float) -> FourBar:
        """The same linkage scaled by ``s`` (same motion)."""
        return FourBar(self.b * s, self.c * s, self.g * s, self.h * s, self.branch)


def _cos_alpha(theta: ArrayLike, b: float, c: float, g: float, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    th = np.asarray(theta, dtype=float)
    dx = b * np.cos(th) - g
    dy = b * np.sin(th)
    delta = np.hypot(dx, dy)
    cos_a = (c * c + delta * delta - h * h) / (2 * c * np.maximum(delta, 1e-300))
    return dx, dy, cos_a


def output_angle(theta: ArrayLike, b: float, c: float, g: float, h: float, branch: int = 1) -> np.ndarray:
    """Output crank angle phi(theta) in closed form (see the module docstring).

    Outside the arccos domain (a linkage that cannot be assembled at that
    input angle) the cosine is clipped, so the value stays finite; use
    :func:`arccos_margin` to constrain that away.
    """
    dx, dy, cos_a = _cos_alpha(theta, b, c, g, h)
    return np.arctan2(dy, dx) + branch * np.arccos(np.clip(cos_a, -1.0, 1.0))


def output_partials(theta: ArrayLike, b: float, c: float, h: float, branch: int = 1
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`output_angle` (ground ``g = 1``) and its partial derivatives, in closed form.

    Returns:
        ``(phi, dphi/dtheta, dphi/db, dphi/dc, dphi/dh)`` at every ``theta``. Where the arccos is clipped
        (the linkage cannot be assembled) its share of the derivatives is 0, as for the clipped value.
    """
    th = np.asarray(theta, dtype=float)
    cos_t, sin_t = np.cos(th), np.sin(th)
    dx, dy = b * cos_t - 1.0, b * sin_t
    d2 = np.maximum(dx * dx + dy * dy, 1e-300)
    delta = np.sqrt(d2)
    cos_a = (c * c + d2 - h * h) / (2 * c * delta)
    inside = np.abs(cos_a) < 1.0
    # d arccos(C) = -dC / sqrt(1 - C^2); 0 where C is clipped.
    k = np.where(inside, -branch / np.sqrt(np.where(inside, 1.0 - cos_a * cos_a, 1.0)), 0.0)
    dc_ddelta = 1.0 / (2 * c) - (c * c - h * h) / (2 * c * d2)
    phi = np.arctan2(dy, dx) + branch * np.arccos(np.clip(cos_a, -1.0, 1.0))
    d_theta = b * (b - cos_t) / d2 + k * dc_ddelta * (b * sin_t / delta)
    d_b = -sin_t / d2 + k * dc_ddelta * ((b - cos_t) / delta)
    d_c = k * (1.0 / (2 * delta) - (d2 - h * h) / (2 * c * c * delta))
    d_h = k * (-h / (c * delta))
    return phi, d_theta, d_b, d_c, d_h


def coupler_length(b: float, c: float, g: float, theta0: float, phi0: float) -> float:
    """Coupler length that closes the linkage at input ``theta0`` and output ``phi0``."""
    px, py = b * np.cos(theta0), b * np.sin(theta0)
    qx, qy = g + c * np.cos(phi0), c * np.sin(phi0)
    return float(np.hypot(qx - px, qy - py))


def grashof_margins(b: float, c: float, g: float, h: float) -> np.ndarray:
    """Crank-rocker conditions as margins that are all ``>= 0`` when met.

    The input crank ``b`` is the shortest bar (``c - b``, ``g - b``, ``h - b``)
    and Grashof's condition holds, ``b + longest <= sum of the other two``,
    written as three linear margins (one per choice of the longest bar) so
    an optimiser sees smooth constraints.
    """
    return np.array([c - b, g - b, h - b, g + h - b - c, c + h - b - g, c + g - b - h])


def assembly_margins(b: float, c: float, g: float, h: float) -> np.ndarray:
    """Closed-form margins, ``>= 0`` when the linkage assembles at every input angle.

    The distance ``delta`` from the crank's end to ``J`` sweeps ``[g - b, g + b]``
    over a turn; the triangle (``c``, ``h``, ``delta``) closes for all of them
    when ``|c - h| <= g - b`` and ``c + h >= g + b``. Equivalent to
    :func:`arccos_margin` being ``>= 0`` at every ``theta`` (for ``b < g``).
    """
    return np.array([(g - b) ** 2 - (c - h) ** 2, c + h - g - b])


def transmission_extremes(b: float, c: float, g: float, h: float) -> np.ndarray:
    """Cosines of the transmission angle at its two extremes (crank along the ground line).

    The transmission angle is monotonic in ``delta``, so its extremes over a
    turn are at ``delta = g - b`` and ``g + b``.
    """
    deltas = np.array([g - b, g + b])
    return (h * h + c * c - deltas**2) / (2 * h * c)


def arccos_margin(theta: ArrayLike, b: float, c: float, g: float, h: float) -> np.ndarray:
    """``1 - |cos alpha|`` at each input angle: ``>= 0`` where the linkage assembles."""
    _, _, cos_a = _cos_alpha(theta, b, c, g, h)
    return 1.0 - np.abs(cos_a)


def transmission_angle(theta: ArrayLike, b: float, c: float, g: float, h: float) -> np.ndarray:
    """Angle between coupler and output crank, radians (90 degrees is ideal)."""
    dx, dy, _ = _cos_alpha(theta, b, c, g, h)
    delta2 = dx * dx + dy * dy
    cos_mu = (h * h + c * c - delta2) / (2 * h * c)
    return np.arccos(np.clip(cos_mu, -1, 1))


def coupler_pivot_clearance(b: float, c: float, g: float, h: float, branch: int = 1, samples: int = 720) -> float:
    """Smallest distance from the output pivot ``J`` to the coupler over a turn.

    The coupler is a bar from the input crank's end to the output crank's
    end; where the transmission angle is small it sweeps close past ``J``,
    whose axle passes through the coupler's layer. Same unit as the bars.
    """
    theta = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    phi = output_angle(theta, b, c, g, h, branch)
    p = np.stack([b * np.cos(theta), b * np.sin(theta)], axis=1)
    q = np.stack([g + c * np.cos(phi), c * np.sin(phi)], axis=1)
    j = np.array([g, 0.0])
    d = q - p
    t = np.clip(np.einsum("ij,ij->i", j - p, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return float(np.min(np.linalg.norm(p + t[:, None] * d - j, axis=1)))


def freudenstein(theta: np.ndarray, phi: np.ndarray, g: float = 1.0) -> FourBar | None:
    """Three-position synthesis: the four-bar through three (theta, phi) pairs.

    Solves Freudenstein's equation, linear in ``K1, K2, K3``, then recovers
    the bar lengths and picks the assembly mode that reproduces ``phi``.

    Args:
        theta: Three input angles, radians.
        phi: The three output angles wanted there.
        g: Ground length.

    Returns:
        The linkage, or ``None`` when the positions give no real linkage
        (singular system, negative or imaginary lengths).
    """
    th = np.asarray(theta, dtype=float)
    ph = np.asarray(phi, dtype=float)
    a = np.stack([np.cos(ph), -np.cos(th), np.ones(3)], axis=1)
    rhs = np.cos(th - ph)
    try:
        k1, k2, k3 = np.linalg.solve(a, rhs)
    except np.linalg.LinAlgError:
        return None
    if not (np.isfinite([k1, k2, k3]).all()) or k1 <= 1e-9 or k2 <= 1e-9:
        return None
    b, c = g / k1, g / k2
    h2 = g * g + b * b + c * c - 2 * b * c * k3
    if h2 <= 1e-12:
        return None
    h = float(np.sqrt(h2))
    best = None
    for branch in (1, -1):
        err = np.max(np.abs(np.angle(np.exp(1j * (output_angle(th, b, c, g, h, branch) - ph)))))
        if best is None or err < best[0]:
            best = (err, branch)
    assert best is not None
    if best[0] > 1e-6:
        return None
    return FourBar(float(b), float(c), float(g), h, best[1])
