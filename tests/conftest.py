"""Shared fixtures: the shipped CMU clips and synthetic BVH text."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

# The tests run two at a time on two cores (pytest-xdist), so a pool of fit processes per solve would only add
# its start (3 s of CPU per solve of the walker). The tests of the pool itself ask for it.
os.environ.setdefault("CADGEN_FIT_WORKERS", "1")

ROOT = Path(__file__).resolve().parent.parent
CLIPS = ROOT / "examples" / "clips"
CLIP_NAMES = ("07_01", "002_01", "09_01", "23_15", "005_03")


@pytest.fixture(scope="session")
def clips_dir() -> Path:
    return CLIPS


@pytest.fixture(scope="session")
def walker_solution():
    """The shipped walker example solved once per test process (``cadgen.solve``): analysis to mechanism."""
    from cadgen.api import solve

    return solve(ROOT / "examples" / "walker" / "design.json")


FRAMED_SAMPLES = 6  # crank angles of the framed walker's solids for the planted-defect tests
CHECK_SAMPLES = 24  # and for the collision-check tests (the frame is planned on these)


@pytest.fixture(scope="session")
def framed_walker_24(walker_solution):
    """The walker's solids with its frame and stand, as ``cadgen build`` makes them, at 24 crank angles.

    Returns ``(mechanism, instances, meshes, plan)``, the angles evenly over a turn from 0; made once per test
    process and shared by every test that checks the walker as built.
    """
    import math

    from cadgen.cad import Fabrication, part_instances
    from cadgen.collide import part_manifolds
    from cadgen.frame import apply_frame
    from solver.kinematics import simulate

    fab = Fabrication()
    mech = walker_solution.mechanism
    poses = simulate(mech, 2 * math.pi * np.arange(CHECK_SAMPLES) / CHECK_SAMPLES)
    inst = part_instances(mech, fab, poses)
    return apply_frame(mech, fab, inst, part_manifolds(inst), poses)


@pytest.fixture(scope="session")
def framed_walker(framed_walker_24):
    """:func:`framed_walker_24` at :data:`FRAMED_SAMPLES` of its angles (every fourth)."""
    import dataclasses

    mech, inst, mans, plan = framed_walker_24
    step = CHECK_SAMPLES // FRAMED_SAMPLES
    return mech, [dataclasses.replace(i, matrices=i.matrices[::step]) for i in inst], mans, plan


def one_limb(mech, limb: str = "left_leg"):
    """The mechanism cut down to one limb and the crank: a whole, small machine for tests of the plumbing."""
    from cadgen.frame import FRAME_PARTS

    parts = tuple(p for p in mech.parts if p.limb in (None, limb) and not isinstance(p, FRAME_PARTS))
    ids = {p.id for p in parts}
    links = tuple(lk for lk in mech.links if getattr(lk, "limb", None) in (None, limb))
    ends = ids | {lk.id for lk in links} | {"crank"}
    joints = tuple(j for j in mech.joints if j.parent in ends and j.child in ends)
    return mech.replace(limbs=tuple(lb for lb in mech.limbs if lb.name == limb), parts=parts, links=links,
                        joints=joints)


def own_extent(mech, lb):
    """A limb's stack along its normal without its mitre pair and output axle (which reach to the crank)."""
    bevel = mech.part(f"{lb.name}/drive/bevel_pair")
    own = [float(z) for p in mech.parts if p.limb == lb.name and p.z_mm is not None
           and p.id not in (bevel.id, bevel.axle) for z in p.z_mm]
    return min(own), max(own)


def put_back(mech, lb, onto):
    """``mech`` with bevel limb ``lb`` moved back along its normal into ``onto``'s plane, its mitre pair and
    output axle along (the axle keeps its far end on the crank shaft): two stacked limbs planted in one."""
    import dataclasses

    import numpy as np

    k = int(np.argmax(np.abs(np.asarray(lb.normal, dtype=float))))
    back = lb.origin_mm[k] - onto.origin_mm[k]
    o = list(lb.origin_mm)
    o[k] = onto.origin_mm[k]
    out = mech.replace_limb(dataclasses.replace(lb, origin_mm=tuple(o)))
    bevel = out.part(f"{lb.name}/drive/bevel_pair")
    axle = out.part(bevel.axle)
    out = out.replace_part(dataclasses.replace(bevel, shaft_z_mm=bevel.shaft_z_mm + back,
                                               z_mm=tuple(z + back for z in bevel.z_mm)))
    return out.replace_part(dataclasses.replace(axle, z_mm=(axle.z_mm[0] + back, axle.z_mm[1])))


def clip_path(name: str) -> Path:
    return CLIPS / f"{name}.bvh"


