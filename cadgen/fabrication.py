"""Fabrication settings (kerf, clearances, bar widths): plain data, no CAD import.

Kept apart from :mod:`cadgen.cad` so that reading a design does not load
build123d and OCP (seconds), which ``cadgen build`` imports beside the fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from cadgen_base.errors import DesignError

if TYPE_CHECKING:  # the model is imported where it is used: loading a design needs only these numbers
    from solver.mechanism import Mechanism


@dataclass(frozen=True)
class Fabrication:
    """Settings for making the parts.

    Attributes:
        pressure_angle_deg: Gear pressure angle.
        backlash_mm: Backlash of each gear pair.
        clearance_mm: Added to free holes' diameters (axles and pins turn in them).
        kerf_mm: Width the laser removes; outer contours grow and holes shrink by half.
        bar_width_mm: Width of four-bar bars.
        plate_margin_mm: Material round the holes of link and body plates.
        pin_diameter_mm: Pins joining coupler to cranks.
        min_wall_mm: Least wood between a hole and an edge (sets the bosses round holes).
        min_tooth_tip_mm: Least tooth tip land of a gear as cut.
        strut_mm: Width of a standing plate's strut where it meets the plate (it widens to the foot on the base).
        strut_fillet_mm: Radius of the inner corners where a strut meets its plate.
        frame: Join the body plates into a frame with tie rods and stand it on a base (:mod:`cadgen.frame`).
        catalog: Catalogue folder (None: shipped).
        sheet: Catalogue id of the sheet (None: the catalogue's first).
    """

    pressure_angle_deg: float = 20.0
    backlash_mm: float = 0.1
    clearance_mm: float = 0.2
    kerf_mm: float = 0.15
    bar_width_mm: float = 8.0
    plate_margin_mm: float = 9.0
    pin_diameter_mm: float = 3.0
    min_wall_mm: float = 2.5
    min_tooth_tip_mm: float = 1.0
    strut_mm: float = 60.0
    strut_fillet_mm: float = 15.0
    frame: bool = True
    catalog: str | None = None
    sheet: str | None = None

    @property
    def bar_end_radius_mm(self) -> float:
        """Radius of a bar's end round its pin: half its width, or its boss (the pin's hole with
        ``min_wall_mm`` of wood round it) where that is more. The layout keeps its clearances from this."""
        return max(self.bar_width_mm / 2, (self.pin_diameter_mm + self.clearance_mm) / 2 + self.min_wall_mm)

    @property
    def plate_width_mm(self) -> float:
        """A link plate's width along its length: a bar's width, or the margin either side of its holes."""
        return max(self.bar_width_mm, 2 * self.plate_margin_mm)

    def check(self, mech: Mechanism, source: str | None = None) -> None:
        """Refuse settings that cannot make these parts (e.g. a kerf wider than a bar)."""
        if self.kerf_mm >= (self.bar_width_mm - self.pin_diameter_mm) / 2:
            raise DesignError(f"kerf {self.kerf_mm} mm would cut through the walls of {self.bar_width_mm} mm bars",
                              file=source, field="fabrication.kerf_mm")
        if self.pin_diameter_mm + 2 >= self.bar_width_mm:
            raise DesignError(f"pins of {self.pin_diameter_mm} mm do not fit {self.bar_width_mm} mm bars",
                              file=source, field="fabrication.pin_diameter_mm")
        from solver.mechanism import Pin, SpurGear

        for pin in mech.parts_of(Pin):
            # The pins' holes are cut for this setting; the solver makes the pins from the catalogue.
            if abs(float(pin.diameter_mm) - self.pin_diameter_mm) > 1e-9:
                raise DesignError(f"the mechanism's pins ({pin.catalog_id}) are {pin.diameter_mm:g} mm; holes for "
                                  f"{self.pin_diameter_mm:g} mm pins would not hold them", file=source,
                                  field="fabrication.pin_diameter_mm")

        for p in mech.parts_of(SpurGear):
            if self.backlash_mm >= 0.5 * p.module_mm:
                raise DesignError(f"backlash {self.backlash_mm} mm is too large for module {p.module_mm} gears",
                                  file=source, field="fabrication.backlash_mm")
