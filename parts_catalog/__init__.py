"""Stock parts the layout may use: CSV tables with units in the headers, a typed loader.

Each table is one part family (``pulleys_gt2.csv``, ``belts_gt2_closed.csv``,
``idlers_gt2.csv``, ``bevel_gears.csv``, ``axles.csv``, ``collars.csv``, ``fasteners.csv``,
``sheets.csv``). Its first column is the part id; every other header carries
its unit (``pitch_diameter_mm``, ``price_eur``) or is a plain count or name. The
trailing ``price_eur`` column (a unit price) is optional, and may be empty. A table is read
once into frozen records and every row is checked: a bad row raises
:class:`~cadgen_base.errors.CatalogError` naming the file, line and column.

A user can point a design at their own folder with the same file names; a
missing file there falls back to nothing (that family is then empty), so a
catalogue can be partial on purpose.
"""

from __future__ import annotations

import csv
import math
from dataclasses import MISSING, dataclass, fields
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar, get_type_hints

from cadgen_base.errors import CatalogError
from cadgen_base.files import read_input

MAX_TABLE_BYTES = 4 << 20  # the shipped tables are under 2 KB
MAX_VALUE = 1e6  # no stock size or count is larger
MIN_SHEET_MM = 50.0

GT2_PITCH_MM = 2.0
GT2_PITCH_LINE_OFFSET_MM = 0.254
DEFAULT_DIR = Path(__file__).resolve().parent


class _Pitched:
    """A toothed GT2 wheel (pulley or idler): its pitch radius from its pitch diameter."""

    pitch_diameter_mm: float

    @property
    def pitch_radius_mm(self) -> float:
        """Pitch radius."""
        return self.pitch_diameter_mm / 2


@dataclass(frozen=True)
class Pulley(_Pitched):
    """A GT2 timing pulley (2 mm pitch)."""

    id: str
    teeth: int
    pitch_diameter_mm: float
    outer_diameter_mm: float
    belt_width_mm: float
    flange_diameter_mm: float
    width_mm: float
    bore_mm: float
    hub_diameter_mm: float
    hub_length_mm: float
    price_eur: float | None = None


@dataclass(frozen=True)
class Belt:
    """A closed GT2 timing belt."""

    id: str
    teeth: int
    pitch_length_mm: float
    width_mm: float
    price_eur: float | None = None


@dataclass(frozen=True)
class Idler(_Pitched):
    """A toothed GT2 idler: a pulley on its own ball bearings, for a belt's tensioner (it turns free on a
    clamped stud, so the layout never uses one as a drive pulley)."""

    id: str
    teeth: int
    pitch_diameter_mm: float
    flange_diameter_mm: float
    width_mm: float
    bore_mm: float
    price_eur: float | None = None


@dataclass(frozen=True)
class BevelGear:
    """One gear of a bevel pair (sold in pairs for 1:1 mitres)."""

    id: str
    module_mm: float
    teeth: int
    ratio: float
    pitch_diameter_mm: float
    outer_diameter_mm: float
    mounting_distance_mm: float
    face_width_mm: float
    bore_mm: float
    hub_diameter_mm: float
    hub_length_mm: float
    price_eur: float | None = None


@dataclass(frozen=True)
class Axle:
    """Rod stock, cut to length: ``round``, ``d_shaft`` (one flat along it, for keyed parts), ``threaded``
    (metric threaded rod, for the frame's tie rods) or ``tube`` (thin-wall tube of inner diameter
    ``bore_mm``, cut into spacer sleeves that keep a part off the plate below it on its axle)."""

    id: str
    diameter_mm: float
    material: str
    stock_length_mm: float
    profile: str = "round"
    price_eur: float | None = None
    bore_mm: float | None = None


@dataclass(frozen=True)
class Collar:
    """A shaft collar with a set screw."""

    id: str
    bore_mm: float
    outer_diameter_mm: float
    width_mm: float
    set_screw: str
    price_eur: float | None = None


@dataclass(frozen=True)
class Bearing:
    """A radial ball bearing (shielded, "ZZ"), glued into a plate's hole as an axle's bearing where no sleeve
    long enough fits: its balls hold the rod square (a plain sleeve lets it lean by its bore's clearance over
    its length)."""

    id: str
    bore_mm: float
    outer_diameter_mm: float
    width_mm: float
    material: str = "steel"
    price_eur: float | None = None


@dataclass(frozen=True)
class Fastener:
    """A screw, nut, washer, retainer or pin."""

    id: str
    kind: str
    diameter_mm: float
    length_mm: float
    head_diameter_mm: float
    price_eur: float | None = None

    @property
    def outer_diameter_mm(self) -> float:
        """Its outside: a washer's or retainer's diameter, a screw's head, a nut across corners (as a
        collar's ``outer_diameter_mm``, so a push-on retainer stands in for a collar)."""
        return self.head_diameter_mm


