"""``report.md``: the build's figures in one readable page (renders on GitHub and in editors)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from solver.mechanism import Bar, Belt, Mechanism, Mesh, SpurGear
from solver.mechanism.codesign import ROOT


def write_report_md(path: Path, mech: Mechanism, fig: dict[str, Any], bom: list[dict[str, Any]], sheets: list,
                    summary: dict[str, Any]) -> None:
    """Write ``report.md``."""
    path.write_text(report_markdown(mech, fig, bom, sheets, summary))


def report_markdown(mech: Mechanism, fig: dict[str, Any], bom: list[dict[str, Any]], sheets: list,
                    summary: dict[str, Any]) -> str:
    """The report's text: pictures, fidelity, layout, gears, BOM, sheets, timings, collisions."""
    lines = [f"# {mech.name}: build report", ""]
    if fig.get("guide"):
        lines += [f"To build it: [guide.html](guide.html), the assembly guide ({fig['guide']['steps']} steps, "
                  "shopping list, cutting notes).", ""]
    if "assembly.png" in fig.get("visuals", []):
        lines += ["The assembly at crank angle 0. To see it move, open [viewer.html](viewer.html) in a browser "
                  "(drag to turn, slider for the crank); `assembly.glb` opens in any glTF viewer, "
                  "`assembly.step` in FreeCAD.", "", "![assembly](assembly.png)", ""]
    if "preview.gif" in fig.get("visuals", []):
        lines += ["Mocap (grey) against the automaton (red), per limb in its plane, over one crank turn:", "",
                  "![preview](preview.gif)", ""]
    if summary.get("chains"):
        lines += ["## Fidelity (mocap vs mechanism, degrees, over one cycle)", "",
                  "| limb | bone | range | RMS (fit) | max | RMS (built) | m | outside harmonic 1 |",
                  "|---|---|---|---|---|---|---|---|"]
        for ch in summary["chains"]:
            for b in ch["bones"]:
                out = f"{b['outside_h1']:.0%}" if "outside_h1" in b else ""
                if b["fixed"]:
                    lines.append(f"| {ch['name']} | {b['name']} | {b['range_deg']:.1f} | fixed | | | | {out} |")
                else:
                    lines.append(f"| {ch['name']} | {b['name']} | {b['range_deg']:.1f} | {b['rms_deg']:.2f} | "
                                 f"{b['max_deg']:.1f} | {b.get('rms_final_deg', float('nan')):.2f} | "
                                 f"{b['module']['turns']:+d} | {out} |")
        lines += ["", "Outside harmonic 1: the share of the bone angle's variance in harmonics 2 and up (a knee "
                  "that flexes twice per stride). One four-bar makes a nearly single-harmonic swing, so the bones "
                  "with a large share are the ones it replays worst; `cadgen analyze` shows each joint's "
                  "harmonics and what one four-bar can reach at best.", ""]
        cams = [(lb.name, bone, c) for lb in mech.limbs for bone, c in (lb.cams or {}).items()]
        if cams:
            lines += ["### Cam modules", "", "Where one four-bar left much error and a cam's saving is worth its "
                      "parts (`fit.parts_per_degree`), the joint has a cam module instead: a closed track turning "
                      "with gear A, a follower on its own axle with the roller, its gear driving the knee gear.", "",
                      "| limb | bone | RMS four-bar | RMS cam (built above) | gears D : A, knee : follower | arm mm | "
                      "track radius mm | pressure angle deg | parts added |", "|---|---|---|---|---|---|---|---|---|"]
            for limb, bone, c in cams:
                lines.append(f"| {limb} | {bone} | {c.fourbar_rms_deg:.2f} | {c.rms_deg:.2f} | "
                             f"{c.teeth_d} : {c.teeth_a}, "
                             f"{c.teeth_k} : {c.teeth_f} | {c.arm_mm:.0f} | {c.radius_mm:.1f} | "
                             f"{c.max_pressure_deg:.0f} | {c.parts_added} |")
            lines.append("")
        co = summary.get("codesign")
        if co and co["status"] != "off":
            lines += ["### Joint motion and layout optimisation", "",
                      "The design judged as built, fit and layout together: E = the layout's energy (proportions, "
                      "symmetry, belt slack, size) + "
                      f"{co['motion_weight']:g} (`fit.motion_weight`) x (the moving bones' RMS errors as built, "
                      "summed, deg + the cams' parts / `fit.parts_per_degree`). Round 0 is the sequential design; "
                      "a later round gives the layout a longer link (or a root gear further from its joint) where a cam "
                      "module had no room, and is kept "
                      "when E falls.", "",
                      "| round | links floored | scale mm/unit | cams | RMS median / worst / sum deg | layout energy "
                      "| E | kept |", "|---|---|---|---|---|---|---|---|"]
            for r in co["rounds"]:
                floors = ", ".join(f"{k[:-len(ROOT)]} D_1 to J_1 >= {v:.0f} mm" if k.endswith(ROOT) else
                                   f"{k} link 1 >= {v:.0f} mm" for k, v in r["link_floor_mm"].items()) or "-"
                lines.append(f"| {r['round']} | {floors} | {r['scale_mm']:.2f} | {', '.join(r['cams']) or '-'} | "
                             f"{r['median_deg']:.2f} / {r['worst_deg']:.2f} / {r['rms_sum_deg']:.1f} | "
                             f"{r['layout_energy']:.1f} | {r['objective']:.1f} | {'yes' if r['kept'] else 'no'} |")
            lines += ["", f"Gain: E fell by {co['gain']:.1f} ({co['time_s']:.1f} s)." if co["gain"] > 0 else
                      ("Nothing to try: no cam module that lacked room found it on a link up to twice as long "
                       "(or a root gear D_1 twice as far out)." if len(co["rounds"]) == 1 else
                       "No later round lowered E: the sequential design is built."), ""]
        for v in fig.get("visuals", []):
            if v.startswith("fidelity/"):
                lines.append(f"![{v}]({v})")
        lines.append("")
    sheet = mech.sheet
    lines += ["## Layout", "", f"Scale {mech.layout.scale_mm:.2f} mm per mocap unit; sheet "
              f"{sheet.catalog_id} ({sheet.material}, {sheet.thickness_mm:g} mm).", "",
              "| part | kind | size |", "|---|---|---|"]
    for p in mech.parts:
        if isinstance(p, SpurGear):
            lines.append(f"| {p.id} | gear | {p.teeth} teeth, module {p.module_mm:g} |")
        elif isinstance(p, Bar):
            lines.append(f"| {p.id} | {p.kind} | {p.length_mm:.2f} mm |")
        elif isinstance(p, Belt):
            lines.append(f"| {p.id} | belt | {p.catalog_id}, span {p.center_mm:.1f} mm, "
                         f"slack {p.slack_teeth:.2f} teeth |")
    lines += ["", "## Gear pairs", "", "| pair | teeth | centre mm | centre error mm | contact ratio |",
              "|---|---|---|---|---|"]
    for g in fig["gear_pairs"]:
        lines.append(f"| {g['pair']} | {g['teeth'][0]}/{g['teeth'][1]} | {g['center_mm']:.3f} | "
                     f"{g['center_error_mm']:.2e} | {g['contact_ratio']:.3f} |")
    st = fig.get("statics")
    if st:
        lines += ["", "## Mass and crank torque", "",
                  f"Mass {st['mass_kg'] * 1000:.0f} g (volumes of the solids times the densities in "
                  "`parts_catalog/materials.csv`). Centre of mass over a turn, body axes (forward, left, up): "
                  + " to ".join("(" + ", ".join(f"{v:.0f}" for v in st["com_range_mm"][k]) + ") mm"
                                for k in ("min", "max")) + ".",
                  f"Crank torque against gravity {st['gravity_torque_nmm']['min']:.0f} to "
                  f"{st['gravity_torque_nmm']['max']:.0f} N mm; with a friction estimate "
                  f"({st['friction_estimate_nmm']:.0f} N mm, 30 % of gravity's peak: a rough figure) the hand "
                  f"must give at most {st['peak_crank_torque_nmm']:.0f} N mm.", "", "![statics](statics.png)"]
    roots = [p.id for p in mech.parts_of(SpurGear) if p.id.endswith("/D")]
    if roots:
        lines += ["", "## Timing (setting the limbs' phases)", "",
                  "Every gear carries engraved timing marks. Turn the crank handle to point forward (crank angle "
                  "0, as the STEP shows it). With the pulleys' set screws loose, turn each module's gear D "
                  f"({', '.join(f'`{r}`' for r in roots)}), the root module's first, until its arrow points "
                  "straight up, and tighten the set screw of the pulley on its axle. Mesh every pair of gears "
                  f"({len(list(mech.joints_of(Mesh)))} pairs) with their plain marks facing each other. "
                  "`guide.html` walks through it."]
    fr = fig.get("frame")
    if fr:
        lines += ["", "## Frame and stand", ""]
        if fr["rods"]:
            lines.append(f"Body plates of {', '.join(fr['plates'])} joined by {len(fr['rods'])} M4 tie rods "
                         "(a washer and nut on each face of each plate; `cutlist.csv` gives their lengths).")
        if fr["feet"]:
            lines.append(f"The plates of {', '.join(fr['feet'])} stand by two tabs each in the slots of the base "
                         "(`frame/base`); glue the tabs.")
        if fr.get("braced"):
            lines.append(f"The body plate and the bearing plate of {', '.join(fr['braced'])}, each on a foot of "
                         "its own, are tied to each other by two M4 tie rods (`frame/<limb>_brace_1`, `_2`; a "
                         "washer and nut on each face of each plate), as far apart as the arm's sweep allows: "
                         "the pair stands square instead of swaying on its tabs.")
        if fr.get("stands") is not None:
            lines.append("The centre of mass stays over the base all through the turn." if fr["stands"] else
                         "**The centre of mass leaves the base's footprint during the turn: weigh the base down "
                         "or screw it to a board.**")
        if fr.get("bearings"):
            lines.append(f"{len(fr['bearings'])} body axles turn in two plates (the body plate and a bearing "
                         "plate beyond the inner end of the limb's stack: a leg's on the tie rods, a coronal arm's on "
                         "a foot of its own, a transverse arm's on its posts or its mitre bracket): "
                         + ", ".join(f"`{a}`" for a in fr["bearings"]) + ".")
        if fr.get("bushed"):
            lines.append(f"{len(fr['bushed'])} axles reach no second plate and turn in a bushing instead (a "
                         "sleeve of tube stock glued into the plate that carries them, a body plate or a link "
                         "plate, standing out of its face, the collar against its end; where no sleeve long "
                         "enough to hold the rod upright fits, a ball bearing glued into the plate): "
                         + ", ".join(f"`{a}`" for a in fr["bushed"]) + ".")
        if fr.get("single"):
            lines.append(f"{len(fr['single'])} body axles have their body plate as their only bearing (the "
                         "way to a second plate is not clear of the parts beside them): "
                         + ", ".join(f"`{a}`" for a in fr["single"]) + ".")
        lines += [f"- {n}" for n in fr["notes"]]
    ten = fig.get("tension")
    if ten and ten["belts"]:
        lines += ["", "## Belt tension", "",
                  "Each belt is a catalogue length longer than the path round its two pulleys; a toothed idler "
                  "inside its loop, on a stud clamped in a slot of the body plate, pushes one span out until the "
                  "belt is taut. Backed off to the slot's inner end, the belt has slack to go on; pushed to the "
                  "outer end, it is taken up past its length (tolerance, stretch).", "",
                  "| belt | stock | idler | slot mm | slack at the inner end mm | take-up at the outer end mm | "
                  "wrap on its smaller pulley deg |", "|---|---|---|---|---|---|---|"]
        for r in ten["belts"]:
            if r["idler"] is None:
                lines.append(f"| `{r['belt']}` | {r['catalog_id']} | none: no room beside it | | | | |")
            else:
                lines.append(f"| `{r['belt']}` | {r['catalog_id']} | `{r['idler']}` | {r['slot_mm']:.1f} | "
                             f"{r['slack_mm']:.1f} | {r['take_up_mm']:.1f} | {r['wrap_deg']:.0f} |")
    mat = fig.get("material")
    if mat:
        lines += ["", "## Strength in the sheet", ""]
        if mat["thinnest_wall_mm"] is not None:
            lines.append(f"Thinnest wood round a hole: {mat['thinnest_wall_mm']:.2f} mm ({mat['thinnest_wall_part']}).")
        if mat["smallest_tooth_tip_mm"] is not None:
            lines.append(f"Smallest gear tooth tip: {mat['smallest_tooth_tip_mm']:.2f} mm "
                         f"({mat['smallest_tooth_tip_gear']}).")
    lines += ["", "## Bill of materials", "", "| item | label | kind | source | quantity | cost EUR | note |",
              "|---|---|---|---|---|---|---|"]
    for r in bom:
        lines.append(f"| {r['item']} | {r.get('label', '')} | {r['kind']} | {r['source']} | {r['quantity']} | "
                     f"{r.get('cost_eur', '')} | {r['note']} |")
    cost = fig.get("cost")
    if cost:
        lines += ["", f"Bought items at the catalogue's prices: {cost['eur']:.2f} EUR"
                  + (f" (no price for {', '.join(cost['unpriced'])})" if cost["unpriced"] else "")
                  + ". The prices are typical hobby-shop figures, not quotes (`parts_catalog/README.md`)."]
    lines += ["", f"## Sheets ({len(sheets)})", ""]
    for sh in sheets:
        lines.append(f"![sheet {sh.index + 1}](sheets/sheet_{sh.index + 1}.png)")
    lines += ["", "## Timings", "", "DXF/sheets and the preview run in a second process beside the solids; the STEP "
              "in a third beside the meshes, picture and check.", ""] + [f"- {k}: {v:.2f} s" for k, v in fig["timings"].items()]
    col = fig.get("collision")
    lines += ["", "## Collisions", ""]
    if col is None:
        lines.append("Not checked in this build (run `cadgen check` on this folder).")
    else:
        state = "none" if col["collisions"] == 0 else f"**{col['collisions']} colliding pairs**"
        closest = col.get("closest")
        where = "" if not closest else f" ({closest['a']} / {closest['b']}, " + (
            "fixed to each other)" if closest.get("fixed_relative") else f"at crank angle {closest['angle_deg']:.0f} deg)")
        from cadgen.collide import clearance_text

        close = col.get("too_close", 0)
        lines += [f"At {col['samples']} crank angles: {state}; "
                  + (f"**{close} pairs closer than {col['clearance_mm']:g} mm**" if close else
                     f"every pair in relative motion at least {col.get('clearance_mm', 1.0):g} mm apart")
                  + "; smallest clearance "
                  f"{clearance_text(col['min_clearance_mm'], col.get('measured_to_mm', float('inf')))}{where}. "
                  "Details: [collision.md](collision.md).", "",
                  "![clearance over the crank angle](collision.png)"]
        lines += [f"- {a} x {b}" for a, b in col["pairs"]]
    return "\n".join(lines) + "\n"
