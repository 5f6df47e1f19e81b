"""``cutlist.csv``: which rod cuts come from which stock rod.

Every axle of the assembly, the crank shaft included, is cut from catalogue rod stock of its diameter and
profile (a D-shaft where a part is keyed to it, threaded rod for the frame's tie rods and the idlers' studs, round
rod otherwise). Cuts are packed into stock lengths
first-fit decreasing, a saw kerf apart; a cut longer than every stock rod of its kind is refused.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any


from cadgen_base.errors import InfeasibleDesignError
from parts_catalog import Catalog

SAW_KERF_MM = 1.0
FIELDS = ("rod", "stock_id", "stock_length_mm", "cut", "length_mm", "profile")


@dataclass(frozen=True)
class Cut:
    """One axle to cut: its id, length, diameter and profile (``round`` or ``d_shaft``)."""

    axle: str
    length_mm: float
    diameter_mm: float
    profile: str


def axle_cuts(instances: list, d_shafts: set[str], sleeves: set[str] = frozenset()) -> list[Cut]:
    """Each axle's and spacer sleeve's cut, its length and diameter read off the solid (it runs along its own
    z). ``sleeves``: the spacers cut from tube stock (:func:`sleeve_ids`)."""
    out = []
    for i in instances:
        bb = i.solid.bounding_box()
        if i.id in sleeves:
            out.append(Cut(i.id, round(float(bb.max.Z - bb.min.Z), 1), round(float(bb.max.X - bb.min.X), 2), "tube"))
        if i.kind not in ("axle", "tie_rod", "stud") or not i.sections:
            continue
        profile = "threaded" if i.kind in ("tie_rod", "stud") else "d_shaft" if i.id in d_shafts else "round"
        out.append(Cut(i.id, round(float(bb.max.Z - bb.min.Z), 1), 2 * i.sections[0][2], profile))
    return out


def sleeve_ids(mech: Any, catalog: Catalog) -> set[str]:
    """The mechanism's spacers that are sleeves cut from tube stock (the others are bought washers)."""
    from solver.mechanism import Spacer

    return {p.id for p in mech.parts_of(Spacer) if getattr(catalog.get(p.catalog_id), "profile", "") == "tube"}


def cut_list(cuts: list[Cut], catalog: Catalog) -> list[dict]:
    """Rows of ``cutlist.csv``: rod number, its stock, and each cut from it (first-fit decreasing).

    Raises:
        InfeasibleDesignError: No stock rod of a cut's diameter and profile is long enough.
    """
    rows: list[dict] = []
    rod_no = 0
    kinds = sorted({(c.diameter_mm, c.profile) for c in cuts})
    for dia, profile in kinds:
        stock = sorted((a for a in catalog.axles if abs(a.diameter_mm - dia) < 1e-9 and a.profile == profile),
                       key=lambda a: a.stock_length_mm)
        mine = sorted((c for c in cuts if c.diameter_mm == dia and c.profile == profile),
                      key=lambda c: -c.length_mm)
        if not stock:
            raise InfeasibleDesignError(f"the catalogue has no {dia:g} mm {profile.replace('_', '-')} rod "
                                        f"(for {mine[0].axle})", field="axles.csv")
        longest = stock[-1]
        if mine[0].length_mm > longest.stock_length_mm:
            raise InfeasibleDesignError(f"{mine[0].axle} is {mine[0].length_mm:g} mm long; the longest {dia:g} mm "
                                        f"{profile.replace('_', '-')} stock is {longest.id} "
                                        f"({longest.stock_length_mm:g} mm)", field="axles.csv")
        rods: list[list[Cut]] = []
        for c in mine:
            for r in rods:
                if sum(x.length_mm + SAW_KERF_MM for x in r) + c.length_mm <= longest.stock_length_mm:
                    r.append(c)
                    break
            else:
                rods.append([c])
        for r in rods:
            rod_no += 1
            used = sum(x.length_mm for x in r) + SAW_KERF_MM * (len(r) - 1)
            # The shortest stock rod the cuts fit in.
            rod = next(a for a in stock if a.stock_length_mm >= used)
            rows += [{"rod": rod_no, "stock_id": rod.id, "stock_length_mm": rod.stock_length_mm, "cut": c.axle,
                      "length_mm": c.length_mm, "profile": profile} for c in r]
    return rows


def rods_needed(rows: list[dict]) -> dict[str, int]:
    """Stock rods to buy, by catalogue id."""
    seen: dict[int, str] = {row["rod"]: row["stock_id"] for row in rows}
    out: dict[str, int] = {}
    for sid in seen.values():
        out[sid] = out.get(sid, 0) + 1
    return out


def write_cut_list(rows: list[dict], path: Path) -> None:
    """Write the rows as CSV with a header."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(FIELDS))
        w.writeheader()
        w.writerows(rows)



