"""Output folders: nothing of the user's is deleted, nothing is written outside, kills leave old or new whole."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT, child_pids, process_alive

from cadgen.cli import main
from cadgen.outdir import MARKER, Staging, check_target, is_cadgen_output, recover, write_atomic

CLIP = ROOT / "examples" / "clips" / "07_01.bvh"


def _design(tmp_path: Path, name: str = "w", **extra) -> Path:
    d = tmp_path / "design.json"
    d.write_text(json.dumps({"name": name, "motion": {"bvh": str(CLIP)}, **extra}))
    return d


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_folder_with_user_files_is_refused_before_any_work(tmp_path, capsys):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "thesis.tex").write_text("years of work")
    (user / ".dotfile").write_text("x")
    mode = user.stat().st_mode
    t0 = time.perf_counter()
    assert main(["build", str(_design(tmp_path)), "--out", str(user), "--quiet"]) == 2
    assert time.perf_counter() - t0 < 5  # refused before the fit, not after the build
    err = capsys.readouterr().err
    assert "did not make" in err and err.count("\n") == 1
    assert _tree(user) == {"thesis.tex": b"years of work", ".dotfile": b"x"}
    assert user.stat().st_mode == mode
    assert sorted(p.name for p in tmp_path.iterdir()) == ["design.json", "mine"]


@pytest.mark.parametrize("where", ["/", ".", "~", "..", "cwd-parent"])
def test_protected_folders_are_refused(where, tmp_path, monkeypatch, capsys):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    out = {"~": str(tmp_path / "home"), "cwd-parent": str(tmp_path / "a")}.get(where, where)
    assert main(["build", str(_design(tmp_path)), "--out", out, "--quiet"]) == 2
    assert "refused" in capsys.readouterr().err


def test_refuses_symlink_file_and_unwritable(tmp_path, capsys):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    with pytest.raises(Exception, match="symlink"):
        check_target(link)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(Exception, match="not a folder"):
        check_target(f)
    with pytest.raises(Exception, match="NUL"):
        check_target(Path("a\x00b"))
    with pytest.raises(Exception, match="bytes long"):
        check_target(tmp_path / ("x" * 300))
    if os.geteuid() != 0:  # root writes anywhere; the permission check cannot be seen failing as root
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        with pytest.raises(Exception, match="permission"):
            check_target(ro / "out")


def test_marked_and_empty_folders_are_accepted(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert check_target(empty) == empty
    mine = tmp_path / "old"
    mine.mkdir()
    (mine / MARKER).write_text("{}")
    (mine / "report.md").write_text("old")
    assert check_target(mine) == mine
    # Written by cadgen 0.1, before the marker: only cadgen's own file names inside.
    legacy = tmp_path / "legacy"
    (legacy / "parts").mkdir(parents=True)
    (legacy / "parts" / "a.dxf").write_text("0")
    (legacy / "mechanism.json").write_text("{}")
    assert is_cadgen_output(legacy)
    (legacy / "parts" / "notes.txt").write_text("mine")
    assert not is_cadgen_output(legacy)


def test_staging_swap_replaces_old_output_whole(tmp_path):
    target = tmp_path / "out"
    with Staging(target) as st:
        (st.path / "a.txt").write_text("one")
        st.commit()
    assert _tree(target) == {MARKER: (target / MARKER).read_bytes(), "a.txt": b"one"}
    with Staging(target) as st:
        (st.path / "b.txt").write_text("two")
        st.commit()
    assert sorted(_tree(target)) == [MARKER, "b.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # old output and staging both gone


def test_failed_build_leaves_old_output_and_no_staging(tmp_path):
    target = tmp_path / "out"
    with Staging(target) as st:
        (st.path / "a.txt").write_text("one")
        st.commit()
    before = _tree(target)
    with pytest.raises(RuntimeError), Staging(target) as st:
        (st.path / "half.txt").write_text("half")
        raise RuntimeError("disk full")
    assert _tree(target) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_fallback_swap_recovers_after_kill_between_renames(tmp_path, monkeypatch):
    """Without RENAME_EXCHANGE the swap is two renames; a kill between them is repaired by the next run."""
    target = tmp_path / "out"
    with Staging(target) as st:
        (st.path / "a.txt").write_text("old")
        st.commit()
    # Plant the state a SIGKILL between the renames leaves: the target moved aside, the new one staged.
    dead = 2**22 + 12345  # above pid_max on this machine: no such process
    old = tmp_path / f".out.cadgen-old-{dead}-0123abcd"
    os.rename(target, old)
    staged = tmp_path / f".out.cadgen-tmp-{dead}-89abcdef"
    staged.mkdir()
    (staged / MARKER).write_text("{}")
    (staged / "a.txt").write_text("new, complete")
    assert not target.exists()
    done = recover(target)
    assert (target / "a.txt").read_text() == "old"
    assert any("restored" in d for d in done)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_stale_staging_of_live_process_and_foreign_folders_are_kept(tmp_path):
    target = tmp_path / "out"
    live = tmp_path / f".out.cadgen-tmp-{os.getpid()}-0123abcd"
    live.mkdir()
    (live / MARKER).write_text("{}")
    foreign = tmp_path / f".out.cadgen-tmp-{2**22 + 1}-0123abcd"  # our pattern, but no marker: not ours
    foreign.mkdir()
    (foreign / "x").write_text("user")
    recover(target)
    assert live.exists() and foreign.exists()


def test_fallback_swap_without_exchange(tmp_path, monkeypatch):
    monkeypatch.setenv("CADGEN_NO_EXCHANGE", "1")
    target = tmp_path / "out"
    for text in ("one", "two"):
        with Staging(target) as st:
            (st.path / "a.txt").write_text(text)
            st.commit()
    assert (target / "a.txt").read_text() == "two"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_write_atomic_never_writes_through_a_symlink(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    link = tmp_path / "mechanism.json"
    link.symlink_to(victim)
    write_atomic(link, "new")
    assert victim.read_text() == "precious"
    assert not link.is_symlink() and link.read_text() == "new"


def test_solve_does_not_follow_a_planted_temp_symlink(tmp_path):
    """The old writer used mechanism.json.tmp: a symlink there redirected the write."""
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("{}")
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (out / "mechanism.json.tmp").symlink_to(victim)
    write_atomic(out / "mechanism.json", "{}")
    assert victim.read_text() == "precious"


def test_mechanism_name_cannot_escape(tmp_path, capsys):
    mech = json.loads((ROOT / "tests" / "data" / "mechanisms" / "walker.json").read_text())
    for bad in ("../../somewhere", "/tmp/abs", "walker\n", "a/b", ".hidden", ""):
        mech["name"] = bad
        f = tmp_path / "m.json"
        f.write_text(json.dumps(mech))
        assert main(["build", str(f), "--quiet"]) == 2
        assert "not a valid name" in capsys.readouterr().err
    assert not (tmp_path.parent / "somewhere").exists()


def test_killed_build_leaves_old_output_whole_and_nothing_else(tmp_path):
    """SIGKILL a real build at several moments: the target is always the whole old output or the whole new one,
    the fit workers die with it, and the next run removes what the killed one left."""
    from conftest import synthetic_walker

    clip = tmp_path / "walk.bvh"
    clip.write_text(synthetic_walker(fps=30.0, cycles=3.0))
    design = tmp_path / "design.json"
    design.write_text(json.dumps({"name": "k", "motion": {"bvh": "walk.bvh"}}))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "CADGEN_FIT_WORKERS": "2"}  # (the tests' default is 1)
    cmd = [sys.executable, "-m", "cadgen", "build", str(design), "--out", str(out), "--quiet", "--check-samples", "0"]
    subprocess.run(cmd, check=True, env=env, capture_output=True, cwd=tmp_path)
    first = _tree(out)
    assert "assembly.step" in first
    # Kill once while the fit's two worker processes run, once while the DXF child writes into the staging folder.
    moments = {"fit": lambda pid: len(child_pids(pid)) >= 2,
               "cad": lambda pid: any((d / "parts").is_dir() for d in tmp_path.glob(".out.cadgen-tmp-*"))}
    for moment, ready in moments.items():
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path,
                                start_new_session=True)
        t0 = time.monotonic()
        while not ready(proc.pid) and time.monotonic() - t0 < 60 and proc.poll() is None:
            time.sleep(0.05)
        assert proc.poll() is None, f"the build ended before the {moment} moment"
        children = child_pids(proc.pid)
        assert children, f"no child processes at the {moment} moment"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        time.sleep(1.0)
        assert _tree(out) == first  # byte for byte the old output
        alive = [pid for pid in children if process_alive(pid)]
        assert not alive, f"worker processes outlived the killed build: {alive}"
    assert any(".cadgen-tmp-" in p.name for p in tmp_path.iterdir())  # what the kills left behind ...
    with Staging(out):  # ... is removed when the next run stages its output (this run then stops)
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["design.json", "out", "walk.bvh"]
    assert _tree(out) == first