def synthetic_walker(
    period_s: float = 1.0,
    fps: float = 60.0,
    cycles: float = 3.0,
    thigh_amp_deg: float = 30.0,
    knee_amp_deg: float = 25.0,
    arm_amp_deg: float = 20.0,
    tpose_frame: bool = True,
    names: dict[str, str] | None = None,
) -> str:
    """A Y-up stick figure walking in place, with known sinusoidal joint angles.

    Legs and arms swing about the X axis (left = +X, forward = +Z, so the
    sagittal plane is Y-Z). The thigh swings ``thigh_amp_deg * sin``, the knee
    bends ``knee_amp_deg * (1 - cos)``, the shoulders swing opposite to the
    thighs with ``arm_amp_deg``, the elbows stay bent by a constant 15 degrees (fixed bones). Frame 0 is a T-pose
    when ``tpose_frame``. The hands bend a little at the wrist: a hand in line
    with the forearm at every frame cannot be told from a longer forearm.
    """
    n = {k: k for k in ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot",
                        "Spine", "Neck", "LeftArm", "LeftForeArm", "LeftHand", "RightArm", "RightForeArm",
                        "RightHand")}
    n.update(names or {})

    def j(name: str, off: str, body: str, indent: str) -> str:
        return (f"{indent}JOINT {n[name]}\n{indent}{{\n{indent}\tOFFSET {off}\n"
                f"{indent}\tCHANNELS 3 Zrotation Xrotation Yrotation\n{body}{indent}}}\n")

    def end(off: str, indent: str) -> str:
        return f"{indent}End Site\n{indent}{{\n{indent}\tOFFSET {off}\n{indent}}}\n"

    def leg(side: str, x: float) -> str:
        return j(f"{side}UpLeg", f"{x} -1 0",
                 j(f"{side}Leg", "0 -4 0", j(f"{side}Foot", "0 -4 0", end("0 -0.5 1.5", "\t\t\t\t"), "\t\t\t"),
                   "\t\t"), "\t")

    def arm(side: str, x: float) -> str:
        return j(f"{side}Arm", f"{x} 0 0",
                 j(f"{side}ForeArm", "0 -3 0", j(f"{side}Hand", "0 -3 0", end("0 -1 0.3", "\t\t\t\t\t"), "\t\t\t\t"),
                   "\t\t\t"), "\t\t")

    spine = j("Spine", "0 1 0", j("Neck", "0 5 0", end("0 1.5 0", "\t\t\t") + arm("Left", 1.8) + arm("Right", -1.8),
                                  "\t\t"), "\t")
    hier = ("HIERARCHY\nROOT " + n["Hips"] + "\n{\n\tOFFSET 0 0 0\n"
            "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
            + leg("Left", 1.0) + leg("Right", -1.0) + spine + "}\n")
    order = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot", "Spine", "Neck",
             "LeftArm", "LeftForeArm", "LeftHand", "RightArm", "RightForeArm", "RightHand"]
    n_frames = int(round(cycles * period_s * fps)) + 1
    t = np.arange(n_frames) / fps
    w = 2 * np.pi * t / period_s
    rows = []
    for k in range(n_frames):
        ang = dict.fromkeys(order, 0.0)
        # Positive X rotation swings a hanging bone (-Y) towards -Z (backward).
        ang["LeftUpLeg"] = thigh_amp_deg * np.sin(w[k])
        ang["RightUpLeg"] = -thigh_amp_deg * np.sin(w[k])
        ang["LeftLeg"] = -knee_amp_deg * (1 - np.cos(w[k]))
        ang["RightLeg"] = -knee_amp_deg * (1 + np.cos(w[k]))
        ang["LeftArm"] = -arm_amp_deg * np.sin(w[k])
        ang["RightArm"] = arm_amp_deg * np.sin(w[k])
        ang["LeftForeArm"] = ang["RightForeArm"] = -15.0  # a constant bend: fixed, but not in line
        vals = [0.0, 9.0, 0.3 * k / fps]  # root position: walks slowly forward
        for name in order:
            vals += [0.0, ang[name], 0.0]
            if name == "Hips":
                vals = vals[:3] + [0.0, 0.0, 0.0]
        rows.append(vals)
    if tpose_frame:
        tp = [0.0, 9.0, 0.0] + [0.0] * (3 * len(order))
        # Arms out sideways: rotate the upper arms 90 deg about Z.
        for side, sign in (("LeftArm", 1), ("RightArm", -1)):
            tp[3 + 3 * order.index(side)] = sign * 90.0
        rows[0] = tp
    motion = "\n".join(" ".join(f"{v:.6f}" for v in r) for r in rows)
    return hier + f"MOTION\nFrames: {n_frames}\nFrame Time: {1.0 / fps:.8f}\n{motion}\n"


def child_pids(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (read from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def process_alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie does not count)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"