@dataclass(frozen=True)
class Material:
    """A material's density (the id is the name the sheets and the statics use)."""

    id: str
    density_kg_m3: float


@dataclass(frozen=True)
class Sheet:
    """Sheet stock for the laser cutter."""

    id: str
    material: str
    thickness_mm: float
    width_mm: float
    height_mm: float
    price_eur: float | None = None


T = TypeVar("T")


def _checks(record: Any) -> list[tuple[str, str]]:
    """Family-specific checks: (column, problem) pairs."""
    out: list[tuple[str, str]] = []
    if isinstance(record, Axle):
        if record.profile not in ("round", "d_shaft", "threaded", "tube"):
            out.append(("profile", f"is {record.profile!r}; round, d_shaft, threaded or tube"))
        elif (record.profile == "tube") != (record.bore_mm is not None):
            out.append(("bore_mm", "a tube needs its bore, and only a tube has one"))
        elif record.bore_mm is not None and record.bore_mm >= record.diameter_mm:
            out.append(("bore_mm", "must be below the tube's outer diameter"))
    if isinstance(record, Bearing) and record.bore_mm >= record.outer_diameter_mm - 1.0:
        out.append(("bore_mm", "leaves no room for the rings and balls inside the outer diameter"))
    if isinstance(record, Pulley):
        pd = record.teeth * GT2_PITCH_MM / math.pi
        if abs(record.pitch_diameter_mm - pd) > 0.01:
            out.append(("pitch_diameter_mm", f"is {record.pitch_diameter_mm}, but {record.teeth} GT2 teeth give {pd:.3f}"))
        if record.outer_diameter_mm >= record.pitch_diameter_mm:
            out.append(("outer_diameter_mm", "must be below the pitch diameter for a timing pulley"))
        if record.bore_mm >= record.hub_diameter_mm:
            out.append(("bore_mm", "must be smaller than the hub"))
    if isinstance(record, Idler):
        pd = record.teeth * GT2_PITCH_MM / math.pi
        if abs(record.pitch_diameter_mm - pd) > 0.01:
            out.append(("pitch_diameter_mm", f"is {record.pitch_diameter_mm}, but {record.teeth} GT2 teeth give {pd:.3f}"))
        if record.flange_diameter_mm <= record.pitch_diameter_mm:
            out.append(("flange_diameter_mm", "must be above the pitch diameter (the flanges guide the belt)"))
        if record.bore_mm >= record.pitch_diameter_mm - 2:
            out.append(("bore_mm", "leaves no room for the bearing inside the teeth"))
    if isinstance(record, Belt) and abs(record.pitch_length_mm - record.teeth * GT2_PITCH_MM) > 1e-6:
        out.append(("pitch_length_mm", f"is {record.pitch_length_mm}, but {record.teeth} teeth x 2 mm is {record.teeth * 2}"))
    if isinstance(record, Sheet):
        for col in ("width_mm", "height_mm"):
            if getattr(record, col) < MIN_SHEET_MM:
                out.append((col, f"a sheet under {MIN_SHEET_MM:g} mm cannot hold the parts"))
        if record.thickness_mm > 20:
            out.append(("thickness_mm", "a laser sheet is at most 20 mm thick"))
    if isinstance(record, BevelGear):
        if abs(record.pitch_diameter_mm - record.module_mm * record.teeth) > 0.01:
            out.append(("pitch_diameter_mm", "must be module x teeth"))
        if record.ratio != 1:
            out.append(("ratio", "only 1:1 mitre pairs are supported"))
    return out


