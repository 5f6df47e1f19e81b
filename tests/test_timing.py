"""Timing marks: engraved on the gears where the kinematic model says they must point at crank angle 0.

Read back through the placed solids' own frames (the STEP's placement, not the formula that made the marks),
so a mark cut on the wrong side of a mirrored part, or at the wrong tooth, fails.
"""

from __future__ import annotations

import ezdxf
import numpy as np

from cadgen.cad import Fabrication, laser_profiles
from cadgen.profiles import timing_mark
from cadgen.writers.dxf import write_part
from solver.mechanism import Mesh, SpurGear


def _direction(mark) -> np.ndarray:
    """A mark's direction in its part's frame: from the hub to its middle (the outline is symmetric about it)."""
    mid = np.asarray(mark, dtype=float).mean(axis=0)
    return mid / np.linalg.norm(mid)


def _arrow(mark) -> bool:
    return len(mark) == 7


def _world(inst, d: np.ndarray) -> np.ndarray:
    m = inst.matrices[0]  # crank angle 0
    return m[:3, 0] * d[0] + m[:3, 1] * d[1]


def test_meshing_gears_marks_face_each_other_and_root_arrows_point_up(framed_walker_24):
    mech, inst, _, _ = framed_walker_24
    prof = laser_profiles(mech, Fabrication())
    by_id = {i.id: i for i in inst}
    checked = 0
    for j in mech.joints_of(Mesh):
        for me, other in ((j.parent, j.child), (j.child, j.parent)):
            toward = by_id[other].matrices[0][:3, 3] - by_id[me].matrices[0][:3, 3]
            toward /= np.linalg.norm(toward)
            plain = [_world(by_id[me], _direction(m)) for m in prof[me].marks if not _arrow(m)]
            assert max(float(w @ toward) for w in plain) > 0.9999, (me, other)
            checked += 1
    assert checked == 2 * len(list(mech.joints_of(Mesh))) > 0
    roots = [p for p in mech.parts_of(SpurGear) if p.id.endswith("/m1/D")]
    assert len(roots) == len(mech.limbs)
    drives = [p for p in mech.parts_of(SpurGear) if p.id.endswith("/D")]
    assert len(drives) == sum(len(lb.modules) for lb in mech.limbs) > len(roots)  # the knees' and elbows' too
    for g in drives:
        limb = mech.limb(g.limb)
        # Up as seen in the limb's plane.
        up = np.array([0.0, 0.0, 1.0])
        nrm = np.asarray(limb.normal, dtype=float)
        up -= (up @ nrm) * nrm
        up /= np.linalg.norm(up)
        (arrow,) = [m for m in prof[g.id].marks if _arrow(m)]
        assert float(_world(by_id[g.id], _direction(arrow)) @ up) > 0.9999, g.id


def test_a_mark_on_the_wrong_tooth_would_be_seen(framed_walker_24):
    # The check above is not blind: a mesh mark one tooth round points away from the mate.
    mech, inst, _, _ = framed_walker_24
    prof = laser_profiles(mech, Fabrication())
    j = next(mech.joints_of(Mesh))
    g = mech.part(j.parent)
    by_id = {i.id: i for i in inst}
    toward = by_id[j.child].matrices[0][:3, 3] - by_id[j.parent].matrices[0][:3, 3]
    toward /= np.linalg.norm(toward)
    d = _direction(next(m for m in prof[g.id].marks if not _arrow(m)))
    a = np.arctan2(d[1], d[0]) + 2 * np.pi / g.teeth
    wrong = _direction(timing_mark(a, 4.0, 8.0))
    assert float(_world(by_id[g.id], wrong) @ toward) < 0.99


def test_marks_are_engraved_in_the_dxf(framed_walker_24, tmp_path):
    mech = framed_walker_24[0]
    prof = laser_profiles(mech, Fabrication())
    gid = next(p.id for p in mech.parts_of(SpurGear) if p.id.endswith("/m1/D"))
    path = tmp_path / "gear.dxf"
    write_part(prof[gid], path, 0.15, 0.2)
    engraved = [np.asarray(list(e.vertices()), dtype=float)[:, :2]
                for e in ezdxf.readfile(path).modelspace().query("LWPOLYLINE") if e.dxf.layer == "ENGRAVE"]
    for m in prof[gid].marks:
        assert any(len(e) == len(m) and np.allclose(e, np.asarray(m), atol=1e-6) for e in engraved)


def _body_indices(mech, inst, prof):
    """Per body-carried gear D: (its arrow's direction at crank 0, the direction from its centre to each index
    mark on its body plate), in body axes through the placed solids."""
    by_id = {i.id: i for i in inst}
    out = []
    for g in mech.parts_of(SpurGear):
        if not g.id.endswith("/D") or mech.part(g.axle).carrier != "body":
            continue
        plate = by_id[f"{g.limb}/body_plate"]
        centre = by_id[g.id].matrices[0][:3, 3]
        nrm = np.asarray(mech.limb(g.limb).normal, dtype=float)
        (arrow,) = [m for m in prof[g.id].marks if _arrow(m)]
        dirs = []
        for mark in prof[f"{g.limb}/body_plate"].marks:
            mid = np.asarray(mark, dtype=float).mean(axis=0)
            p = plate.matrices[0] @ np.array([mid[0], mid[1], 0.0, 1.0])
            d = p[:3] - centre
            d -= (d @ nrm) * nrm
            dirs.append((d / np.linalg.norm(d), float(np.linalg.norm(d))))
        out.append((g, _world(by_id[g.id], _direction(arrow)), dirs))
    return out


def test_every_body_gear_d_arrow_points_at_an_index_mark_on_its_body_plate(framed_walker_24):
    mech, inst, _, _ = framed_walker_24
    prof = laser_profiles(mech, Fabrication())
    found = _body_indices(mech, inst, prof)
    assert len(found) >= len(mech.limbs)
    for g, arrow, dirs in found:
        tip = float(g.module_mm) * (g.teeth / 2 + 1)
        hits = [r for d, r in dirs if float(d @ arrow) > 0.9999]
        assert len(hits) == 1 and tip < hits[0] < tip + 6, (g.id, hits)  # just outside its teeth
    n = sum(len(prof[f"{lb.name}/body_plate"].marks) for lb in mech.limbs)
    assert n == len(found)  # one index per body-carried gear D, no other marks


def test_an_index_mark_turned_would_be_seen(framed_walker_24):
    # An index mark 5 degrees off the arrow fails the 0.9999 cosine of the test above.
    mech, inst, _, _ = framed_walker_24
    prof = laser_profiles(mech, Fabrication())
    g, arrow, dirs = _body_indices(mech, inst, prof)[0]
    d, _ = max(dirs, key=lambda dr: float(dr[0] @ arrow))
    nrm = np.asarray(mech.limb(g.limb).normal, dtype=float)
    a = np.radians(5.0)
    turned = d * np.cos(a) + np.cross(nrm, d) * np.sin(a)
    assert float(turned @ arrow) < 0.9999
