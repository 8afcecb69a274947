"""The batch report: ``python -m stitchmesh.report --config pipeline.toml --build build``
writes ``<build>/report.md`` and ``<build>/report.csv`` on what every scene's build made and
cost, read back from the files the build left (nothing is recomputed):

- per stage, from ``<stage>.run.json`` (stitchmesh.timed): exit status and wall seconds of its
  last run (a resumed run counts only its own), and the scene's peak memory (the largest
  stage's resident set);
- from the stage files: stitch-mesh faces (the last stitch-mesh file), yarn control points
  (the last yarn file), and from the histories mesh relaxation steps, final residual and
  inverted faces, yarn relaxation steps, final residual and pull-through hits;
- a failed scene's stage and the error line of its log (``<stage>.log``); a stage after a
  failure is "not run"; a stage file that cannot be read fails its scene, named;
- the gauge (stitches and rows per 10 cm) measured on the last yarn file, the relaxed one where
  yarn-relax ran (stitchmesh.fabric.surface_gauge: the one figure computed here, from the file);
- with the ``checks`` output, the yarn checks' figures (stitchmesh.checks: deepest
  penetration, crossings flipped) from ``checks.json``, or their failure from
  ``checks-failed.json``;
- beside every scene that names a row of the paper's Table 2 (``paper = "Glove (Fig.18)"``),
  that row's figures and the ratios ours / paper's (the paper's machine: dual Xeon X5690).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys

import h5py
import numpy as np

from stitchmesh import registry
from stitchmesh.config import load_pipeline
from stitchmesh.formats.atomic import write_text
from stitchmesh.paper_table import TABLE2
from stitchmesh.stagespec import STITCH_MESH, YARN_MODEL, StageSpec

FIRST_COLUMNS = ["scene", "status", "stages", "seconds", "peak_memory_gib", "stitch_faces",
                 "control_points"]
LAST_COLUMNS = ["deepest_penetration", "crossings_flipped", "gauge", "checks", "failure"]
CONVERGENCE = ("steps", "residual", "converged")     # <stage>_steps, ... of a stage's history


def history_stages() -> list[StageSpec]:
    """The installed stages that declare a history, in pipeline order (each has columns)."""
    return [spec for spec in registry.stages().values() if spec.history]


def columns() -> list[str]:
    """The report's columns: the scene's, then per stage with a history its convergence
    columns and the report columns it declares, then the checks' and the failure."""
    per_stage = [name for spec in history_stages()
                 for name in (*(f"{spec.column_prefix}_{c}" for c in CONVERGENCE),
                              *(c.name for c in spec.report_columns))]
    return [*FIRST_COLUMNS, *per_stage, *LAST_COLUMNS]


COLUMNS = columns()


def yarn_relaxation() -> StageSpec | None:
    """The stage that relaxes yarns: the last installed one that writes a yarn-model file and
    keeps a history (its seconds per step stand beside the paper's), None without one."""
    found = [spec for spec in history_stages() if spec.writes == YARN_MODEL]
    return found[-1] if found else None


