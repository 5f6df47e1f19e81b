"""Kinematics of the whole mechanism: every part's pose at any crank angle.

One function, :func:`simulate`, used by the fidelity check, the CAD placement
and the collision check. It reads only the mechanism
(:class:`solver.mechanism.Mechanism`) and propagates the crank angle along the loop-free
graph of its ``joints``, vectorised over many crank angles:

* ``drive``: a crank pulley turns ``ratio`` times the crank (its sign is the
  sense in the limb's plane; a reverser or bevel pair sets it);
* ``belt``: both axles fixed in stationary-relative carriers; the driven
  pulley turns ``ratio`` (driver teeth / driven teeth) times the driver,
  relative to the carrier, same sense;
* ``mesh``: two equal gears on axles fixed in one carrier: the child turns
  ``ratio`` (-1) times the parent relative to that carrier;
* ``fixed``: the child is rigidly joined to the parent (same absolute
  rotation from the start), even when their carriers differ -- this is how
  ``R_1`` drives ``D_2`` and how gear ``A`` carries crank ``B``;
* ``fourbar``: the rocker's angle relative to the carrier, in closed form
  from the input crank's (:func:`solver.fourbar.output_angle`);
* ``cam``: the follower's angle relative to the carrier, a Fourier series of the cam's
  (:func:`solver.cam.eval_series`; the track is cut to it);
* ``mount``: a link is fixed to its rocker (or a cam module's knee gear) at an angle;
* ``rigid``: a fixed bone's link is fixed to its parent link at an angle.

Angles are in the limb's plane, about its normal, from its ``e1`` axis
(down for sagittal and coronal limbs). A rotating part's state is its angle
relative to its carrier; a link's state is its absolute angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cadgen_base.errors import CadgenError
from solver.cam import eval_series
from solver.fourbar import output_angle
from solver.mechanism.model import (
    BeltDrive,
    Cam,
    Drive,
    Fixed,
    FourBar,
    Joint,
    LinkPlate,
    Mechanism,
    Mesh,
    Mount,
    Part,
    Rigid,
    Roller,
)


@dataclass(frozen=True, eq=False)
class Poses:
    """Part and link poses over a set of crank angles.

    Attributes:
        crank: The crank angles, radians, shape ``(n,)``.
        link_angle: Absolute in-plane angle of every link (``body`` is 0), ``(n,)`` each.
        link_origin: In-plane origin of every link frame, mm, ``(n, 2)`` each.
        part_angle: Absolute in-plane angle of every rotating part, ``(n,)`` each.
        part_center: In-plane position of every part's axle (or, for bars,
            its first pin), mm, ``(n, 2)`` each.
        coupler_ends: For each coupler, the two pin positions, ``(n, 2, 2)``.
    """

    crank: np.ndarray
    link_angle: dict[str, np.ndarray]
    link_origin: dict[str, np.ndarray]
    part_angle: dict[str, np.ndarray]
    part_center: dict[str, np.ndarray]
    coupler_ends: dict[str, np.ndarray]


def _rot(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate 2D vector(s) ``v`` by angles ``a`` (shape (n,)) -> (n, 2)."""
    c, s = np.cos(a), np.sin(a)
    v = np.broadcast_to(v, (a.shape[0], 2))
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], axis=1)


