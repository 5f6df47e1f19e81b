"""The laser files: one DXF per part (``parts/``) and the parts nested on sheets (``sheets/``, with PNGs)."""

from __future__ import annotations

from pathlib import Path

from cadgen.fabrication import Fabrication
from cadgen.profiles import Profile
from cadgen.writers import part_file_name
from cadgen.writers.dxf import (
    SheetLayout, fabrication_notes, nest, render_sheet, sheet_drawing, write_part, write_sheet)


def write_laser(profiles: dict[str, Profile], sheet_w: float, sheet_h: float, fab: Fabrication,
                folder: Path, gap_mm: float = 3.0, material: str | None = None,
                thickness_mm: float | None = None) -> list[SheetLayout]:
    """Write ``parts/*.dxf`` and ``sheets/sheet_N.dxf`` + ``.png`` into ``folder``; return the sheets.

    Every file's header says the material, that the kerf is already applied, and the layers' meaning.
    """
    notes = fabrication_notes(fab.kerf_mm, material, thickness_mm)
    (folder / "parts").mkdir()
    (folder / "sheets").mkdir()
    for pid, prof in profiles.items():
        write_part(prof, folder / "parts" / f"{part_file_name(pid)}.dxf", fab.kerf_mm, fab.clearance_mm, notes)
    sheets = nest(list(profiles.values()), sheet_w, sheet_h, gap_mm, fab.kerf_mm, fab.clearance_mm)
    for sh in sheets:
        p = folder / "sheets" / f"sheet_{sh.index + 1}.dxf"
        drawing = sheet_drawing(sh, profiles, fab.kerf_mm, fab.clearance_mm)
        write_sheet(sh, profiles, p, fab.kerf_mm, fab.clearance_mm, drawing, notes)
        render_sheet(drawing, p.with_suffix(".png"), sh.width, sh.height, p.name)
    return sheets
