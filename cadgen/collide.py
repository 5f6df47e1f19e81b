"""Collision check of the assembly over a crank turn (manifold3d).

Every part becomes one manifold3d ``Manifold`` in its own frame (OCC
tessellation, vertices merged so the mesh is closed); at each sampled crank
angle it is moved by its pose from the kinematic model. Pairs that are meant
to touch are skipped: parts on one axle, a gear mesh, a belt and its
pulleys, the pins of a four-bar (crank, coupler, rocker), a link plate and
the rocker it is fixed to, a part and the plate it rests on (adjacent
layers of one limb). For the rest: a broad phase on axis-aligned boxes (and,
for two parts of one limb, on their layers along the plane normal: parallel
layers that do not overlap cannot meet), then the intersection volume.
Pairs in one layer closer than the minimum clearance are near misses.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cadgen.cad import Fabrication, Instance, part_instances
from solver.kinematics import simulate
from solver.mechanism import Axle, Belt, FourBar, Mechanism, Mesh, Mount, Rigid

VOLUME_EPS_MM3 = 1e-3


@dataclass(frozen=True)
class Collision:
    """Two parts that intersect at some crank angles."""

    a: str
    b: str
    angles_deg: tuple[float, ...]
    max_depth_mm: float
    max_volume_mm3: float


@dataclass(frozen=True)
class CollisionReport:
    """Result of :func:`check_collisions`."""

    samples: int
    parts: int
    pairs_checked: int
    pairs_after_broad_phase: int
    collisions: tuple[Collision, ...]
    near_misses: tuple[dict[str, Any], ...]
    min_clearance_mm: float
    clearance_by_angle: tuple[float, ...] = field(repr=False)
    time_s: float = 0.0
    closest: dict[str, Any] | None = None  # the pair with the smallest clearance: a, b, angle_deg, clearance_mm

    @property
    def ok(self) -> bool:
        """True when nothing collides."""
        return not self.collisions

    def to_dict(self) -> dict[str, Any]:
        """The collision.json document."""
        return {
            "samples": self.samples, "parts": self.parts, "pairs_checked": self.pairs_checked,
            "pairs_after_broad_phase": self.pairs_after_broad_phase,
            "collisions": [{"a": c.a, "b": c.b, "angles_deg": list(c.angles_deg), "max_depth_mm": c.max_depth_mm,
                            "max_volume_mm3": c.max_volume_mm3} for c in self.collisions],
            "near_misses": list(self.near_misses), "min_clearance_mm": self.min_clearance_mm,
            "time_s": self.time_s, "ok": self.ok, "closest": self.closest,
        }


_STL_RECORD = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def _manifold(solid: Any, folder: str | None = None):  # noqa: ANN202
    """A solid's closed triangle mesh as a ``manifold3d.Manifold``.

    OCC meshes the solid (0.05 mm chordal error: a tenth of the clearance asked, 0.5 rad angular) and
    writes binary STL, read back with numpy: three times faster than walking the triangulation from
    Python. Shared corners are made one vertex, then ``merge`` joins the seams between faces.

    Args:
        solid: A build123d shape.
        folder: A scratch folder for the STL file (None: a temporary one just for this call).
    """
    if folder is None:
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            return _manifold(solid, d)
    import manifold3d
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.StlAPI import StlAPI_Writer

    BRepMesh_IncrementalMesh(solid.wrapped, 0.05, False, 0.5, True)
    writer = StlAPI_Writer()
    writer.ASCIIMode = False
    path = os.path.join(folder, "part.stl")
    if not writer.Write(solid.wrapped, path):
        raise ValueError("OCC could not mesh the solid")
    buf = Path(path).read_bytes()
    n = int(np.frombuffer(buf, "<u4", 1, 80)[0])
    tri = np.frombuffer(buf, _STL_RECORD, n, 84)["v"].reshape(-1, 3)
    verts, index = np.unique(tri, axis=0, return_inverse=True)
    mesh = manifold3d.Mesh(vert_properties=verts.astype(np.float32),
                           tri_verts=index.reshape(-1, 3).astype(np.uint32))
    mesh.merge()
    m = manifold3d.Manifold(mesh)
    if m.status() != manifold3d.Error.NoError:
        raise ValueError(f"not a closed mesh ({m.status()})")
    return m


def intended_contacts(mech: Mechanism, inst: list[Instance]) -> set[frozenset[str]]:
    """Pairs meant to touch: same axle, gear mesh, belt on pulley, four-bar pins, plate on rocker, stacked layers."""
    ids = {i.id for i in inst}
    pairs: set[frozenset[str]] = set()
    by_axle: dict[str, list[str]] = {}
    for i in inst:
        if i.axle:
            by_axle.setdefault(i.axle, []).append(i.id)
            if i.axle in ids:
                pairs.add(frozenset((i.id, i.axle)))
    for group in by_axle.values():
        for a in group:
            for b in group:
                if a != b:
                    pairs.add(frozenset((a, b)))
    for j in mech.joints:
        if isinstance(j, Mesh):
            pairs.add(frozenset((j.parent, j.child)))
        if isinstance(j, FourBar):
            pairs |= {frozenset((j.parent, j.coupler)), frozenset((j.child, j.coupler))}
        if isinstance(j, Mount):
            pairs.add(frozenset((j.parent, f"{j.child}/plate")))
    for belt in mech.parts_of(Belt):
        for q in belt.pulleys:
            pairs.add(frozenset((belt.id, q)))
    # Coaxial axles (gear D_2 turns on the joint J_1's axis): they and their parts share one axis.
    axles = [p for p in mech.parts_of(Axle) if p.limb]
    centers = _axle_centers(mech)
    for a in axles:
        for b in axles:
            if a.id < b.id and a.limb == b.limb and _coaxial(centers, a, b):
                on_a = [a.id] + by_axle.get(a.id, [])
                on_b = [b.id] + by_axle.get(b.id, [])
                pairs |= {frozenset((x, y)) for x in on_a for y in on_b if x != y}
    # Stacked layers of one limb rest on each other (faces touch, no volume): not a collision.
    for a in inst:
        for b in inst:
            if a.id < b.id and a.limb and a.limb == b.limb and a.z_range and b.z_range:
                if abs(a.z_range[1] - b.z_range[0]) < 1e-6 or abs(b.z_range[1] - a.z_range[0]) < 1e-6:
                    pairs.add(frozenset((a.id, b.id)))
    # The crank shaft passes through every body plate (a hole at the crank's trace) and carries the handle
    # and the mitre pairs' shaft gears.
    for i in inst:
        if i.kind in ("body_plate", "bevel_pair"):
            pairs.add(frozenset((i.id, "crank/shaft")))
    # Axles pass through the plates that carry them; a fixed root bone's link is rigid on the body, so the
    # axles it carries turn in the body plate's hole at the joint too.
    on_body = {"body"} | {j.child for j in mech.joints_of(Rigid) if j.parent == "body"}
    for i in inst:
        if i.kind in ("body_plate", "link_plate"):
            carriers = {i.id.rsplit("/", 1)[0]} if i.kind == "link_plate" else on_body
            for p in mech.parts_of(Axle, i.limb):
                if p.carrier in carriers:
                    pairs.add(frozenset((i.id, p.id)))
            if i.kind == "link_plate":
                # A link plate carries the axles of the module mounted on it.
                link = i.id.rsplit("/", 1)[0]
                for p in mech.parts_of(Axle):
                    if p.carrier == link:
                        pairs.add(frozenset((i.id, p.id)))
    return pairs


def _axle_centers(mech: Mechanism) -> dict[str, np.ndarray]:
    from solver.kinematics import simulate

    return simulate(mech, np.array([0.0, 1.0, 2.0])).part_center


def _coaxial(centers: dict[str, np.ndarray], a: Axle, b: Axle) -> bool:
    """Two axles on one axis at three crank angles (and so always: coaxial axles are joined at a joint)."""
    pa, pb = centers.get(a.id), centers.get(b.id)
    return pa is not None and pb is not None and bool(np.all(np.linalg.norm(pa - pb, axis=1) < 1e-6))


def _boxes(inst: Instance, local_box: np.ndarray) -> np.ndarray:
    """World AABBs (n, 2, 3) of a part at every angle from its local box corners."""
    lo, hi = local_box
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    w = np.einsum("nij,kj->nki", inst.matrices, corners)[:, :, :3]
    return np.stack([w.min(axis=1), w.max(axis=1)], axis=1)


def part_manifolds(inst: list[Instance]) -> list[Any]:
    """Each part's closed mesh (``manifold3d.Manifold``) in its own frame, one per instance.

    Instances that share one solid (parts of one size) share its mesh.
    """
    import tempfile

    done: dict[int, Any] = {}
    with tempfile.TemporaryDirectory() as scratch:
        for i in inst:
            if id(i.solid) not in done:
                done[id(i.solid)] = _manifold(i.solid, scratch)
    return [done[id(i.solid)] for i in inst]


def check_collisions(mech: Mechanism, fab: Fabrication | None = None, samples: int = 360,
                     min_clearance_mm: float = 0.5, instances: list[Instance] | None = None,
                     manifolds: list[Any] | None = None) -> CollisionReport:
    """Check every pair of parts that may not touch, at ``samples`` crank angles over one turn.

    Args:
        mech: The mechanism.
        fab: Fabrication settings (hole clearances, bar widths).
        samples: Crank angles, evenly over one turn.
        min_clearance_mm: Pairs in one layer closer than this are near misses.
        instances: Parts already placed at exactly those angles (from
            :func:`cadgen.cad.part_instances`), to avoid making the solids twice.
        manifolds: Their meshes from :func:`part_manifolds`, to tessellate only once.
    """
    t0 = time.perf_counter()
    fab = fab or Fabrication()
    angles = 2 * math.pi * np.arange(samples) / samples
    inst = instances if instances is not None else part_instances(mech, fab, simulate(mech, angles))
    mans = manifolds if manifolds is not None else part_manifolds(inst)
    local = [np.array(m.bounding_box()).reshape(2, 3) for m in mans]
    boxes = [_boxes(i, b) for i, b in zip(inst, local)]
    skip = intended_contacts(mech, inst)
    pairs_checked = 0
    candidates: list[tuple[int, int, np.ndarray]] = []
    margin = min_clearance_mm
    for a in range(len(inst)):
        for b in range(a + 1, len(inst)):
            ia, ib = inst[a], inst[b]
            if frozenset((ia.id, ib.id)) in skip:
                continue
            pairs_checked += 1
            if ia.limb and ia.limb == ib.limb and ia.z_range and ib.z_range:
                if ia.z_range[1] <= ib.z_range[0] + 1e-9 or ib.z_range[1] <= ia.z_range[0] + 1e-9:
                    continue  # parallel layers that do not overlap
            ba, bb = boxes[a], boxes[b]
            hit = np.all((ba[:, 0] <= bb[:, 1] + margin) & (bb[:, 0] <= ba[:, 1] + margin), axis=1)
            if hit.any():
                candidates.append((a, b, np.nonzero(hit)[0]))
    collisions = []
    near = []
    clearance_by_angle = np.full(samples, np.inf)
    by_angle: dict[int, list[int]] = {}
    for ci, (a, b, idx) in enumerate(candidates):
        for k in idx:
            by_angle.setdefault(int(k), []).append(ci)
    hits: dict[int, list[float]] = {}
    closest: tuple[str, str, float, float, bool] = ("", "", 0.0, math.inf, False)
    depth: dict[int, float] = {}
    vmax: dict[int, float] = {}
    # Pairs whose relative pose never changes (two parts on one link, a belt and the shaft beside it) have
    # the same gap at every angle: measured once. min_gap is the costly call, booleans are cheap.
    rigid = {ci for ci, (a, b, idx) in enumerate(candidates) if len(idx) > 1 and _rigid(inst[a], inst[b], idx)}
    done: dict[int, tuple[float, float, float]] = {}
    for k, cis in sorted(by_angle.items()):
        moved: dict[int, Any] = {}

        def at(i: int) -> Any:  # each part is moved once per angle, whatever the number of pairs
            if i not in moved:
                moved[i] = mans[i].transform(inst[i].matrices[k][:3, :])
            return moved[i]

        for ci in cis:
            a, b, _ = candidates[ci]
            if ci in done:
                v, d, gap = done[ci]
            else:
                ma, mb = at(a), at(b)
                inter = ma ^ mb
                v = inter.volume()
                if v > VOLUME_EPS_MM3:
                    bbx = np.array(inter.bounding_box()).reshape(2, 3)
                    d, gap = float(np.min(bbx[1] - bbx[0])), -math.inf
                else:
                    d, gap = 0.0, ma.min_gap(mb, margin * 4)
                if ci in rigid:
                    done[ci] = (v, d, gap)
            if v > VOLUME_EPS_MM3:
                hits.setdefault(ci, []).append(float(np.degrees(angles[k])))
                depth[ci] = max(depth.get(ci, 0.0), d)
                vmax[ci] = max(vmax.get(ci, 0.0), v)
                clearance_by_angle[k] = min(clearance_by_angle[k], -d)
                if -d < closest[3]:
                    closest = (inst[a].id, inst[b].id, float(np.degrees(angles[k])), -d, ci in rigid)
            else:
                clearance_by_angle[k] = min(clearance_by_angle[k], gap)
                if gap < closest[3]:
                    closest = (inst[a].id, inst[b].id, float(np.degrees(angles[k])), float(gap), ci in rigid)
                same_layer = (inst[a].limb == inst[b].limb and inst[a].z_range and inst[b].z_range)
                if gap < margin and same_layer:
                    near.append((inst[a].id, inst[b].id, float(np.degrees(angles[k])), float(gap)))
    for ci, hh in hits.items():
        a, b, _ = candidates[ci]
        collisions.append(Collision(inst[a].id, inst[b].id, tuple(hh), depth[ci], vmax[ci]))
    collisions.sort(key=lambda c: -c.max_volume_mm3)
    near_by_pair: dict[tuple[str, str], dict[str, Any]] = {}
    for a, b, ang, gap in near:
        d = near_by_pair.setdefault((a, b), {"a": a, "b": b, "angles_deg": [], "min_gap_mm": gap})
        d["angles_deg"].append(ang)
        d["min_gap_mm"] = min(d["min_gap_mm"], gap)
    finite = clearance_by_angle[np.isfinite(clearance_by_angle)]
    return CollisionReport(samples, len(inst), pairs_checked, len(candidates), tuple(collisions),
                           tuple(near_by_pair.values()), float(finite.min()) if finite.size else float("inf"),
                           tuple(float(x) for x in clearance_by_angle), time.perf_counter() - t0,
                           None if not math.isfinite(closest[3]) else
                           {"a": closest[0], "b": closest[1], "angle_deg": closest[2], "clearance_mm": closest[3],
                            "fixed_relative": closest[4]})


def _rigid(a: Instance, b: Instance, idx: np.ndarray) -> bool:
    """True when ``b`` keeps one pose relative to ``a`` at all the angles ``idx``."""
    rel = np.linalg.solve(a.matrices[idx], b.matrices[idx])
    return bool(np.abs(rel - rel[0]).max() < 1e-9 * max(1.0, float(np.abs(rel[0]).max())))


def write_report(report: CollisionReport, out_dir: Path) -> list[Path]:
    """collision.json, collision.md and collision.png (smallest clearance over the crank angle)."""

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import io

    from cadgen.outdir import write_atomic
    from cadgen_base.jsonsafe import dumps as strict_json

    # Each file replaced atomically (a fresh temporary beside it, then rename): never written through a link.
    out_dir.mkdir(parents=True, exist_ok=True)
    js = out_dir / "collision.json"
    write_atomic(js, strict_json(report.to_dict(), indent=1) + "\n")
    png = out_dir / "collision.png"
    ang = 360.0 * np.arange(report.samples) / report.samples
    clr = np.array(report.clearance_by_angle)
    fig, ax = plt.subplots(figsize=(9, 3.5))
    shown = np.where(np.isfinite(clr), clr, np.nan)
    ax.plot(ang, shown, color="tab:blue")
    ax.axhline(0, color="red", lw=1)
    ax.set_xlabel("crank angle (deg)")
    ax.set_ylabel("smallest clearance (mm)\n(negative: overlap depth)")
    ax.set_title(f"{len(report.collisions)} colliding pairs, {len(report.near_misses)} near misses, "
                 f"{report.samples} angles")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    write_atomic(png, buf.getvalue())
    md = out_dir / "collision.md"
    lines = ["# Collision check", "",
             f"{report.samples} crank angles, {report.parts} parts, {report.pairs_checked} pairs checked, "
             f"{report.pairs_after_broad_phase} after the broad phase, {report.time_s:.1f} s.", "",
             f"**{'clear' if report.ok else f'{len(report.collisions)} colliding pairs'}**; smallest clearance "
             f"{report.min_clearance_mm:.2f} mm{_closest(report)}.", "", "![clearance](collision.png)", ""]
    if report.collisions:
        lines += ["| part A | part B | angles (deg) | max depth mm | max volume mm^3 |", "|---|---|---|---|---|"]
        for c in report.collisions:
            lines.append(f"| {c.a} | {c.b} | {_ranges(c.angles_deg, 360.0 / report.samples)} | "
                         f"{c.max_depth_mm:.2f} | {c.max_volume_mm3:.1f} |")
    if report.near_misses:
        lines += ["", "Near misses (same layer, closer than the minimum clearance):", ""]
        for nm in report.near_misses:
            lines.append(f"- {nm['a']} / {nm['b']}: {nm['min_gap_mm']:.2f} mm")
    write_atomic(md, "\n".join(lines) + "\n")
    return [js, md, png]


def _closest(report: CollisionReport) -> str:
    """`` (A / B at 40 deg)`` for the pair with the smallest clearance, or nothing."""
    c = report.closest
    if c is None:
        return ""
    return f" ({c['a']} / {c['b']}, " + ("fixed to each other)" if c.get("fixed_relative") else
                                         f"at {c['angle_deg']:.0f} deg)")


def _ranges(angles: tuple[float, ...], step: float) -> str:
    """Angle list as ranges: 0-35, 90-120."""
    if not angles:
        return ""
    out = []
    start = prev = angles[0]
    for a in angles[1:]:
        if a - prev > step * 1.5:
            out.append(f"{start:.0f}-{prev:.0f}" if prev != start else f"{start:.0f}")
            start = a
        prev = a
    out.append(f"{start:.0f}-{prev:.0f}" if prev != start else f"{start:.0f}")
    return ", ".join(out)
