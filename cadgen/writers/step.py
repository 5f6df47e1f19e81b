"""``assembly.step``: the placed solids as a named, coloured assembly tree (opens in FreeCAD)."""

from __future__ import annotations

from pathlib import Path

from cadgen.cad import Placed, assembly_compound


def write_step(name: str, placed: list[Placed], path: Path) -> None:
    """Export the placed solids (automaton > limb > module > part) as STEP AP214.

    Without the edges' parametric curves on their faces (pcurves): a reader makes them again from the 3-D
    edges, as OCC (and FreeCAD) do; they were 60 % of the walker's file (44 -> 18 MB), and the file writes in
    half the time and opens in FreeCAD in three quarters.
    """
    import build123d as bd

    bd.export_step(assembly_compound(name, placed), path, write_pcurves=False)
