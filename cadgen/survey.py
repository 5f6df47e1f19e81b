"""``cadgen survey``: rank every clip of a mocap library by how well it makes an automaton, on Dask.

One task per clip. By default the tasks run on a ``dask.distributed.LocalCluster``
of N worker processes; ``scheduler=ADDRESS`` sends them to a cluster the user runs
(``dask scheduler`` + ``dask worker``); ``workers=1`` without a scheduler runs them
here, one after the other (no Dask needed). A task never raises: a clip that fails
becomes a row with its one-line reason.

Every result is cached in ``OUT/cache/`` under the clip's SHA-256 and the
settings' hash, written as soon as it arrives, so an interrupted survey resumes
where it stopped and a repeated one computes nothing. The scheduler retries the
tasks of a worker that dies (``retries``), and a task's result depends only on the
clip's bytes and the settings, so the rows equal those of a serial run.

Outputs: ``survey.csv`` and ``survey.json`` (one row per clip), ``survey.html``
(self-contained: a sortable table with a picture of each clip's bone angles, the
share of clips by outcome, and with ``labels`` Mp per motion type and how well a
threshold on Mp separates the motion types the paper calls good).
"""

from __future__ import annotations

import base64
import csv
import hashlib
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from cadgen_base.errors import CadgenError, InputError

STAGES = ("analyze", "solve", "build")
CACHE_VERSION = 1
# The motion types the paper found suited (walking, running, jogging, exercise, waving, drinking), as words
# that appear in clip descriptions such as the CMU index's.
GOOD_WORDS = ("walk", "run", "jog", "exercise", "jumping jack", "wave", "waving", "drink", "march", "stride")
MAX_CLIPS = 100_000
QUIET_WORKERS = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "5s", "distributed.worker.memory.monitor-interval": "5s"}


