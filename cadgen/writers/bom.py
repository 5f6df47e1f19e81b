"""``bom.csv``: what to buy (stock parts by catalogue id, with quantities) and what to cut (laser parts).

Laser parts carry the short label engraved on them (``LL m1B`` for ``left_leg/m1/B``). Bought rows (stock
parts, rods, the sheets the laser parts are nested on) carry the catalogue's unit price and the row's cost
where the catalogue gives a price (its optional ``price_eur`` column); laser parts cost nothing beyond their
sheets.
"""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path
from typing import Any

from cadgen.fabrication import Fabrication
from cadgen.profiles import D_FLAT
from cadgen.writers import part_file_name
from cadgen.writers.dxf import short_label
from parts_catalog import load_catalog
from solver.mechanism import Mechanism, StockPart

FIELDS = ("item", "kind", "source", "catalog_id", "material", "thickness_mm", "quantity", "note", "label",
          "unit_price_eur", "cost_eur")


def bill_of_materials(mech: Mechanism, profiles: dict, fab: Fabrication) -> list[dict[str, Any]]:
    """Stock parts by catalogue id with quantities, laser parts by material, thickness and count."""
    cat = load_catalog(fab.catalog)
    sheet = mech.sheet
    stock: Counter = Counter()
    for p in mech.parts_of(StockPart):
        if p.catalog_id and getattr(cat.get(p.catalog_id), "profile", "") != "tube":  # sleeves: cutlist.csv
            stock[(p.kind, p.catalog_id)] += int(p.quantity)
    rows = []
    for (kind, cid), qty in sorted(stock.items()):
        rows.append({"item": cid, "kind": kind, "source": "catalog", "catalog_id": cid, "material": "",
                     "thickness_mm": "", "quantity": qty, "note": _describe(cat.get(cid)), "label": "",
                     **_price(cat.get(cid), qty)})
    for pid, prof in sorted(profiles.items()):
        rows.append({"item": pid, "kind": prof.kind, "source": "laser", "catalog_id": sheet.catalog_id,
                     "material": sheet.material, "thickness_mm": sheet.thickness_mm, "quantity": 1,
                     "note": f"parts/{part_file_name(pid)}.dxf", "label": short_label(pid),
                     "unit_price_eur": "", "cost_eur": ""})
    return rows


def rods_in_bom(rows: list[dict[str, Any]], rods: dict[str, int], cat: Any) -> list[dict[str, Any]]:
    """The rows with the axles replaced by the stock rods they are cut from (``cutlist.csv`` says which)."""
    out = [r for r in rows if r["kind"] not in ("axle", "tie_rod", "stud")]
    stock = [{"item": sid, "kind": "rod", "source": "catalog", "catalog_id": sid, "material": "", "thickness_mm": "",
              "quantity": n, "note": _describe(cat.get(sid)) + " (cuts: cutlist.csv)", "label": "",
              **_price(cat.get(sid), n)} for sid, n in sorted(rods.items())]
    return stock + out


def sheets_in_bom(rows: list[dict[str, Any]], sheet: Any, count: int) -> list[dict[str, Any]]:
    """The rows with the laser sheets the parts are nested on (``sheets/*.dxf``) as one bought row."""
    row = {"item": sheet.id, "kind": "sheet", "source": "catalog", "catalog_id": sheet.id, "material": sheet.material,
           "thickness_mm": sheet.thickness_mm, "quantity": count,
           "note": f"{sheet.material.replace('_', ' ')} sheet {sheet.width_mm:g} x {sheet.height_mm:g} mm "
                   "(the laser parts are nested on them: sheets/*.dxf)", "label": "", **_price(sheet, count)}
    return [row] + [r for r in rows if r["kind"] != "sheet"]


def total_cost(rows: list[dict[str, Any]]) -> tuple[float, list[str]]:
    """The bought rows' cost in EUR, and the items the catalogue has no price for."""
    cost, unpriced = 0.0, []
    for r in rows:
        if r["source"] != "catalog":
            continue
        if r.get("cost_eur") in ("", None):
            unpriced.append(r["item"])
        else:
            cost += float(r["cost_eur"])
    return cost, unpriced


def _price(rec: Any, quantity: int) -> dict[str, Any]:
    """``unit_price_eur`` and ``cost_eur`` of a bought row (empty where the catalogue gives no price)."""
    unit = getattr(rec, "price_eur", None)
    if unit is None:
        return {"unit_price_eur": "", "cost_eur": ""}
    return {"unit_price_eur": f"{unit:.2f}", "cost_eur": f"{unit * quantity:.2f}"}


def write_bom(rows: list[dict[str, Any]], path: Path) -> None:
    """Write the rows as CSV with a header."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(FIELDS))
        w.writeheader()
        w.writerows(rows)


def _describe(rec: Any) -> str:
    name = type(rec).__name__
    if name == "Pulley":
        return f"GT2 pulley {rec.teeth} teeth, bore {rec.bore_mm:g} mm"
    if name == "Belt":
        return f"GT2 closed belt {rec.pitch_length_mm:g} mm ({rec.teeth} teeth), {rec.width_mm:g} mm wide"
    if name == "Axle":
        depth = (1 - D_FLAT) * rec.diameter_mm / 2
        if rec.profile == "threaded":
            return f"steel threaded rod M{rec.diameter_mm:g} x {rec.stock_length_mm:g} mm"
        if rec.profile == "tube":
            return (f"{rec.material} tube {rec.diameter_mm:g} mm outside, {rec.bore_mm:g} mm bore x "
                    f"{rec.stock_length_mm:g} mm (cut into spacer sleeves)")
        shape = f"D-shaft (one flat, {depth:.2g} mm deep)" if rec.profile == "d_shaft" else "round rod"
        return f"steel {shape} {rec.diameter_mm:g} mm x {rec.stock_length_mm:g} mm"
    if name == "Collar":
        return f"shaft collar, bore {rec.bore_mm:g} mm, {rec.set_screw} set screw"
    if name == "Fastener":
        if rec.kind == "push_on_retainer":
            return (f"push-on retaining washer for a {rec.diameter_mm:g} mm shaft, {rec.head_diameter_mm:g} mm outside "
                    "(pressed on where a collar has no room; its teeth grip the rod)")
        if rec.kind == "thin_nut":
            return f"thin hex nut M{rec.diameter_mm:g}, {rec.length_mm:g} mm (DIN 439)"
        if rec.kind == "spacer_washer":
            return (f"nylon spacer washer for a {rec.diameter_mm:g} mm axle, {rec.head_diameter_mm:g} mm outside, "
                    f"{rec.length_mm:g} mm thick (between parts that turn against each other)")
        return (f"{rec.kind.replace('_', ' ')} {rec.diameter_mm:g} x {rec.length_mm:g} mm" +
                (" (glued: four-bar pivots sit in the crank or rocker, bonds lock a rocker to its link plate, or a fixed bone's plate to the plate under it)"
                 if rec.kind == "dowel_pin" else ""))
    if name == "Idler":
        return (f"GT2 toothed idler {rec.teeth} teeth with bearings, bore {rec.bore_mm:g} mm, for 6 mm belt "
                "(the belt's tensioner, on a stud in a slot)")
    if name == "Bearing":
        return (f"ball bearing {rec.id}, {rec.bore_mm:g} x {rec.outer_diameter_mm:g} x {rec.width_mm:g} mm "
                "(glued into a plate where no sleeve long enough fits: the axle's bushing)")
    if name == "BevelGear":
        return f"mitre gear m{rec.module_mm:g} {rec.teeth} teeth (quantity counts gears)"
    return ""