def load_table(path: Path, cls: type[T]) -> tuple[T, ...]:
    """Read one CSV table into records of ``cls``, checking every row.

    Raises:
        CatalogError: Wrong header, a value of the wrong type, a non-positive
            size, a duplicate id or a family check failing; names file, line
            and column.
    """
    hints = get_type_hints(cls)
    names = [f.name for f in fields(cls)]  # type: ignore[arg-type]
    raw_bytes = read_input(path, MAX_TABLE_BYTES, "catalogue table", CatalogError)
    try:
        text = raw_bytes.decode("utf-8")
    except UnicodeDecodeError:
        raise CatalogError("catalogue table is not UTF-8 text", file=path) from None
    reader = csv.reader(text.splitlines())
    try:
        header = next(reader)
    except StopIteration:
        raise CatalogError("table is empty", file=path, line=1) from None
    header = [h.strip() for h in header]
    # Trailing columns with a default may be left out (an older table stays readable).
    optional = {f.name for f in fields(cls) if f.default is not MISSING}  # type: ignore[arg-type]
    if header != names and not (header == names[:len(header)] and set(names[len(header):]) <= optional):
        raise CatalogError(f"header must be {','.join(names)}, found {','.join(header)}", file=path, line=1)
    names = header
    records: list[T] = []
    seen: set[str] = set()
    for line_no, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(names):
            raise CatalogError(f"row has {len(row)} columns, the header {len(names)}", file=path, line=line_no)
        values: dict[str, Any] = {}
        for name, raw in zip(names, row):
            raw = raw.strip()
            kind = hints[name]
            if kind == (float | None):  # an optional figure (a price): empty is unknown
                if not raw:
                    values[name] = None
                    continue
                kind = float
            shown = repr(raw if len(raw) <= 24 else raw[:24] + "...")
            try:
                if len(raw) > 40:
                    raise ValueError(raw)
                val: Any = int(raw) if kind is int else float(raw) if kind is float else raw
            except ValueError:
                raise CatalogError(f"column {name}: {shown} is not a{'n integer' if kind is int else ' number'}",
                                   file=path, line=line_no) from None
            if kind in (int, float) and not (math.isfinite(val) and 0 < val <= MAX_VALUE):
                raise CatalogError(f"column {name}: {shown} must be a positive number up to {MAX_VALUE:g}",
                                   file=path, line=line_no)
            if kind is str and not raw:
                raise CatalogError(f"column {name}: empty", file=path, line=line_no)
            values[name] = val
        if values["id"] in seen:
            raise CatalogError(f"column id: {values['id']!r} appears twice", file=path, line=line_no)
        seen.add(values["id"])
        rec = cls(**values)
        for col, problem in _checks(rec):
            raise CatalogError(f"column {col}: {problem}", file=path, line=line_no)
        records.append(rec)
    return tuple(records)


@dataclass(frozen=True)
class Catalog:
    """All stock-part tables of one catalogue folder."""

    folder: Path
    pulleys: tuple[Pulley, ...]
    belts: tuple[Belt, ...]
    bevel_gears: tuple[BevelGear, ...]
    axles: tuple[Axle, ...]
    collars: tuple[Collar, ...]
    fasteners: tuple[Fastener, ...]
    sheets: tuple[Sheet, ...]
    materials: tuple[Material, ...] = ()
    idlers: tuple[Idler, ...] = ()
    bearings: tuple[Bearing, ...] = ()

    @property
    def densities(self) -> dict[str, float]:
        """Material name -> density, kg/m^3."""
        return {m.id: m.density_kg_m3 for m in self.materials}

    def get(self, part_id: str) -> Any:
        """The part with this id, from any table.

        Raises:
            KeyError: Naming the ids there are, when there is no such part.
        """
        for table in (self.pulleys, self.belts, self.bevel_gears, self.axles, self.collars, self.fasteners,
                      self.sheets, self.idlers, self.bearings):
            for rec in table:
                if rec.id == part_id:
                    return rec
        raise KeyError(f"{part_id!r} is not in the catalogue {self.folder}")

    def sheet(self, part_id: str | None = None) -> Sheet:
        """A sheet by id, or the first one."""
        if part_id is None:
            if not self.sheets:
                raise CatalogError("the catalogue has no sheets", file=self.folder / "sheets.csv")
            return self.sheets[0]
        try:
            rec = self.get(part_id)
        except KeyError:
            raise CatalogError(f"sheet {part_id[:40]!r} is not in the catalogue", file=self.folder / "sheets.csv") \
                from None
        if not isinstance(rec, Sheet):
            raise CatalogError(f"{part_id!r} is not a sheet", file=self.folder / "sheets.csv")
        return rec


TABLES: dict[str, tuple[str, type]] = {
    "pulleys": ("pulleys_gt2.csv", Pulley),
    "belts": ("belts_gt2_closed.csv", Belt),
    "bevel_gears": ("bevel_gears.csv", BevelGear),
    "axles": ("axles.csv", Axle),
    "collars": ("collars.csv", Collar),
    "fasteners": ("fasteners.csv", Fastener),
    "sheets": ("sheets.csv", Sheet),
    "materials": ("materials.csv", Material),
    "idlers": ("idlers_gt2.csv", Idler),
    "bearings": ("bearings.csv", Bearing),
}


@lru_cache(maxsize=8)
def load_catalog(folder: str | Path | None = None) -> Catalog:
    """Load (once) the catalogue in ``folder`` (default: the shipped one).

    Raises:
        CatalogError: The folder does not exist, or a table is wrong.
    """
    root = Path(folder) if folder is not None else DEFAULT_DIR
    if not root.is_dir():
        raise CatalogError("catalogue folder not found", file=root)
    tables = {}
    for key, (fname, cls) in TABLES.items():
        p = root / fname
        tables[key] = load_table(p, cls) if p.exists() else ()
    return Catalog(root, **tables)