def _record(folder: str, stage: str) -> dict | None:
    try:
        with open(os.path.join(folder, f"{stage}.run.json"), encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def _error_line(folder: str, stage: str) -> str:
    """The log's last ``<program>: error: ...`` line with the ``fix:`` line after it (else its
    last line)."""
    try:
        with open(os.path.join(folder, f"{stage}.log"), encoding="utf-8", errors="replace") as fh:
            lines = [ln.strip() for ln in fh if ln.strip()]
    except OSError:
        return "no log"
    at = [i for i, ln in enumerate(lines) if ": error:" in ln]
    if not at:
        return (lines or ["(empty log)"])[-1][:300]
    i = at[-1]
    text = lines[i].split(": error:", 1)[1].strip()
    fix = next((ln for ln in lines[i + 1:i + 4] if ln.startswith("fix:")), "")
    return (text + (f" ({fix})" if fix else ""))[:400]


class Unreadable(Exception):
    """A file the build left that cannot be read (truncated, corrupt, not the schema)."""


def _count(path: str, dataset: str) -> int:
    try:
        with h5py.File(path, "r") as fh:
            return int(fh[dataset].shape[0])
    except (OSError, KeyError) as exc:
        raise Unreadable(f"{path}: unreadable ({exc.__class__.__name__}: truncated, corrupt "
                         "or not a stage file); rebuild it (delete it and run make)") from None


def _checks(folder: str, row: dict) -> str:
    """Fill row's checks columns from checks.json / checks-failed.json (stitchmesh.checks);
    returns the failure text, or "" when the checks passed."""
    for name, passed in (("checks.json", True), ("checks-failed.json", False)):
        try:
            with open(os.path.join(folder, name), encoding="utf-8") as fh:
                result = json.load(fh)
        except FileNotFoundError:
            continue
        except (OSError, ValueError):
            return f"checks: {os.path.join(folder, name)} unreadable; rebuild it"
        if "deepest_penetration" in result:
            row["deepest_penetration"] = f"{float(result['deepest_penetration']):.3f}"
        if "crossings_flipped" in result:
            row["crossings_flipped"] = (f"{int(result['crossings_flipped'])} of "
                                        f"{int(result['crossings_checked'])}")
        row["checks"] = "passed" if passed else "failed"
        return "" if passed else "checks: " + "; ".join(result.get("problems", []))[:400]
    rec = _record(folder, "checks")
    if rec is not None and rec.get("exit", 0) != 0:
        row["checks"] = "failed"
        return "checks: " + _error_line(folder, "checks")
    row["checks"] = "not run"
    return ""


def _history(path: str) -> tuple[dict, dict] | None:
    if not os.path.exists(path):
        return None
    from stitchmesh.formats.history import read_history

    try:
        return read_history(path)
    except OSError:
        return None


def _relaxation(folder: str, stage: str, row: dict) -> tuple[dict, dict] | None:
    """Fill row's <stage>_steps, _residual and _converged from the stage's history; returns
    (variables, attributes) of the history, or None without one."""
    h = _history(os.path.join(folder, f"{stage}-history.nc"))
    if h is None:
        return None
    data, attrs = h
    key = registry.get(stage).column_prefix
    row[f"{key}_steps"] = len(data.get("step", []))
    if len(data.get("residual", [])):
        row[f"{key}_residual"] = f"{float(data['residual'][-1]):.3g}"
    row[f"{key}_converged"] = "yes" if int(attrs.get("converged", 0)) else "no"
    return h


def _files(folder: str, done: list[str], row: dict) -> None:
    """Fill row's stitch faces (the last stitch mesh) and control points (the last yarns) from
    the stages in ``done`` (pipeline order); raises Unreadable naming a file that cannot be
    read."""
    for stage in reversed(done):
        if registry.get(stage).writes == STITCH_MESH:
            row["stitch_faces"] = _count(os.path.join(folder, f"{stage}.h5"),
                                         "mesh/face_offsets") - 1
            break
    for stage in reversed(done):
        if registry.get(stage).writes == YARN_MODEL:
            path = os.path.join(folder, f"{stage}.h5")
            row["control_points"] = _count(path, "yarns/point_position")
            row["gauge"] = _gauge(path)
            break


def _gauge(path: str) -> str:
    """"20.0 sts x 25.0 rows / 10 cm" measured on the yarns of ``path`` (the relaxed ones
    where yarn-relax ran: stitchmesh.fabric.surface_gauge, loop centroid to loop centroid
    along the surface); raises Unreadable if the file cannot be read."""
    from stitchmesh.catalog import read_checked
    from stitchmesh.errors import StitchMeshError
    from stitchmesh.fabric import surface_gauge
    from stitchmesh.formats.hdf5 import KIND_YARN

    try:
        sf = read_checked(path, expect=(KIND_YARN,))
        stitches, rows = surface_gauge(sf)
    except (OSError, StitchMeshError) as exc:
        raise Unreadable(f"{path}: {exc}") from None
    per = ("100 units" if str(sf.attrs.get("units", "unitless")) == "unitless"  # no scale
           else "10 cm")
    return f"{stitches:.1f} sts x {rows:.1f} rows / {per}"


def scene_row(build: str, scene) -> dict:
    """One scene's figures (COLUMNS) from what its build left in ``build``/<scene>."""
    folder = os.path.join(build, scene.name)
    row = {k: "" for k in COLUMNS}
    row["scene"] = scene.name
    seconds, peak, done, failure = {}, 0, [], ""
    if isinstance(scene.input, str) and not os.path.exists(scene.input):
        failure = f"input: {scene.input} not found"
    for stage in scene.stages:
        rec = _record(folder, stage)
        made = os.path.exists(os.path.join(folder, f"{stage}.h5"))
        if failure:
            break
        if rec is not None and rec.get("exit", 0) != 0:
            failure = f"{stage}: " + (f"interrupted by {rec['signal']}" if rec.get("signal")
                                      else _error_line(folder, stage))
            break
        if not made:
            break
        done.append(stage)
        if rec is not None:
            seconds[stage] = float(rec.get("seconds", 0.0))
            peak = max(peak, int(rec.get("peak_memory_bytes", 0)))
    complete = len(done) == len(scene.stages)
    try:
        _files(folder, done, row)
    except Unreadable as exc:
        failure = failure or str(exc)
    if complete and not failure and "checks" in scene.outputs:
        failure = _checks(folder, row)
        if row["checks"] == "not run":
            complete = False
    row["status"] = ("failed" if failure else "ok" if complete
                     else "not built" if not done else "incomplete")
    row["failure"] = failure
    row["stages"] = " ".join(f"{s}={seconds[s]:.1f}" for s in done if s in seconds)
    row["seconds"] = f"{sum(seconds.values()):.1f}" if seconds else ""
    row["peak_memory_gib"] = f"{peak / 2 ** 30:.2f}" if peak else ""
    for spec in history_stages():
        if spec.name in done and (h := _relaxation(folder, spec.name, row)):
            _declared_columns(spec, h, row)
    if (relaxation := yarn_relaxation()) is not None:
        _resumed(folder, relaxation.name, row)
    return row


def _declared_columns(spec: StageSpec, history: tuple[dict, dict], row: dict) -> None:
    """Fill row's report columns that ``spec`` declares from its history (variables,
    attributes)."""
    data, attrs = history
    for column in spec.report_columns:
        if column.attribute:
            row[column.name] = int(attrs.get(column.attribute, 0))
        elif column.total in data:
            row[column.name] = int(np.sum(data[column.total]))


def _resumed(folder: str, stage: str, row: dict) -> None:
    """Mark the row ``_resumed`` where ``stage``'s log says its last run continued an earlier
    one (its seconds per step are then not the run's)."""
    try:
        with open(os.path.join(folder, f"{stage}.log"), encoding="utf-8", errors="replace") as fh:
            row["_resumed"] = "resuming at step" in fh.read()
    except OSError:
        pass


def paper_rows(rows: list[dict], scenes: dict) -> list[list[str]]:
    """Table 2 beside the scenes that name a row: the paper's faces, control points and mesh
    relaxation time, ours, and the ratios."""
    out = []
    for row in rows:
        name = scenes[row["scene"]].paper
        if not name:
            continue
        faces, points, mesh_s, yarn_step, _, yarn_total = TABLE2[name]
        ours_faces = row["stitch_faces"] or 0
        ours_points = row["control_points"] or 0
        total = (mesh_s + yarn_total) / 60
        ours_total = float(row["seconds"]) / 60 if row["seconds"] else 0.0
        step = _yarn_seconds_per_step(row)
        out.append([row["scene"], name, f"{faces:,}", f"{ours_faces:,}" if ours_faces else "",
                    f"{ours_faces / faces:.2f}" if ours_faces else "", f"{points:,}",
                    f"{ours_points:,}" if ours_points else "",
                    f"{ours_points / points:.2f}" if ours_points else "",
                    f"{yarn_step:.0f}", f"{step:.2f}" if step else "",
                    f"{step / yarn_step:.4f}" if step else "",
                    f"{total:.0f}", f"{ours_total:.1f}" if ours_total else "",
                    f"{ours_total / total:.4f}" if ours_total else ""])
    return out


def _yarn_seconds_per_step(row: dict) -> float:
    """The yarn relaxation's (yarn_relaxation()) seconds per step in the scene's last run (0
    when it did not run, or resumed an earlier run, whose time the record does not hold)."""
    relaxation = yarn_relaxation()
    if row.get("_resumed") or relaxation is None:
        return 0.0
    steps = row[f"{relaxation.column_prefix}_steps"]
    for part in row["stages"].split():
        stage, _, sec = part.partition("=")
        if stage == relaxation.name and steps:
            return float(sec) / int(steps)
    return 0.0


def markdown(rows: list[dict], scenes: dict) -> str:
    lines = ["# stitchmesh batch report", "",
             f"{sum(r['status'] == 'ok' for r in rows)} of {len(rows)} scenes built; "
             f"{sum(r['status'] == 'failed' for r in rows)} failed.", "",
             "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        lines.append("| " + " | ".join(str(r[c]).replace("|", "/") for c in COLUMNS) + " |")
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        lines += ["", "## Failures", ""]
        lines += [f"- **{r['scene']}**: {r['failure']}" for r in failed]
    table = paper_rows(rows, scenes)
    if table:
        lines += ["", "## Against the paper's Table 2",
                  "", "The paper's machine: dual Intel Xeon X5690 @ 3.46 GHz, 48 GB; ours: this "
                  f"machine ({os.cpu_count()} cores). Ratios are ours / the paper's.", "",
                  "| scene | paper row | faces (paper) | faces (ours) | ratio | control points "
                  "(paper) | control points (ours) | ratio | yarn s/step (paper) | yarn s/step "
                  "(ours) | ratio | total minutes (paper) | total minutes (ours) | ratio |",
                  "|" + "---|" * 14]
        lines += ["| " + " | ".join(x) + " |" for x in table]
    return "\n".join(lines) + "\n"


def write_report(config: str, build: str, names: list[str] | None = None) -> list[dict]:
    """Write <build>/report.md and report.csv; returns the rows."""
    pipe = load_pipeline(config)
    names = names or list(pipe.scenes)
    rows = [scene_row(build, pipe.scenes[n]) for n in names]
    os.makedirs(build, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    for name, text in (("report.csv", buf.getvalue()), ("report.md", markdown(rows, pipe.scenes))):
        write_text(os.path.join(build, name), text)
    return rows


def where(config: str, build: str, name: str | None) -> str:
    """What one scene's build made, and how to open it in ParaView (``make`` prints it)."""
    pipe = load_pipeline(config)
    scene = pipe.scene(name)
    folder = os.path.join(build, scene.name)
    # only the views of this scene's stages (a folder may keep those of stages it once had)
    views = sorted(f for f in os.listdir(folder) if f.endswith((".vtu", ".vtp"))
                   and any(f.startswith(s) and f[len(s)] in "-." for s in scene.stages)) \
        if os.path.isdir(folder) else []
    files = [s for s in scene.stages if os.path.exists(os.path.join(folder, f"{s}.h5"))]
    lines = [f"scene {scene.name}: {len(files)} of {len(scene.stages)} stages built in {folder}/"]
    lines += [f"  {s}.h5" for s in files]
    for name in ("checks.json", "checks-failed.json"):
        if "checks" in scene.outputs and os.path.exists(os.path.join(folder, name)):
            lines.append(f"  {name} (the yarn checks, stitchmesh-checks)")
    if views:
        from stitchmesh.paraview_script import write_script

        opener = write_script(scene.name, folder, files)
        last = next((v for v in (f"{files[-1]}.vtp", f"{files[-1]}.vtu") if v in views),
                    views[-1]) if files else views[-1]
        lines += [f"  views: {' '.join(views)}",
                  f"open in ParaView: paraview {os.path.join(folder, last)} (File > Open "
                  "takes every .vtu/.vtp there; colour by stitch_type, stretch or kind; yarns "
                  "as tubes: Filters > Tube)"]
        if opener:
            lines.append(f"  or every stage at once, coloured, yarns as tubes: paraview "
                         f"--script={opener}")
    pictures = os.path.join(build, "pictures")
    if os.path.isdir(pictures):
        pngs = sorted(f for f in os.listdir(pictures) if f.startswith(scene.name + "-")
                      and any(f[len(scene.name) + 1:].startswith(s + x) for s in scene.stages
                              for x in "-."))
        if pngs:
            lines.append(f"  pictures: {pictures}/{{{','.join(pngs)}}}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stitchmesh.report", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="pipeline.toml")
    parser.add_argument("--build", default="build")
    parser.add_argument("--scenes", nargs="*", help="scene names (default: all)")
    parser.add_argument("--where", metavar="SCENE", nargs="?", const="",
                        help="print what one scene's build made and how to open it instead")
    args = parser.parse_args(argv)
    from stitchmesh.errors import StitchMeshError

    if args.where is not None:
        try:
            print(where(args.config, args.build, args.where or None))
        except StitchMeshError as err:
            print(f"stitchmesh.report: error: {err}", file=sys.stderr)
            return 2
        return 0

    try:
        rows = write_report(args.config, args.build, args.scenes or None)
    except StitchMeshError as err:
        print(f"stitchmesh.report: error: {err}", file=sys.stderr)
        return 2
    failed = [r for r in rows if r["status"] == "failed"]
    counts = {k: sum(r["status"] == k for r in rows) for k in ("ok", "incomplete", "not built")}
    print(f"report: {args.build}/report.md and report.csv ({counts['ok']} of {len(rows)} scenes "
          f"built, {len(failed)} failed, {counts['incomplete']} incomplete, "
          f"{counts['not built']} not built)", file=sys.stderr)
    for r in failed:
        print(f"  FAILED {r['scene']}: {r['failure']}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