def simulate(mech: Mechanism, crank: np.ndarray | float) -> Poses:
    """Propagate crank angle(s) through the mechanism.

    Args:
        mech: The mechanism.
        crank: Crank angle(s), radians (one motion cycle is 2 pi).

    Returns:
        The poses at each crank angle.

    Raises:
        CadgenError: The joint graph has a loop or names an unknown part.
    """
    c = np.atleast_1d(np.asarray(crank, dtype=float))
    c = np.concatenate([[0.0], c])  # index 0 is the reference state at crank angle 0
    n = c.size
    rel: dict[str, np.ndarray] = {}
    link_abs: dict[str, np.ndarray] = {"body": np.zeros(n)}

    def carrier_of(pid: str) -> str:
        p = mech.get_part(pid)
        if p is None:
            raise CadgenError(f"joint names unknown part {pid!r}", field="joints")
        return p.carrier or "body"

    def absolute(pid: str) -> np.ndarray:
        return link_abs[carrier_of(pid)] + rel[pid]

    pending: list[Joint] = list(mech.joints)
    for _ in range(len(pending) + 1):
        if not pending:
            break
        left = []
        for j in pending:
            parent, child = j.parent, j.child
            if isinstance(j, Drive):
                rel[child] = float(j.ratio) * c
                continue
            if isinstance(j, Rigid):
                if parent not in link_abs:
                    left.append(j)
                    continue
                link_abs[child] = link_abs[parent] + float(j.offset_rad)
                continue
            if isinstance(j, Mount):
                if parent not in rel or carrier_of(parent) not in link_abs:
                    left.append(j)
                    continue
                link_abs[child] = absolute(parent) + float(j.offset_rad)
                continue
            if mech.has_link(parent):  # a plate fixed to its link
                if parent not in link_abs:
                    left.append(j)
                    continue
                rel[child] = np.full(n, float(getattr(j, "offset_rad", 0.0)))
                continue
            pc, cc = carrier_of(parent), carrier_of(child)
            if parent not in rel or pc not in link_abs or cc not in link_abs:
                left.append(j)
                continue
            child0 = mech.part(child).angle0
            if isinstance(j, Fixed):
                a = absolute(parent)
                rel[child] = child0 + (a - a[0]) - (link_abs[cc] - link_abs[cc][0])
            elif isinstance(j, (BeltDrive, Mesh)):
                d = rel[parent] - rel[parent][0]
                rel[child] = child0 + float(j.ratio) * d
            elif isinstance(j, FourBar):
                b, cr, g, h = (float(v) for v in j.bars_mm)
                gd = float(j.ground_dir_rad)
                phi = output_angle(rel[parent] - gd, b / g, cr / g, 1.0, h / g, int(j.branch))
                # A rocker swings less than half a turn from where it starts (index 0, the reference state):
                # keep its angle continuous there, not wrapped by the arctangent. A jump of 2 pi changes no pose,
                # but a gear on the link it moves, meshing at a ratio other than -1, would turn by a fraction of
                # it (a cam's gear A twice gear D's size was seen half a turn out).
                phi = phi[0] + np.angle(np.exp(1j * (phi - phi[0])))
                rel[child] = gd + phi
            elif isinstance(j, Cam):
                rel[child] = eval_series(j.series, rel[parent])
            else:
                raise CadgenError(f"unknown joint kind {j.kind!r}", field="joints")
        if len(left) == len(pending):
            names = ", ".join(f"{j.kind} {j.parent}->{j.child}" for j in left[:4])
            raise CadgenError(f"the joint graph cannot be propagated (loop or missing input): {names}",
                              field="joints")
        pending = left

    # Positions: link frames (l1 at J_1, l2 at J_2), then every part's axle in its carrier.
    origin: dict[str, np.ndarray] = {"body": np.zeros((n, 2))}
    for limb in mech.limbs:
        l1, l2 = f"{limb.name}/l1", f"{limb.name}/l2"
        origin[l1] = np.zeros((n, 2))
        origin[l2] = origin[l1] + _rot(link_abs[l1], np.array([float(limb.links["l1"]), 0.0]))
    center: dict[str, np.ndarray] = {}
    angle: dict[str, np.ndarray] = {}
    for p in mech.parts:
        carrier = p.carrier or "body"
        if carrier not in origin or p.position_mm is None:
            continue
        pos = np.asarray(p.position_mm, dtype=float)
        center[p.id] = origin[carrier] + _rot(link_abs[carrier], pos)
        if p.id in rel:
            angle[p.id] = link_abs[carrier] + rel[p.id]
    for r in mech.parts_of(Roller):  # on its follower's pin
        if r.on in center and r.on in angle:
            center[r.id] = center[r.on] + _rot(angle[r.on], np.asarray(r.at_mm, dtype=float))
    couplers: dict[str, np.ndarray] = {}
    for j in mech.joints_of(FourBar):
        b_id, c_id, h_id = j.parent, j.child, j.coupler
        b_len, c_len = float(j.bars_mm[0]), float(j.bars_mm[1])
        pin_b = center[b_id] + b_len * np.stack([np.cos(angle[b_id]), np.sin(angle[b_id])], axis=1)
        pin_c = center[c_id] + c_len * np.stack([np.cos(angle[c_id]), np.sin(angle[c_id])], axis=1)
        couplers[h_id] = np.stack([pin_b, pin_c], axis=1)
        center[h_id] = pin_b
        d = pin_c - pin_b
        angle[h_id] = np.arctan2(d[:, 1], d[:, 0])
    cut = slice(1, None)
    return Poses(
        c[cut],
        {k: v[cut] for k, v in link_abs.items()},
        {k: v[cut] for k, v in origin.items()},
        {k: v[cut] for k, v in angle.items()},
        {k: v[cut] for k, v in center.items()},
        {k: v[cut] for k, v in couplers.items()},
    )


