"""How well the mechanism as built replays the mocap."""

from __future__ import annotations

import dataclasses

import numpy as np

from solver.mechanism.model import BoneFidelity, Mechanism
from solver.motion import MotionFit


def final_fidelity(mech: Mechanism, fit: MotionFit) -> dict[str, dict[str, float]]:
    """Bone RMS error (deg) of the final mechanism, simulated from the model.

    The mechanism holds what will be built: whole tooth counts, stock pulley
    ratios, bars cut to 0.01 mm. Its links, propagated from the crank by
    :func:`solver.kinematics.simulate`, are compared with the mocap angles.
    """
    from solver.kinematics import simulate

    n = fit.samples
    crank = 2 * np.pi * np.arange(n + 1) / n
    poses = simulate(mech, crank)
    out: dict[str, dict[str, float]] = {}
    for cf in fit.chains:
        l1 = poses.link_angle[f"{cf.name}/l1"]
        l2 = poses.link_angle[f"{cf.name}/l2"]
        res = {}
        for bone, model in zip(cf.bones, (l1, l2 - l1)):
            if bone.module is None:
                res[bone.name] = bone.rms_deg
                continue
            err = np.angle(np.exp(1j * (bone.target - model)))[:-1]
            res[bone.name] = float(np.degrees(np.sqrt(np.mean(err**2))))
        out[cf.name] = res
    return out


def attach_fidelity(mech: Mechanism, fit: MotionFit, final: dict[str, dict[str, float]]) -> Mechanism:
    """The mechanism with each bone's fidelity (fit and as built) recorded in its limb."""
    limbs = []
    for limb in mech.limbs:
        cf = fit.chain(limb.name)
        fid = {b.name: BoneFidelity(range_deg=b.range_deg, fixed=b.fixed, rms_deg=b.rms_deg, max_deg=b.max_deg,
                                    rms_final_deg=final[cf.name][b.name]) for b in cf.bones}
        limbs.append(dataclasses.replace(limb, fidelity=fid))
    return mech.replace(limbs=tuple(limbs))
