"""cadgen survey: Dask equals serial, survives a killed worker, resumes after an interruption, ranks with labels."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import CLIPS, ROOT, process_alive

from cadgen.cli import main
from cadgen.survey import SurveySettings, is_good, mp_classes, run_survey

distributed = pytest.importorskip("dask.distributed")

VOLATILE = ("time_s", "path")


def _library(root: Path, copies: int = 0) -> Path:
    """The shipped clips, ``copies`` byte-distinct copies of the walk (a trailing blank line each), broken files."""
    lib = root / "lib"
    (lib / "sub").mkdir(parents=True)
    for clip in CLIPS.glob("*.bvh"):
        (lib / clip.name).write_bytes(clip.read_bytes())
    walk = (CLIPS / "07_01.bvh").read_bytes()
    for k in range(copies):
        (lib / "sub" / f"walk_copy_{k:02d}.bvh").write_bytes(walk + b"\n" * (k + 1))
    (lib / "sub" / "truncated.bvh").write_bytes(walk[: len(walk) // 3])
    (lib / "sub" / "empty.bvh").write_bytes(b"")
    (lib / "sub" / "notes.BVH").write_text("not motion capture at all")
    (lib / "sub" / "readme.txt").write_text("ignored: not .bvh")
    return lib


def _stable(rows) -> list[dict]:  # noqa: ANN001
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    root = tmp_path_factory.mktemp("serial")
    lib = _library(root, copies=6)
    return lib, run_survey([lib], root / "out", workers=1)


def test_serial_survey_ranks_and_records_failures(serial):
    lib, res = serial
    assert len(res.rows) == 5 + 6 + 3  # .BVH counts, .txt does not
    failed = {r["clip"]: r["reason"] for r in res.rows if r["outcome"] == "failed"}
    assert set(failed) == {"truncated", "empty", "notes"}
    assert all(reason and "\n" not in reason for reason in failed.values())
    ok = [r for r in res.rows if r["outcome"] == "analyzed"]
    assert all(r["mp"] > 0 and r["thumbnail"] for r in ok)
    copies = [r for r in res.rows if r["clip"].startswith("walk_copy")]
    assert {round(r["mp"], 9) for r in copies} == {round(next(r["mp"] for r in ok if r["clip"] == "07_01"), 9)}


def test_local_cluster_equals_serial_even_when_a_worker_is_killed(serial, tmp_path):
    lib, ref = serial
    from dask.distributed import Client, LocalCluster

    import logging

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        killer = threading.Timer(1.5, lambda: os.kill(pids[0], signal.SIGKILL))
        killer.start()
        res = run_survey([lib], tmp_path / "out", client=client)
        killer.join()
        assert not process_alive(pids[0])  # the worker really died mid-survey ...
    assert _stable(res.rows) == _stable(ref.rows)  # ... and the rows are those of the serial run


def test_interrupted_survey_resumes_without_repeating(tmp_path):
    lib = _library(tmp_path, copies=8)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "cadgen", "survey", str(lib), "--out", str(out), "--workers", "1",
                             "--quiet"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while len(list((out / "cache").glob("*.json"))) < 3 and time.monotonic() - t0 < 60:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = {p.name: p.stat().st_mtime_ns for p in (out / "cache").glob("*.json")}
    assert 3 <= len(done) < 16, "the kill came too late to interrupt the survey"
    res = run_survey([lib], out, workers=1)
    assert res.computed == len(res.rows) - len(done)  # nothing finished before the kill is done again
    assert all((out / "cache" / n).stat().st_mtime_ns == m for n, m in done.items())
    again = run_survey([lib], out, workers=1)
    assert again.computed == 0 and _stable(again.rows) == _stable(res.rows)


def test_labels_classes_and_html(tmp_path, capsys):
    out = tmp_path / "out"
    labels = CLIPS / "labels.csv"
    assert main(["survey", str(CLIPS), "--labels", str(labels), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "precision 1.00, recall 1.00" in printed  # on the shipped clips Mp separates the dance from the rest
    doc = json.loads((out / "survey.json").read_text())
    assert [c["clip"] for c in doc["clips"]][:1] == ["07_01"] and doc["clips"][-1]["clip"] == "005_03"
    assert doc["classes"]["good"] == 4 and doc["classes"]["other"] == 1
    html = (out / "survey.html").read_text()
    assert html.count("<tr class=") == 5 and html.count("data:image/png;base64,") == 6  # 5 thumbnails + Mp plot
    assert "http" not in html.split("<body>")[1].replace("https://", "")  # nothing fetched
    csv_lines = (out / "survey.csv").read_text().splitlines()
    assert len(csv_lines) == 6 and csv_lines[0].startswith("clip,label,good_type,outcome")


def test_html_escapes_labels(tmp_path):
    lab = tmp_path / "labels.csv"
    lab.write_text('id,description\n07_01,"walk <script>alert(1)</script>"\n')
    run_survey([CLIPS / "07_01.bvh"], tmp_path / "out", workers=1, labels=lab)
    html = (tmp_path / "out" / "survey.html").read_text()
    assert "<script>alert" not in html and "&lt;script&gt;" in html


def test_solve_stage_reports_fidelity(tmp_path):
    from conftest import synthetic_walker

    clip = tmp_path / "walk.bvh"
    clip.write_text(synthetic_walker(fps=30.0, cycles=3.0))
    res = run_survey([clip], tmp_path / "out", SurveySettings(stage="solve"), workers=1)
    (row,) = res.rows
    assert row["outcome"] == "solved", row["reason"]
    assert 0 < row["median_rms_deg"] <= row["worst_rms_deg"] < 20 and row["parts"] > 50


def test_build_stage_on_a_dask_worker(tmp_path):
    """The build stage inside a (daemonic) Dask worker: no child processes needed, outputs under OUT/builds/."""
    from conftest import synthetic_walker

    clip = tmp_path / "walk.bvh"
    clip.write_text(synthetic_walker(fps=30.0, cycles=3.0))
    res = run_survey([clip], tmp_path / "out", SurveySettings(stage="build", check_samples=4), workers=1 + 1)
    (row,) = res.rows
    assert row["outcome"] in ("built", "collides"), row["reason"]
    assert row["laser_parts"] > 10 and row["collisions"] is not None
    assert (tmp_path / "out" / "builds" / "walk" / "assembly.step").stat().st_size > 10_000


def test_mp_classes_threshold():
    rows = [{"mp": m, "label": d} for m, d in ((40, "walk"), (30, "run"), (12, "dance"), (28, "swim"), (20, "jog"))]
    c = mp_classes(rows)
    assert c["good"] == 3 and c["other"] == 2
    assert c["threshold"] == 20 and c["recall"] == 1.0 and c["precision"] == pytest.approx(0.75)
    assert is_good("alternating jumping jacks") and not is_good("swordplay")
    assert mp_classes([{"mp": 1, "label": "walk"}]) is None


def test_bad_survey_input_is_one_line(tmp_path, capsys):
    assert main(["survey", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 2
    assert main(["survey", str(CLIPS), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["survey", str(empty), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("cadgen: error: ") for line in err)

