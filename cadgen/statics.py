"""Mass, centre of mass and crank torque over a turn (the paper's "self-standing" future work).

Each part's mass is its solid's volume times its material's density (``parts_catalog/materials.csv``:
the sheet's material for laser parts, steel for rods, pins and collars, aluminium for pulleys, rubber
for belts, brass for mitre gears). The centre of mass at each sampled crank angle comes from the placed
meshes' centroids; the torque the crank needs to lift the parts is the virtual work of gravity,
``tau(c) = sum_i m_i g dz_i/dc`` (z up), with a friction estimate on top: a constant share of the
peak gravity torque (``FRICTION_SHARE``), a rough figure for wood on steel at small loads, said so in the
report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from parts_catalog import Bearing, load_catalog

G = 9.81
FRICTION_SHARE = 0.3
# Material of stock parts by kind (laser parts take the sheet's material).
STOCK_MATERIAL = {"axle": "steel", "pin": "steel", "collar": "steel", "pulley": "aluminium", "belt": "rubber",
                  "bevel_pair": "brass", "tie_rod": "steel", "hex_nut": "steel", "washer": "steel",
                  "spacer": "nylon", "idler": "aluminium", "stud": "steel", "rubber_foot": "rubber", "roller": "steel"}
# (a spacer: a spacer washer; a sleeve cut from tube takes its stock's material)


@dataclass(frozen=True)
class Statics:
    """Mass, centre of mass and crank torque over a crank turn.

    Attributes:
        mass_kg: Total mass.
        masses_kg: Part id -> mass.
        angles_deg: The sampled crank angles.
        com_mm: Centre of mass at each angle, body axes (forward, left, up), ``(n, 3)``.
        torque_nmm: Crank torque against gravity at each angle (positive: the hand works), N mm.
        friction_nmm: The friction estimate added to the peak, N mm.
    """

    mass_kg: float
    masses_kg: dict[str, float]
    angles_deg: np.ndarray
    com_mm: np.ndarray
    torque_nmm: np.ndarray
    friction_nmm: float

    @property
    def peak_torque_nmm(self) -> float:
        """Largest torque the hand must give: gravity's peak plus friction."""
        return float(np.max(np.abs(self.torque_nmm)) + self.friction_nmm)

    def to_dict(self) -> dict[str, Any]:
        """Figures for ``--json`` (finite numbers only)."""
        lo, hi = self.com_mm.min(axis=0), self.com_mm.max(axis=0)
        return {"mass_kg": self.mass_kg, "com_range_mm": {"min": lo.tolist(), "max": hi.tolist()},
                "gravity_torque_nmm": {"min": float(self.torque_nmm.min()), "max": float(self.torque_nmm.max())},
                "friction_estimate_nmm": self.friction_nmm, "peak_crank_torque_nmm": self.peak_torque_nmm}


def statics(mech: Any, instances: list, manifolds: list, sheet_material: str, catalog: str | None = None
            ) -> Statics:
    """Mass, centre of mass and gravity torque of the placed parts over their sampled crank angles.

    Args:
        mech: The mechanism (its crank sense sets the torque's sign).
        instances: Parts with placements at evenly spaced crank angles over one turn.
        manifolds: Their meshes (``cadgen.collide.part_manifolds``), mm.
        sheet_material: The laser sheet's material.
        catalog: Catalogue folder (densities).
    """
    cat = load_catalog(catalog)
    dens = cat.densities
    n = instances[0].matrices.shape[0]
    masses: dict[str, float] = {}
    com = np.zeros((n, 3))
    total = 0.0
    centroids: dict[int, np.ndarray] = {}  # parts of one size share a mesh
    for inst, man in zip(instances, manifolds):
        part = mech.get_part(inst.id)
        laser = inst.kind == "body_plate" or (part is not None and part.source == "laser")
        if not laser and inst.kind not in STOCK_MATERIAL:  # a bought part weighed as plywood would go unseen
            raise KeyError(f"no material for {inst.kind} parts ({inst.id}): add it to STOCK_MATERIAL")
        material = sheet_material if laser else STOCK_MATERIAL[inst.kind]
        stock = cat.get(part.catalog_id) if part is not None and getattr(part, "catalog_id", None) else None
        if getattr(stock, "profile", None) == "tube" or isinstance(stock, Bearing):
            material = stock.material
        rho = dens.get(material)
        if rho is None:
            raise KeyError(f"materials.csv has no density for {material!r} ({inst.id})")
        vol = float(man.volume())  # mm^3
        m = vol * 1e-9 * rho  # kg
        masses[inst.id] = m
        if id(man) not in centroids:
            centroids[id(man)] = _centroid(man)
        w = np.einsum("nij,j->ni", inst.matrices, np.append(centroids[id(man)], 1.0))[:, :3]
        com += m * w
        total += m
    com /= max(total, 1e-12)
    angles = 2 * math.pi * np.arange(n) / n
    # Potential energy M g z_com (N mm with z in mm); torque = dE/dc, central differences on the periodic samples.
    energy = G * total * com[:, 2]
    d = (np.roll(energy, -1) - np.roll(energy, 1)) / (2 * (2 * math.pi / n))
    torque = d * float(mech.crank.sense)
    friction = FRICTION_SHARE * float(np.max(np.abs(torque)))
    return Statics(total, masses, np.degrees(angles), com, torque, friction)


def _centroid(man: Any) -> np.ndarray:
    """Volume centroid of a closed triangle mesh (divergence theorem over its tetrahedra from the origin)."""
    mesh = man.to_mesh()
    v = np.asarray(mesh.vert_properties, dtype=float)[:, :3]
    t = np.asarray(mesh.tri_verts, dtype=np.int64)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    tot = vol.sum()
    if abs(tot) < 1e-12:
        return v.mean(axis=0)
    return ((a + b + c) / 4.0 * vol[:, None]).sum(axis=0) / tot


def plot(st: Statics, path: Any) -> None:
    """statics.png: the centre of mass (forward and up) and the crank torque over a turn."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cadgen.outdir import write_atomic

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    a1.plot(st.angles_deg, st.com_mm[:, 0], label="forward")
    a1.plot(st.angles_deg, st.com_mm[:, 2], label="up")
    a1.set_xlabel("crank angle (deg)")
    a1.set_ylabel("centre of mass (mm, body axes)")
    a1.legend()
    a1.grid(True, alpha=0.3)
    a2.plot(st.angles_deg, st.torque_nmm, label="gravity")
    a2.axhline(st.peak_torque_nmm, color="red", lw=1, ls="--", label="peak incl. friction estimate")
    a2.set_xlabel("crank angle (deg)")
    a2.set_ylabel("crank torque (N mm)")
    a2.legend()
    a2.grid(True, alpha=0.3)
    fig.suptitle(f"{st.mass_kg * 1000:.0f} g; peak crank torque {st.peak_torque_nmm:.0f} N mm")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.15, top=0.86, wspace=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    write_atomic(path, buf.getvalue())
