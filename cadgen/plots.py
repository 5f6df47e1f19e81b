"""Plots people look at instead of tables (matplotlib, no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from solver.analysis import MotionAnalysis  # noqa: E402
from solver.motion import ChainFit  # noqa: E402


def plot_bone_angles(analysis: MotionAnalysis, path: str | Path) -> Path:
    """One panel per limb: each bone's angle over the motion cycle.

    Args:
        analysis: The analysis to plot.
        path: PNG file to write (its folder is created).

    Returns:
        The written path.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    cyc = analysis.cycle
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, chain in zip(axes.ravel(), analysis.chains):
        for bone, colour in zip(chain.bones, ("tab:blue", "tab:orange")):
            t = np.arange(bone.angles.size) * analysis.frame_time
            label = f"{bone.name} ({bone.joint}): {bone.range_deg:.0f} deg"
            style = "--" if bone.fixed else "-"
            ax.plot(t, np.degrees(bone.angles), style, color=colour, label=label + (" fixed" if bone.fixed else ""))
        ax.set_title(f"{chain.name}: {chain.plane} plane, Mp {chain.mp:.1f}")
        ax.set_ylabel("angle to parent (deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    for ax in axes[1]:
        ax.set_xlabel("time in cycle (s)")
    name = Path(analysis.clip).name
    fig.suptitle(
        f"{name}: cycle frames {cyc.start}-{cyc.end} ({cyc.period_s:.3f} s, {cyc.source}), "
        f"closure {cyc.closure_deg:.1f} deg, clip Mp {analysis.mp:.1f}"
    )
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_chain_fit(chain: ChainFit, period_s: float, path: str | Path, dpi: int = 110,
                   built: dict[str, np.ndarray] | None = None, cams: frozenset[str] = frozenset()) -> Path:
    """Mocap against mechanism angle for each bone of one limb, with the error.

    Args:
        chain: The limb's fit.
        period_s: Cycle duration (the x axis is seconds in the cycle).
        path: PNG file to write.
        dpi: Resolution.
        built: Per bone the angle of the mechanism as built (simulated from the crank), plotted instead of the
            fit's where given.
        cams: Bones driven by a cam module (the title says so and gives the four-bar's figure beside).

    Returns:
        The written path.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(len(chain.bones), 1, figsize=(8, 3.2 * len(chain.bones)), sharex=True, squeeze=False)
    for ax, bone in zip(axes[:, 0], chain.bones):
        n = bone.target.size
        t = np.linspace(0, period_s, n)
        mocap = np.degrees(bone.target)
        as_built = (built or {}).get(bone.name) if bone.module else None
        mech = np.degrees(bone.fitted if as_built is None else as_built)
        ax.plot(t, mocap, color="black", lw=2, label="mocap")
        ax.plot(t, mech, color="tab:red", lw=1.5, label=("fixed (no module)" if not bone.module else
                                                         "cam module, as built" if bone.name in cams else
                                                         "mechanism"))
        if bone.name in cams:
            ax.plot(t, np.degrees(bone.fitted), color="tab:blue", lw=1, ls="--", label="four-bar alone")
        ax.fill_between(t, mocap, mech, color="tab:red", alpha=0.15, label="error")
        turns = "" if not bone.module or bone.name in cams else f", m = {bone.module.turns:+d}"
        err = np.degrees(np.angle(np.exp(1j * (bone.target - np.radians(mech)))))[:-1]
        rms, worst = float(np.sqrt(np.mean(err ** 2))), float(np.abs(err).max())
        what = f"cam: RMS {rms:.1f} deg, max {worst:.1f} deg (four-bar {bone.rms_deg:.1f})" if bone.name in cams else \
            f"RMS {rms:.1f} deg, max {worst:.1f} deg" if as_built is not None else \
            f"RMS {bone.rms_deg:.1f} deg, max {bone.max_deg:.1f} deg"
        ax.set_title(f"{chain.name} {bone.name} ({bone.joint}): range {bone.range_deg:.0f} deg, {what}{turns}",
                     fontsize=10)
        ax.set_ylabel("angle to parent (deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")  # "best" searches the data: slow, and the build makes many
    axes[-1, 0].set_xlabel("time in cycle (s); one cycle = one hand-crank turn")
    # Fixed margins (inches) instead of tight_layout, which draws the whole figure once more to measure it.
    h = 3.2 * len(chain.bones)
    fig.subplots_adjust(left=0.9 / 8, right=1 - 0.15 / 8, bottom=0.55 / h, top=1 - 0.35 / h, hspace=0.75 / 3.2)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
