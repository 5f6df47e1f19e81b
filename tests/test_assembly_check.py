"""The assembly check verifies intended contacts as fits, and fails on each defect planted in a good walker.

The walker's solids are made once (six crank angles); each test changes one thing -- a plate placed
mirrored, a gear half a tooth out of phase, a keyed bar turned on its flat, a pin left out, an axle cut
short -- and runs the same check on them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import FRAMED_SAMPLES

from cadgen.cad import Fabrication, _frames, axle_solid
from cadgen.collide import RING_MIN_SHARE, check_collisions, unrealised_joints
from solver.mechanism import Axle, BearingPlate, CrankBar, Mesh, Pin

SAMPLES = FRAMED_SAMPLES


@pytest.fixture(scope="module")
def built(framed_walker):
    """The walker as built: its frame and stand included."""
    mech, inst, mans, _ = framed_walker
    assert len(inst[0].matrices) == SAMPLES
    return mech, inst, mans


def _check(mech, inst, mans):
    return check_collisions(mech, Fabrication(), SAMPLES, instances=inst, manifolds=mans)


def _swap(inst, pid, **changes):
    return [dataclasses.replace(i, **changes) if i.id == pid else i for i in inst]


def _turned(m: np.ndarray, angle: float) -> np.ndarray:
    """Placements turned by ``angle`` about each one's own z axis."""
    c, s = math.cos(angle), math.sin(angle)
    rz = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    return m @ rz


@pytest.fixture(scope="module")
def good(built):
    return _check(*built)


def test_the_walker_passes_with_every_contact_verified(good, built):
    mech = built[0]
    assert good.ok, (good.collisions[:3], good.unsupported[:3], good.unrealised[:3])
    kinds = {f["kind"] for f in good.fits}
    assert {"keyed", "free", "bearing", "pivot", "bond", "mesh", "belt", "set_screw"} <= kinds
    # Every gear mesh, every axle's bearing and every pin is among the fits, measured like any other pair.
    pairs = {frozenset((f["a"], f["b"])) for f in good.fits}
    assert all(frozenset((j.parent, j.child)) in pairs for j in mech.joints_of(Mesh))
    for pin in mech.parts_of(Pin):
        assert all(frozenset((pin.id, q)) in pairs for q in pin.joins)
    ringed = [f for f in good.fits if "support" in f]
    # All wood round the shaft, but in a laminated bearing plate (the axle ends 0.5 mm inside: 5/6).
    laminated = {b.id for b in mech.parts_of(BearingPlate) if b.against}
    assert len(ringed) > 60 and min(f["support"] for f in ringed if f["b"] not in laminated) > 0.95
    assert min(f["support"] for f in ringed) >= RING_MIN_SHARE
    assert unrealised_joints(mech) == []


def test_a_mirrored_body_plate_fails(built):
    mech, inst, mans = built
    limb = mech.limb("right_leg")
    plate = next(i for i in inst if i.id == "right_leg/body_plate")
    # The old placement: z along the normal and y mirrored, on a left-handed limb frame.
    mirrored = _frames(limb, np.zeros((SAMPLES, 2)), np.zeros(SAMPLES), 0.0, None)
    assert not np.allclose(mirrored, plate.matrices)
    rep = _check(mech, _swap(inst, plate.id, matrices=mirrored), mans)
    assert not rep.ok
    assert any(u["b"] == plate.id and u["kind"] == "bearing" for u in rep.unsupported)


def test_a_gear_half_a_tooth_out_of_phase_fails(built):
    mech, inst, mans = built
    j = next(mech.joints_of(Mesh))
    gear = next(i for i in inst if i.id == j.child)
    half = math.pi / mech.part(j.child).teeth
    rep = _check(mech, _swap(inst, gear.id, matrices=_turned(gear.matrices, half)), mans)
    hit = [c for c in rep.collisions if {c.a, c.b} == {j.parent, j.child}]
    assert hit and hit[0].fit == "mesh" and hit[0].max_volume_mm3 > 0.5
    assert len(hit[0].angles_deg) == SAMPLES


def test_a_keyed_bar_whose_flat_disagrees_fails(built):
    mech, inst, mans = built
    bar = next(mech.parts_of(CrankBar))
    i = next(x for x in inst if x.id == bar.id)
    rep = _check(mech, _swap(inst, bar.id, matrices=_turned(i.matrices, math.radians(40))), mans)
    assert any({c.a, c.b} == {bar.id, bar.axle} and c.fit == "keyed" for c in rep.collisions)


def test_a_missing_pin_fails(built):
    mech, inst, mans = built
    pin = next(p for p in mech.parts_of(Pin) if p.fit == "pivot")
    lacking = mech.replace(parts=tuple(p for p in mech.parts if p.id != pin.id))
    rep = _check(lacking, [i for i, m in zip(inst, mans) if i.id != pin.id],
                 [m for i, m in zip(inst, mans) if i.id != pin.id])
    assert not rep.ok
    assert [u["joint"] for u in rep.unrealised] == ["fourbar"]
    assert pin.joins[1] in rep.unrealised[0]["why"]


def test_an_axle_too_short_for_its_stack_fails(built):
    mech, inst, mans = built
    ax = next(p for p in mech.parts_of(Axle) if p.limb == "left_leg" and p.id.endswith("pivot_J"))
    i = next(x for x in inst if x.id == ax.id)
    lo, hi = ax.z_mm
    short = axle_solid(float(ax.diameter_mm), (hi - lo) / 2)
    idx = [n for n, x in enumerate(inst) if x.id == ax.id][0]
    from cadgen.collide import _manifold

    mans2 = list(mans)
    mans2[idx] = _manifold(short)
    rep = _check(mech, _swap(inst, ax.id, solid=short), mans2)
    assert not rep.ok
    missing = {u["b"] for u in rep.unsupported if u["a"] == ax.id}
    assert missing and all(mech.part(b).z_mm[0] >= lo + (hi - lo) / 2 - 1e-6 for b in missing
                           if mech.get_part(b) is not None and mech.part(b).z_mm is not None)