@dataclass(frozen=True)
class SurveySettings:
    """What every clip is put through; part of the cache key.

    Attributes:
        stage: ``analyze``, ``solve`` (fit and layout) or ``build`` (everything, into OUT/builds/).
        fixed_threshold_rad: Bones moving less than this are fixed.
        check_samples: Crank angles of the collision check at the build stage.
    """

    stage: str = "analyze"
    fixed_threshold_rad: float = 0.35
    check_samples: int = 36

    def key(self) -> str:
        """A short hash of the settings (and of the cache format)."""
        doc = json.dumps({"v": CACHE_VERSION, **asdict(self)}, sort_keys=True)
        return hashlib.sha256(doc.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class SurveyResult:
    """What a survey found.

    Attributes:
        rows: One dict per clip, in the order of the clip list.
        computed: Clips computed in this run (the rest came from the cache).
        files: The outputs written.
        classes: With labels: the Mp threshold that best separates good motion types, with precision and recall.
        time_s: Wall time of the run.
        engine: How the tasks ran ("serial", "LocalCluster(2 workers)", "scheduler tcp://...").
    """

    rows: tuple[dict[str, Any], ...]
    computed: int
    files: tuple[str, ...]
    classes: dict[str, Any] | None = None
    time_s: float = 0.0
    engine: str = "serial"
    outcome: dict[str, int] = field(default_factory=dict)


def find_clips(paths: Iterable[str | Path]) -> list[Path]:
    """Every ``.bvh`` file under ``paths`` (folders searched recursively), each once, sorted.

    Raises:
        InputError: A path does not exist, or no clip was found.
    """
    seen: dict[str, Path] = {}
    for raw in paths:
        p = Path(raw)
        if not p.exists():
            raise InputError("no such file or folder", file=p)
        found = [p] if p.is_file() else sorted(q for q in p.rglob("*") if q.suffix.lower() == ".bvh")
        for q in found:
            if q.is_file() and not q.is_symlink():
                seen.setdefault(os.path.realpath(q), q)
        if len(seen) > MAX_CLIPS:
            raise InputError(f"more than {MAX_CLIPS:,} clips", file=p)
    if not seen:
        raise InputError("no .bvh files found in " + ", ".join(str(p) for p in paths))
    return sorted(seen.values(), key=lambda q: str(q))


def clip_id(path: Path) -> str:
    """The clip's id: its file name without the extension (CMU's ``07_01``)."""
    return path.stem


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _thumbnail(analysis: Any) -> str:
    """A small PNG of every bone's angle over the cycle, base64."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(2.4, 1.2), dpi=60)
    for c, colour in zip(analysis.chains, ("tab:blue", "tab:orange", "tab:green", "tab:red")):
        for b, style in zip(c.bones, ("-", ":")):
            ax.plot(np.degrees(b.angles), style, color=colour, lw=1)
    ax.set_xticks([])
    ax.tick_params(labelsize=5)
    fig.tight_layout(pad=0.2)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def survey_clip(path: str, settings: SurveySettings, out_dir: str | None = None) -> dict[str, Any]:
    """Put one clip through ``settings.stage``; a failure is a row with its reason, never an exception.

    Runs in a Dask worker (or here): the motion fit uses one process, since the survey's parallelism is
    across clips and a worker process may not start processes of its own.
    """
    t0 = time.perf_counter()
    p = Path(path)
    row: dict[str, Any] = {"clip": clip_id(p), "path": str(p), "stage": settings.stage, "outcome": "failed",
                           "reason": "", "status": None, "frames": None, "period_s": None, "mp": None,
                           "planes": "", "moving_bones": None, "harmonics": "", "median_rms_deg": None, "worst_rms_deg": None,
                           "worst_bone": "", "parts": None, "laser_parts": None, "collisions": None,
                           "min_clearance_mm": None, "thumbnail": "", "time_s": None}
    try:
        from solver.analysis import AnalysisOptions, analyze
        from solver.bvh import read_bvh

        clip = read_bvh(p)
        analysis = analyze(clip, AnalysisOptions(fixed_threshold_rad=settings.fixed_threshold_rad, source=str(p)))
        moving = [b for c in analysis.chains for b in c.bones if not b.fixed]
        row.update(status=analysis.status.value, frames=clip.n_frames, period_s=analysis.cycle.period_s,
                   mp=analysis.mp if math.isfinite(analysis.mp) else None,
                   planes="/".join(c.plane[:3] for c in analysis.chains), moving_bones=len(moving),
                   # Each moving bone's dominant harmonic per cycle (2 = flexes twice, beyond one four-bar's reach).
                   harmonics=" ".join(f"{c.name.split('_')[0][0]}{c.name.split('_')[1][0]}:"
                                      + ",".join("-" if b.fixed else str(b.dominant_harmonic) for b in c.bones)
                                      for c in analysis.chains),
                   thumbnail=_thumbnail(analysis))
        row["outcome"] = "analyzed"
        if settings.stage in ("solve", "build"):
            _solve_row(p, analysis, settings, row, out_dir)
    except CadgenError as exc:
        row["reason"] = str(exc)
    except Exception as exc:  # noqa: BLE001 - a survey never stops for one clip; the reason says it was a bug
        row["reason"] = f"internal error: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
    row["time_s"] = time.perf_counter() - t0
    return row


def _solve_row(p: Path, analysis: Any, settings: SurveySettings, row: dict[str, Any], out_dir: str | None) -> None:
    import numpy as np

    from cadgen.api import build, solve
    from cadgen.design import design_for_clip

    # The row's analysis is the design's (same clip, same options): the solve does not read and analyse again.
    sol = solve(design_for_clip(p, _name(p), settings.fixed_threshold_rad), fit_workers=1, analysis=analysis)
    rms = [(v, f"{limb} {bone}") for limb, bones in sol.final.items() for bone, v in bones.items()]
    if rms:
        worst = max(rms)
        row.update(median_rms_deg=float(np.median([r for r, _ in rms])), worst_rms_deg=worst[0], worst_bone=worst[1])
    row["parts"] = len(sol.mechanism.parts)
    row["outcome"] = "solved" if sol.ok else "not converged"
    if settings.stage == "build" and out_dir is not None:
        os.environ["CADGEN_SERIAL"] = "1"  # a worker process may not start the build's second process
        res = build(sol, Path(out_dir) / "builds" / _name(p), check_samples=settings.check_samples)
        fig = res.figures
        row["laser_parts"] = fig["laser_parts"]
        if fig["collision"] is not None:
            row.update(collisions=fig["collision"]["collisions"], min_clearance_mm=fig["collision"]["min_clearance_mm"])
        row["outcome"] = "built" if res.ok else "collides"


def _name(p: Path) -> str:
    """A valid automaton name from a clip's file name."""
    import re

    name = re.sub(r"[^A-Za-z0-9_.-]", "_", p.stem)[:64]
    return name if name[:1].isalnum() else ("c" + name)[:64]


def read_labels(path: str | Path) -> dict[str, str]:
    """Clip id -> description from a CSV (``id,description``; a header row is optional).

    Raises:
        InputError: The file cannot be read or has no rows.
    """
    from cadgen_base.files import read_input

    raw = read_input(path, 16 << 20, "labels file")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError("labels file is not UTF-8 text", file=path) from None
    out = {}
    for k, row in enumerate(csv.reader(text.splitlines()), start=1):
        if len(row) < 2 or not row[0].strip():
            continue
        if k == 1 and row[0].strip().lower() in ("id", "clip", "clip_id", "name"):
            continue
        out[row[0].strip()] = ",".join(row[1:]).strip()
    if not out:
        raise InputError("no 'id,description' rows in the labels file", file=path)
    return out


def is_good(description: str) -> bool:
    """Whether a description names a motion type the paper found suited to an automaton."""
    d = description.lower()
    return any(w in d for w in GOOD_WORDS)


def mp_classes(rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The Mp threshold that best separates good motion types (by label) from the rest.

    Returns:
        ``{threshold, precision, recall, f1, good, other}`` for the threshold of best F1 ("Mp >= t: good"),
        or None without labelled clips of both kinds.
    """
    pts = [(r["mp"], is_good(r["label"])) for r in rows if r.get("label") and r.get("mp") is not None]
    good = sum(g for _, g in pts)
    if not pts or good == 0 or good == len(pts):
        return None
    best = None
    for t in sorted({mp for mp, _ in pts}):
        tp = sum(1 for mp, g in pts if mp >= t and g)
        fp = sum(1 for mp, g in pts if mp >= t and not g)
        prec, rec = tp / (tp + fp), tp / good
        f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
        if best is None or f1 > best["f1"]:
            best = {"threshold": t, "precision": prec, "recall": rec, "f1": f1}
    assert best is not None
    return {**best, "good": good, "other": len(pts) - good}


class _Progress:
    """One status line on stderr: done, failed, rate, time left (redrawn in place on a terminal)."""

    def __init__(self, total: int, say: Callable[[str], None] | None) -> None:
        self.total, self.say = total, say
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()
        self._last = -1.0

    def step(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += row["outcome"] == "failed"
        if self.say is None:
            return
        now = time.perf_counter() - self.t0
        rate = self.done / now if now > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        bar = "#" * int(20 * self.done / max(self.total, 1))
        line = (f"survey [{bar:<20}] {self.done}/{self.total} clips, {self.failed} failed, "
                f"{rate * 60:.0f} clips/min" + (f", ~{left:.0f} s left" if math.isfinite(left) else ""))
        if self.tty:
            print("\r" + line, end="" if self.done < self.total else "\n", file=sys.stderr, flush=True)
        elif self.done == self.total or now - self._last >= 2.0:
            self._last = now
            self.say(line)


def run_survey(
    paths: Sequence[str | Path],
    out: str | Path,
    settings: SurveySettings | None = None,
    workers: int = 2,
    scheduler: str | None = None,
    labels: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    client: Any = None,
) -> SurveyResult:
    """Survey every clip under ``paths`` and write survey.csv, survey.json and survey.html into ``out``.

    Args:
        paths: Clips and folders of clips.
        out: The output folder (a new, empty or earlier cadgen survey folder).
        settings: What to put each clip through.
        workers: Worker processes of the LocalCluster; 1 without a scheduler runs the clips here, serially.
        scheduler: Address of a running Dask scheduler (the cluster's own workers are used).
        labels: A CSV of clip id and description.
        progress: Called with status lines.
        client: A ``dask.distributed.Client`` to use as it is (overrides ``workers`` and ``scheduler``).

    Raises:
        InputError: Bad paths, labels, settings or output folder; Dask missing where it is needed.
    """
    from cadgen.outdir import prepare_folder, write_atomic
    from cadgen_base.jsonsafe import dumps as strict_dumps

    s = settings or SurveySettings()
    if s.stage not in STAGES:
        raise InputError(f"--stage must be one of {', '.join(STAGES)}, got {s.stage!r}")
    if not 1 <= workers <= 256:
        raise InputError(f"--workers must be 1..256, got {workers}")
    t0 = time.perf_counter()
    clips = find_clips(paths)
    label_map = read_labels(labels) if labels is not None else {}
    out_dir = prepare_folder(Path(out), "survey output")
    cache = out_dir / "cache"
    cache.mkdir(exist_ok=True)
    say = progress or (lambda _m: None)
    keys = [f"{_sha256(c)}-{s.key()}" for c in clips]
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for i, key in enumerate(keys):
        f = cache / f"{key}.json"
        if f.is_file():
            try:
                rows[i] = {**json.loads(f.read_text()), "clip": clip_id(clips[i]), "path": str(clips[i])}
                continue
            except (OSError, ValueError):
                pass  # a damaged cache entry is computed again
        todo.append(i)
    say(f"{len(clips)} clips, {len(clips) - len(todo)} from the cache, {len(todo)} to {s.stage}")
    bar = _Progress(len(todo), progress)

    def arrived(i: int, row: dict[str, Any]) -> None:
        rows[i] = row
        write_atomic(cache / f"{keys[i]}.json", strict_dumps(row, indent=None))
        bar.step(row)

    engine = "serial"
    if todo:
        if client is None and scheduler is None and workers == 1:
            say("running serially in this process (--workers 1)")
            for i in todo:
                arrived(i, survey_clip(str(clips[i]), s, str(out_dir)))
        else:
            engine = _run_dask(clips, todo, s, out_dir, workers, scheduler, client, arrived, say)
    ordered = tuple(_with_label(rows[i], label_map) for i in range(len(clips)))
    classes = mp_classes(ordered) if label_map else None
    outcome: dict[str, int] = {}
    for r in ordered:
        outcome[r["outcome"]] = outcome.get(r["outcome"], 0) + 1
    files = write_survey(out_dir, ordered, s, classes, outcome, bool(label_map))
    return SurveyResult(ordered, len(todo), tuple(files), classes, time.perf_counter() - t0, engine, outcome)


def _with_label(row: dict[str, Any], labels: dict[str, str]) -> dict[str, Any]:
    out = dict(row)
    out["label"] = labels.get(row["clip"], "")
    out["good_type"] = is_good(out["label"]) if out["label"] else None
    return out


def _run_dask(clips: list[Path], todo: list[int], s: SurveySettings, out_dir: Path, workers: int,
              scheduler: str | None, client: Any, arrived: Callable[[int, dict[str, Any]], None],
              say: Callable[[str], None]) -> str:
    try:
        import dask
        import dask.distributed  # noqa: F401
    except ImportError:
        raise InputError("Dask is not installed: pip install -e \".[survey]\" (or use --workers 1 to run "
                         "serially)") from None

    own = client is None
    cluster = None
    # Workers of a local cluster get quieter housekeeping: with Dask's defaults (a 20 ms event-loop tick, a
    # 10 ms statistical profiler, system and memory monitors every 0.1-0.5 s) a CPU-bound task ran 1.7x
    # slower in a worker than in a plain process on this 2-core machine; with these, as fast.
    with dask.config.set(QUIET_WORKERS):
        return _on_cluster(clips, todo, s, out_dir, workers, scheduler, client, arrived, say, own, cluster)


def _on_cluster(clips: list[Path], todo: list[int], s: SurveySettings, out_dir: Path, workers: int,
                scheduler: str | None, client: Any, arrived: Callable[[int, dict[str, Any]], None],
                say: Callable[[str], None], own: bool, cluster: Any) -> str:
    import logging

    from dask.distributed import Client, LocalCluster, as_completed

    if own:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {scheduler} ({exc})") from None
            engine = f"scheduler {scheduler}"
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
            client = Client(cluster)
            engine = f"LocalCluster({workers} workers)"
    else:
        engine = f"client {client.scheduler.address}"
    say(f"running on {engine}")
    try:
        futures = {}
        for i in todo:
            fut = client.submit(survey_clip, str(clips[i]), s, str(out_dir), key=f"survey-{i}-{clips[i].stem}",
                                retries=3, pure=False)
            futures[fut] = i
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - a task lost past its retries (its workers kept dying)
                row = {"clip": clip_id(clips[i]), "path": str(clips[i]), "stage": s.stage, "outcome": "failed",
                       "reason": f"task failed on the cluster: {type(exc).__name__}: {str(exc)[:160]}"}
            arrived(i, row)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return engine


_COLUMNS = ("clip", "label", "good_type", "outcome", "status", "mp", "period_s", "frames", "planes", "moving_bones",
            "harmonics",
            "median_rms_deg", "worst_rms_deg", "worst_bone", "parts", "laser_parts", "collisions",
            "min_clearance_mm", "reason", "time_s", "path")


def write_survey(out_dir: Path, rows: Sequence[dict[str, Any]], s: SurveySettings, classes: dict[str, Any] | None,
                 outcome: dict[str, int], labelled: bool) -> list[str]:
    """survey.csv, survey.json and survey.html (rows ranked by Mp, best first)."""
    from cadgen.outdir import write_atomic
    from cadgen_base.jsonsafe import dumps

    ranked = sorted(rows, key=lambda r: (r.get("mp") is None, -(r.get("mp") or 0.0), r["clip"]))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(_COLUMNS), extrasaction="ignore")
    w.writeheader()
    for r in ranked:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in _COLUMNS})
    write_atomic(out_dir / "survey.csv", buf.getvalue())
    doc = {"settings": asdict(s), "outcome": outcome, "classes": classes,
           "clips": [{k: r.get(k) for k in _COLUMNS} for r in ranked]}
    write_atomic(out_dir / "survey.json", dumps(doc) + "\n")
    write_atomic(out_dir / "survey.html", _html(ranked, s, classes, outcome, labelled))
    return [str(out_dir / n) for n in ("survey.csv", "survey.json", "survey.html")]


def _mp_plot(rows: Sequence[dict[str, Any]]) -> str:
    """Mp of each labelled clip, good motion types against the rest (base64 PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 2.4), dpi=90)
    for k, (good, colour) in enumerate(((True, "tab:green"), (False, "tab:red"))):
        mps = [r["mp"] for r in rows if r.get("label") and r.get("mp") is not None and is_good(r["label"]) == good]
        ax.scatter(mps, [k] * len(mps), color=colour, alpha=0.7)
    ax.set_yticks([0, 1], ["good types\n(walk, run, exercise, ...)", "other"])
    ax.set_xlabel("Mp (planarity score, smallest limb)")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


_TEMPLATE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>cadgen survey: {{ n }} clips</title>
<style>
body{font-family:system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;font-size:13px}th,td{border:1px solid #ccc;padding:3px 6px;text-align:left}
th{background:#eee;cursor:pointer;user-select:none}th:hover{background:#ddd}
td.num{text-align:right;font-variant-numeric:tabular-nums}tr.failed td{color:#a00}td{vertical-align:middle}
.bar{display:inline-block;height:12px;background:#4a8}
@media print{th{cursor:auto}}
</style></head><body>
<h1>cadgen survey</h1>
<p>{{ n }} clips, stage <b>{{ settings.stage }}</b>. Ranked by Mp (planarity score, higher is more planar; click a
column heading to sort). Outcome:
{% for k, v in outcome.items() %}<b>{{ k }}</b> {{ v }} ({{ '%.0f' % (100 * v / n) }}%){% if not loop.last %}, {% endif %}{% endfor %}.</p>
{% if labelled %}
<h2>Mp against the labels</h2>
<img alt="Mp by motion type" src="data:image/png;base64,{{ mp_plot }}">
{% if classes %}
<p>"Mp &ge; {{ '%.1f' % classes.threshold }}: a good motion type" has precision {{ '%.2f' % classes.precision }} and
recall {{ '%.2f' % classes.recall }} on the {{ classes.good }} good-type and {{ classes.other }} other labelled clips
(good types: descriptions naming {{ good_words }}). The paper's classes (Mp &gt; 10 good, &lt; 2 bad) do not transfer:
cadgen's Mp is scale-free and its scale differs (see the README).</p>
{% else %}
<p>Not enough labelled clips of both kinds to choose a threshold.</p>
{% endif %}
{% endif %}
<h2>Clips</h2>
<table id="t"><thead><tr>
<th>bone angles over the cycle</th>{% for c in columns %}<th data-k="{{ loop.index }}">{{ c }}</th>{% endfor %}
</tr></thead><tbody>
{% for r in rows %}<tr class="{{ r.outcome | replace(' ', '_') }}">
<td>{% if r.thumbnail %}<img alt="" src="data:image/png;base64,{{ r.thumbnail }}">{% endif %}</td>
{% for c in columns %}{% set v = r.get(c) %}<td{% if v is number %} class="num" data-v="{{ v }}"{% endif %}>{% if v is none %}{% elif v is float %}{{ '%.2f' % v }}{% else %}{{ v }}{% endif %}</td>{% endfor %}</tr>
{% endfor %}</tbody></table>
<script>
document.querySelectorAll('#t th[data-k]').forEach(function(th){th.addEventListener('click',function(){
 var k=+th.dataset.k,tb=document.querySelector('#t tbody'),rs=Array.from(tb.rows),asc=th.dataset.asc!=='1';
 rs.sort(function(a,b){var x=a.cells[k],y=b.cells[k],p=x.dataset.v,q=y.dataset.v;
  var c=(p!==undefined&&q!==undefined)?(+p)-(+q):x.textContent.localeCompare(y.textContent);return asc?c:-c;});
 rs.forEach(function(r){tb.appendChild(r);});th.dataset.asc=asc?'1':'0';});});
</script>
</body></html>
"""


def _html(rows: Sequence[dict[str, Any]], s: SurveySettings, classes: dict[str, Any] | None,
          outcome: dict[str, int], labelled: bool) -> str:
    import jinja2

    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    later = {"analyze": ("median_rms_deg", "worst_rms_deg", "worst_bone", "parts", "laser_parts", "collisions",
                         "min_clearance_mm"),
             "solve": ("laser_parts", "collisions", "min_clearance_mm"), "build": ()}[s.stage]
    columns = [c for c in _COLUMNS if c not in ("path", "stage") + later
               and (labelled or c not in ("label", "good_type"))]
    return env.from_string(_TEMPLATE).render(
        n=len(rows), settings=s, outcome=outcome, labelled=labelled, classes=classes, rows=rows, columns=columns,
        mp_plot=_mp_plot(rows) if labelled else "", good_words=", ".join(GOOD_WORDS))
