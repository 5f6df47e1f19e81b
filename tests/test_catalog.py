"""The parts catalogue: every row of every table loads and checks; bad rows name file, line and column."""

from __future__ import annotations

import math
import shutil

import pytest

from parts_catalog import DEFAULT_DIR, GT2_PITCH_MM, TABLES, Belt, Pulley, Sheet, load_catalog, load_table
from cadgen_base.errors import CatalogError

CAT = load_catalog()


def test_every_table_has_rows():
    for key in TABLES:
        assert len(getattr(CAT, key)) > 0, key


@pytest.mark.parametrize("pulley", CAT.pulleys, ids=lambda p: p.id)
def test_pulley_rows(pulley: Pulley):
    assert pulley.pitch_diameter_mm == pytest.approx(pulley.teeth * GT2_PITCH_MM / math.pi, abs=0.01)
    assert pulley.outer_diameter_mm < pulley.pitch_diameter_mm < pulley.flange_diameter_mm
    assert pulley.bore_mm < pulley.hub_diameter_mm
    assert any(a.diameter_mm == pulley.bore_mm for a in CAT.axles), "an axle must fit the bore"


@pytest.mark.parametrize("belt", CAT.belts, ids=lambda b: b.id)
def test_belt_rows(belt: Belt):
    assert belt.pitch_length_mm == belt.teeth * GT2_PITCH_MM
    assert belt.width_mm == 6


def test_bevels_axles_sheets():
    for g in CAT.bevel_gears:
        assert g.ratio == 1 and g.pitch_diameter_mm == pytest.approx(g.module_mm * g.teeth)
        assert any(a.diameter_mm == g.bore_mm for a in CAT.axles)
    for c in CAT.collars:
        assert any(a.diameter_mm == c.bore_mm for a in CAT.axles)
    assert CAT.sheet().thickness_mm == 3
    assert CAT.get("GT2-20T-6-B5").teeth == 20
    with pytest.raises(KeyError, match="not in the catalogue"):
        CAT.get("nope")


def _copy(tmp_path):
    dst = tmp_path / "cat"
    shutil.copytree(DEFAULT_DIR, dst, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    return dst


@pytest.mark.parametrize("edit,line,fragment", [
    (lambda t: t.replace("GT2-20T-6-B5,20,12.732", "GT2-20T-6-B5,20,13.5"), 3, "column pitch_diameter_mm"),
    (lambda t: t.replace("GT2-24T-6-B5,24", "GT2-24T-6-B5,x"), 4, "column teeth: 'x' is not an integer"),
    (lambda t: t.replace("GT2-30T-6-B5,30", "GT2-30T-6-B5,-30"), 5, "must be a positive number"),
    (lambda t: t.replace("GT2-32T-6-B5", "GT2-16T-6-B5"), 6, "appears twice"),
    (lambda t: t.replace("teeth,pitch_diameter_mm", "teeth,pitch_diameter"), 1, "header must be"),
])
def test_bad_rows_are_named(tmp_path, edit, line, fragment):
    folder = _copy(tmp_path)
    f = folder / "pulleys_gt2.csv"
    f.write_text(edit(f.read_text()))
    with pytest.raises(CatalogError) as info:
        load_table(f, Pulley)
    assert info.value.file == str(f) and info.value.line == line
    assert fragment in str(info.value)


def test_user_catalogue_folder(tmp_path):
    folder = _copy(tmp_path)
    (folder / "bevel_gears.csv").unlink()
    cat = load_catalog(folder)
    assert cat.bevel_gears == () and len(cat.pulleys) == len(CAT.pulleys)
    with pytest.raises(CatalogError, match="not found"):
        load_catalog(tmp_path / "missing")


@pytest.mark.parametrize("row,fragment", [
    ("TINY,birch_plywood,3,1,1,", "cannot hold the parts"),
    ("HUGE,birch_plywood,3,1e400,400,", "must be a positive number"),
    ("BIG,birch_plywood,3," + "9" * 5000 + ",400,", "is not a number"),
    ("THICK,birch_plywood,50,600,400,", "at most 20 mm"),
])
def test_unusable_sheets_are_refused(tmp_path, row, fragment):
    folder = _copy(tmp_path)
    f = folder / "sheets.csv"
    f.write_text(f.read_text().splitlines()[0] + "\n" + row + "\n")
    with pytest.raises(CatalogError, match=fragment) as info:
        load_catalog(folder)
    assert len(str(info.value)) < 300


def test_catalogue_table_must_be_a_regular_file(tmp_path):
    import os

    folder = _copy(tmp_path)
    (folder / "sheets.csv").unlink()
    os.mkfifo(folder / "sheets.csv")
    with pytest.raises(CatalogError, match="FIFO"):
        load_catalog(folder)


def test_prices_are_optional(tmp_path):
    """A price may be empty (unknown) or its column absent (an older table); a bad one is named."""
    folder = _copy(tmp_path)
    f = folder / "sheets.csv"
    lines = f.read_text().splitlines()
    assert lines[0].endswith(",price_eur")
    f.write_text("\n".join([lines[0], lines[1].rsplit(",", 1)[0] + ","] + lines[2:]) + "\n")
    sheets = load_table(f, Sheet)
    assert sheets[0].price_eur is None and all(s.price_eur and s.price_eur > 0 for s in sheets[1:])
    f.write_text("\n".join(line.rsplit(",", 1)[0] for line in lines) + "\n")
    assert all(s.price_eur is None for s in load_table(f, Sheet))
    f.write_text("\n".join([lines[0], lines[1].rsplit(",", 1)[0] + ",-3"]) + "\n")
    with pytest.raises(CatalogError, match="price_eur") as info:
        load_table(f, Sheet)
    assert info.value.line == 2