def to_body(mech: Mechanism, limb: str, uv: np.ndarray, z: float = 0.0) -> np.ndarray:
    """In-plane coordinates of ``limb`` (mm, ``(..., 2)``) to body axes (forward, left, up), mm."""
    lb = mech.limb(limb)
    o, e1, e2, nrm = (np.asarray(v, dtype=float) for v in (lb.origin_mm, lb.e1, lb.e2, lb.normal))
    uv = np.asarray(uv, dtype=float)
    return o + uv[..., :1] * e1 + uv[..., 1:2] * e2 + z * nrm


def plane_crank_trace(mech: Mechanism, limb: str) -> np.ndarray:
    """Where the crank's drive (its shaft, or a mitre pair's output axle) meets a limb's plane, in plane
    coordinates (:func:`solver.layout.crank_trace`)."""
    from solver.layout import crank_trace

    lb = mech.limb(limb)
    o, e1, e2 = (np.asarray(v, dtype=float) for v in (lb.origin_mm, lb.e1, lb.e2))
    d = crank_trace(lb.plane, o, np.asarray(mech.crank.position_mm, dtype=float)) - o
    return np.array([float(d @ e1), float(d @ e2)])


def frame_angle(poses: Poses, p: Part) -> np.ndarray:
    """A part's absolute in-plane angle at each sampled crank angle (a link plate's is its link's)."""
    return poses.link_angle[p.link] if isinstance(p, LinkPlate) else poses.part_angle[p.id]


def frame_origin(poses: Poses, p: Part) -> np.ndarray:
    """The in-plane origin of a part's own frame at each sampled crank angle (a link plate's is its link's)."""
    return poses.link_origin[p.link] if isinstance(p, LinkPlate) else poses.part_center[p.id]


def to_frame(poses: Poses, src: Part, dst: Part, pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Points in ``src``'s frame to ``dst``'s frame at the first sampled angle (they are fixed to each other)."""
    cs, a_s = frame_origin(poses, src)[0], float(frame_angle(poses, src)[0])
    cd, a_d = frame_origin(poses, dst)[0], float(frame_angle(poses, dst)[0])
    out = []
    for x, y in pts:
        px = cs[0] + math.cos(a_s) * x - math.sin(a_s) * y - cd[0]
        py = cs[1] + math.sin(a_s) * x + math.cos(a_s) * y - cd[1]
        out.append((math.cos(a_d) * px + math.sin(a_d) * py, -math.sin(a_d) * px + math.cos(a_d) * py))
    return out
