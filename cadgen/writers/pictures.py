"""The pictures: ``assembly.png`` (the solids at one crank angle), ``preview.gif`` and ``fidelity/*.png``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from solver.mechanism import Mechanism


def write_assembly_png(instances: list, manifolds: list, path: Path, title: str, pose: int = 0) -> None:
    """Draw the placed parts' meshes at sampled pose ``pose`` (numpy z-buffer, no display needed)."""
    from cadgen.render import assembly_meshes, render_png

    render_png(assembly_meshes(instances, manifolds, pose), path, title=title)


def write_motion(mech: Mechanism, fit: Any, folder: Path) -> list[str]:
    """``preview.gif`` (mocap against the mechanism per limb) and one ``fidelity/<limb>.png`` per limb.

    Returns:
        The files written, relative to ``folder``.
    """
    from cadgen.plots import plot_chain_fit
    from cadgen.writers.preview import write_preview

    targets = {c.name: (c.bones[0].target, c.bones[1].target) for c in fit.chains}
    write_preview(mech, targets, folder / "preview.gif", frames=18, fps=6)
    visuals = ["preview.gif"]
    import numpy as np

    from solver.kinematics import simulate

    # The bones as built: the whole mechanism simulated from the crank (cam modules where chosen).
    poses = simulate(mech, 2 * np.pi * np.arange(fit.samples + 1) / fit.samples)
    for c in fit.chains:
        l1, l2 = poses.link_angle[f"{c.name}/l1"], poses.link_angle[f"{c.name}/l2"]
        # Each near its target (a link's angle is known up to whole turns).
        built = {b.name: b.target + np.angle(np.exp(1j * (a - b.target))) for b, a in zip(c.bones, (l1, l2 - l1))}
        cams = frozenset(mech.limb(c.name).cams or ())
        plot_chain_fit(c, fit.period_s, folder / "fidelity" / f"{c.name}.png", dpi=80, built=built, cams=cams)
        visuals.append(f"fidelity/{c.name}.png")
    return visuals
