"""Parameter sweeps: ``hydro sweep``, one ``hydro run`` per point of a grid, run by Dask.

    hydro sweep SCENE --grid KEY=V1,V2,... [--grid ...] [--set KEY=VALUE ...] --out DIR
                [--scheduler ADDRESS] [--workers N] [--threads-per-worker T] [--metric NAME]
    hydro sweep SWEEP.toml --out DIR           # scene, [grid] and [set] from a file

The points are the Cartesian product of the grids (the first grid varies slowest). Each
point is an ordinary run folder ``DIR/<name>`` (params.toml, run.log, snapshots; the name
is the point's values, e.g. ``cooling.model=A__ic.n=400``), run by :func:`run_point` on a
Dask worker: a new folder starts, a folder whose last snapshot is before run.t_end is
resumed (Runner's --resume), a folder that has reached run.t_end is skipped. Each folder
also holds ``sweep_point.json`` (the energy at the start, the accumulated wall time and the
last result). A running point sends progress events (t, ETA) to the driver; a finished one
adds its scene's headline numbers (hydro.summary) to its result. The driver writes
``DIR/sweep.json``, ``DIR/sweep.csv``, ``DIR/sweep.png`` and ``DIR/sweep_series.png``.

Without --scheduler the points run on a ``distributed.LocalCluster`` of worker processes
(one point at a time per worker, NUMBA_NUM_THREADS = T in each worker), with at most as
many workers x threads as the machine has cores; with it, on any Dask scheduler's workers,
which must see DIR (a shared filesystem) and have hydro installed.
"""
from __future__ import annotations

import argparse
import csv
import itertools
import json
import os
import re
import signal
import time
import tomllib
from pathlib import Path

from .schema import InputError

SWEEP_HELP = """\
Run a scene at every point of a parameter grid, each point an ordinary run folder
DIR/<name> (see 'hydro run --help'), in parallel on Dask workers.

  hydro sweep two-phase-box-small --grid effects.cooling.eps=0.04,0.05,0.06 \\
        --grid ic.n=1000,2000 --set run.t_end='10 Myr' --out runs/eps-sweep

--grid KEY=V1,V2,... takes the keys of --set (values in TOML or plain text; commas inside
quotes or brackets do not split). Instead of SCENE, a sweep file (TOML) may give it all:

  scene = "two-phase-box-small"
  [grid]
  "effects.cooling.eps" = [0.04, 0.05, 0.06]
  "ic.n" = [1000, 2000]
  [set]
  "run.t_end" = "10 Myr"

(flags add to the file). Rerunning the same sweep skips the points that have reached
run.t_end and resumes the others from their last snapshot; a failing point is reported
and the others go on. Ctrl-C or SIGTERM cancels the points not started and asks the running
ones to stop with a snapshot (a STOP file in their folder). A running point prints
'NAME: running t = ... / t_end (P %), ETA ...' at each further 10 % of run.t_end. Results:
DIR/sweep.json, DIR/sweep.csv (with the scene's headline numbers: R_K for Sedov, SFR_mean
and SFR_peak with star formation, the effects' diagnostics), the figure DIR/sweep.png
(--metric against the first grid key, one line per value of the second) and
DIR/sweep_series.png (every point's SFR(t), else its first diagnostic or step count against
t). Needs Dask: pip install -e ".[sweep]".
"""

POINT_FILE = "sweep_point.json"
TOPIC = "hydro-sweep"
GENERIC = ("t", "steps", "n_particles", "energy_rel_error")
#: a point reports its progress at each further PROGRESS_STEP of run.t_end, and at least
#: every PROGRESS_HEARTBEAT_S of wall time [s]; the reports come with run.log lines, so a
#: point reports at most every run.log_every steps
PROGRESS_STEP = 0.1
PROGRESS_HEARTBEAT_S = 60.0


# ------------------------------------------------------------------ grids and names
def split_values(text: str) -> list[str]:
    """'A,B,"x,y",[1,2]' -> ['A', 'B', '"x,y"', '[1,2]']: commas outside quotes and
    brackets separate values."""
    out, cur, depth, quote = [], "", 0, None
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    out.append(cur.strip())
    return out


def parse_grid(texts) -> dict[str, list[str]]:
    """--grid KEY=V1,V2 flags -> {KEY: [value texts]} (in the order given)."""
    grid = {}
    for text in texts:
        if "=" not in text or not text.split("=", 1)[0].strip():
            raise InputError(f"--grid {text!r}: expected section.key=V1,V2,..., e.g. "
                             "--grid ic.n=400,800")
        key, values = (s.strip() for s in text.split("=", 1))
        vals = split_values(values)
        if not all(vals):
            raise InputError(f"--grid {text!r}: an empty value; separate values by commas")
        if key in grid:
            raise InputError(f"--grid {key} given twice; list all its values in one --grid")
        grid[key] = vals
    return grid


def _literal(v) -> str:
    """A TOML value as the text --set takes."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_literal(x) for x in v) + "]"
    if isinstance(v, str):
        return json.dumps(v)
    raise InputError(f"sweep file: value {v!r} is not a number, string, boolean or list")


def _flatten(d: dict, prefix="") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def read_sweep_file(path) -> tuple[str, dict[str, list[str]], list[str]]:
    """(scene, grid, set) of a sweep file (see SWEEP_HELP)."""
    try:
        d = tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML: {e}") from None
    unknown = set(d) - {"scene", "grid", "set"}
    if unknown or not isinstance(d.get("scene"), str) or not isinstance(d.get("grid"), dict):
        raise InputError(f"{path}: a sweep file has scene = \"NAME or path\", a [grid] table "
                         f"of key = [values] and an optional [set] table"
                         f"{'; unknown: ' + ', '.join(sorted(unknown)) if unknown else ''}")
    grid = {}
    for k, v in _flatten(d["grid"]).items():
        vals = v if isinstance(v, list) else [v]
        if not vals:
            raise InputError(f"{path}: [grid] {k} has no values")
        grid[k] = [_literal(x) for x in vals]
    sets = [f"{k}={_literal(v)}" for k, v in _flatten(d.get("set", {})).items()]
    scene = d["scene"]
    if ("/" in scene or scene.endswith(".toml")) and not Path(scene).is_absolute():
        scene = str(Path(path).parent / scene)      # relative to the sweep file
    return scene, grid, sets


def _value_text(text: str) -> str:
    """The value of a --set text as it reads in a folder name ('2 Myr', A, 400)."""
    from .scene import _parse_override
    _, v = _parse_override(f"x.y={text}")
    return str(v).lower() if isinstance(v, bool) else str(v)


def point_name(values: dict[str, str]) -> str:
    """Folder name of a point: key=value pairs joined by '__', 'effects.' dropped, every
    character outside [A-Za-z0-9._=+-] replaced by '_'."""
    parts = [f"{k.removeprefix('effects.')}={_value_text(v)}" for k, v in values.items()]
    return re.sub(r"[^A-Za-z0-9._=+-]", "_", "__".join(parts))


def expand(grid: dict[str, list[str]]) -> list[dict[str, str]]:
    """The Cartesian product of the grids as [{key: value text}] (first key slowest);
    InputError if two points would share a folder name."""
    points = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())]
    names = {}
    for p in points:
        n = point_name(p)
        if n in names:
            raise InputError(f"--grid: the points {names[n]} and {p} both map to the folder "
                             f"name {n!r}; make the values differ in letters or digits")
        names[n] = p
    return points


# ------------------------------------------------------------------ one point (on a worker)
def _emit(msg: dict) -> None:
    """Send a progress event to the driver (ignored outside a Dask worker)."""
    try:
        from distributed import get_worker
        get_worker().log_event(TOPIC, msg)
    except Exception:
        pass


def _progress_reporter(name: str, runner):
    """Runner's progress callback for a point: a 'progress' event (t, run.t_end, percent,
    ETA [s] at this session's rate) at each further PROGRESS_STEP of t_end or after
    PROGRESS_HEARTBEAT_S without one; none at t_end (the done line follows)."""
    from .run import _fmt_time, eta_seconds
    t0, units = runner.sim.t, runner.sim.units
    last = {"mark": -1, "wall": 0.0}

    def progress(t, t_end, wall):
        frac = t / t_end if t_end > 0 else 1.0
        mark = int(frac / PROGRESS_STEP + 1e-9)
        if frac >= 1 - 1e-12 or (mark <= last["mark"] and
                                 wall < last["wall"] + PROGRESS_HEARTBEAT_S):
            return
        last.update(mark=mark, wall=wall)
        _emit({"name": name, "event": "progress", "t_text": _fmt_time(t, units),
               "t_end_text": _fmt_time(t_end, units), "percent": 100 * frac,
               "eta_s": eta_seconds(t, t0, t_end, wall)})
    return progress


def _folder_state(out: Path, resolved: dict) -> tuple[str, float | None]:
    """'new', 'resume' or 'finished' (the last snapshot has reached run.t_end with the same
    scene) and the last snapshot's time."""
    from . import scene as S
    from .run import run_id_of, scene_differences
    snaps = sorted(out.glob("snapshot_[0-9][0-9][0-9][0-9].hdf5")) if out.is_dir() else []
    if not snaps:
        return "new", None                 # (a run that died before its first snapshot)
    if not (out / "params.toml").exists():
        return "resume", None              # Runner refuses it: nothing is deleted
    _, t_last = run_id_of(snaps[-1])
    try:
        saved = tomllib.loads((out / "params.toml").read_text())
    except tomllib.TOMLDecodeError:
        return "resume", t_last                        # Runner reports the broken file
    if scene_differences(saved, resolved):
        return "resume", t_last                        # Runner reports the differences
    t_end = S.quantities(resolved)["run"]["t_end"]
    return ("finished" if t_last >= t_end * (1 - 1e-12) else "resume"), t_last


def _read_point_file(out: Path) -> dict:
    try:
        return json.loads((out / POINT_FILE).read_text())
    except (OSError, ValueError):
        return {}


def _one_line(e: Exception, typed=True) -> str:
    """The first line of an exception's message, after its type name if ``typed``."""
    line = str(e).splitlines()[0] if str(e) else ""
    return f"{type(e).__name__}: {line}" if typed else line


def _conserved(sim) -> float:
    e = sim.energy()
    return e["total"] - e["injected"]


def run_point(scene: str, overrides: list[str], out: str, name: str) -> dict:
    """Run (or resume, or skip) one point: what a Dask worker executes. Returns the result
    dict (never raises: a failure is status 'failed' with the one-line error)."""
    wall0 = time.time()
    res = {"name": name, "status": "failed", "start": "", "error": "", "wall_s": 0.0}
    try:
        from . import scene as S                  # hydro is imported inside the worker
        from . import units as U
        from .run import Runner, _fmt_time
        from .summary import summary
        outp = Path(out)
        resolved = S.load(scene, overrides)
        state, t_last = _folder_state(outp, resolved)
        saved = _read_point_file(outp)
        if state == "finished":
            last = saved.get("result", {})
            return {**res, **{k: v for k, v in last.items() if k not in ("status", "start")},
                    "name": name, "status": "skipped", "start": "finished before",
                    "wall_s": last.get("wall_s", 0.0)}
        res["start"] = "fresh"
        if state == "resume":
            system = U.get_system(resolved["units"]["system"])
            res["start"] = ("resumed" if t_last is None else
                            f"resumed at t = {_fmt_time(t_last, system)}")
        _emit({"name": name, "event": "start", "start": res["start"]})
        # a new point may overwrite the params.toml and run.log of a run that died before
        # its first snapshot, never snapshots
        runner = Runner(resolved, out=outp, resume=(state == "resume"), quiet=True,
                        overwrite=(state == "new"))
        runner.progress = _progress_reporter(name, runner)
        if state == "new":
            saved = {"energy0": _conserved(runner.sim), "wall_s": 0.0}
            (outp / POINT_FILE).write_text(json.dumps(saved))
        code = runner.run()
        sim = runner.sim
        finished = sim.t >= runner.t_end * (1 - 1e-12)
        res["status"] = "done" if finished else "stopped"
        if code:
            res["error"] = f"exit status {code}"
        e0 = saved.get("energy0")
        e1 = _conserved(sim)
        res.update(t=float(sim.t), t_text=_fmt_time(sim.t, sim.units), steps=int(sim.step_count),
                   n_particles=int(sim.particles.n),
                   energy_rel_error=(abs(e1 - e0) / abs(e0) if e0 else None))
        diag = {}
        for e in sim._hooks["diagnostics"]:
            diag.update(e.diagnostics(sim))
        res["diagnostics"] = {k: float(v) for k, v in diag.items()}
        try:                                   # a finished run stays done without them
            res["summary"] = summary(sim, resolved, outp)
        except Exception as e:
            res["error"] = f"summary: {_one_line(e)}"
        import numba
        res["numba_threads"] = numba.get_num_threads()
        res["wall_s"] = time.time() - wall0
        saved["wall_s"] = saved.get("wall_s", 0.0) + res["wall_s"]
        saved["result"] = {**res, "wall_s": saved["wall_s"]}
        (outp / POINT_FILE).write_text(json.dumps(saved))
    except Exception as e:                       # one point's failure must not stop the rest
        from .simulation import SimulationError
        res["error"] = (_one_line(e, typed=False)
                        if isinstance(e, (InputError, SimulationError)) else _one_line(e))
        res["status"] = "failed"
        res["wall_s"] = time.time() - wall0
    return res


# ------------------------------------------------------------------ the driver
def _distributed():
    try:
        import distributed
    except ImportError:
        raise InputError('hydro sweep needs Dask: pip install -e ".[sweep]" (or pip install '
                         '"dask[distributed]")') from None
    return distributed


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                       # pragma: no cover - not Linux
        return os.cpu_count() or 1


def local_size(n_points: int, workers=None, threads=None, ncores=None) -> tuple[int, int]:
    """(workers, numba threads per worker) of a LocalCluster: workers x threads <= cores."""
    ncores = ncores or cores()
    if workers is None and threads is None:
        workers = max(1, min(n_points, ncores))
    if workers is None:
        workers = max(1, min(n_points, ncores // threads))
    if threads is None:
        threads = max(1, ncores // workers)
    return workers, threads


def _line(r: dict) -> str:
    if r["status"] == "failed":
        return f"{r['name']}: FAILED after {r['wall_s']:.1f} s: {r['error']}"
    what = {"done": "done", "stopped": "stopped", "skipped": "skipped (finished before)"}
    return (f"{r['name']}: {what.get(r['status'], r['status'])} at t = {r.get('t_text', '?')}, "
            f"{r.get('steps', '?')} steps, wall {r['wall_s']:.1f} s")


def _progress_line(msg: dict) -> str:
    from .run import _fmt_duration
    eta = msg["eta_s"]
    return (f"{msg['name']}: running t = {msg['t_text']} / {msg['t_end_text']} "
            f"({msg['percent']:.0f} %), ETA {_fmt_duration(eta) if eta == eta else '?'}")


def _echo(line: str) -> None:
    print(line, flush=True)


def sweep(scene, grid, sets, out, scheduler=None, workers=None, threads=None, metric=None,
          echo=_echo) -> list[dict]:
    """Run every point of ``grid`` (see module docstring); returns the result dicts (in
    grid order) after writing sweep.json, sweep.csv and sweep.png into ``out``."""
    from . import scene as S
    distributed = _distributed()
    if not grid:
        raise InputError("hydro sweep: no --grid given (e.g. --grid ic.n=400,800)")
    S.load(scene, sets)                          # the scene and --set are fine (else exit 2)
    sc = str(scene)
    if ("/" in sc or sc.endswith(".toml")) and Path(sc).is_file():
        scene = str(Path(sc).resolve())          # workers may run elsewhere
    points = expand(grid)
    errors = []
    for p in points:                             # a grid that fails at every point: exit 2
        try:
            S.load(scene, list(sets) + [f"{k}={v}" for k, v in p.items()])
        except InputError as e:
            errors.append(e)
    if len(errors) == len(points):
        raise InputError(f"every point of the grid fails, e.g. {point_name(points[0])}: "
                         f"{errors[0]}")
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    names = [point_name(p) for p in points]
    cluster = None
    if scheduler is None:
        workers, threads = local_size(len(points), workers, threads)
        if workers * threads > cores():
            echo(f"warning: {workers} workers x {threads} threads > {cores()} cores")
        cluster = distributed.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True,
            env={"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": "1"},
            dashboard_address=":0")
        where = f"LocalCluster of {workers} workers x {threads} numba threads"
    else:
        where = f"scheduler {scheduler}"
    client = distributed.Client(cluster if cluster is not None else scheduler)
    stop = {"sig": None, "count": 0}
    started = set()
    results = {}

    def on_event(event):
        msg = event[1] if isinstance(event, tuple) else event
        if isinstance(msg, dict) and msg.get("event") == "start":
            started.add(msg["name"])
            echo(f"{msg['name']}: started ({msg['start']})")
        elif isinstance(msg, dict) and msg.get("event") == "progress":
            echo(_progress_line(msg))

    def on_signal(signum, frame):
        stop["sig"] = signum
        stop["count"] += 1

    old = {}
    try:
        echo(f"hydro sweep: {len(points)} points on {where}; dashboard "
             f"{client.dashboard_link or 'none'}{_bokeh_note(cluster)}")
        client.subscribe_topic(TOPIC, on_event)
        if threading_main():
            old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        futures = {}
        for p, name in zip(points, names):
            ov = list(sets) + [f"{k}={v}" for k, v in p.items()]
            f = client.submit(run_point, scene, ov, str(out / name), name, pure=False,
                              key=f"hydro-point-{name}-{os.getpid()}-{time.time_ns()}")
            futures[f] = name
        pending = set(futures)
        stopping, stop_files = False, set()
        while pending:
            done = {f for f in pending if f.done()}
            pending -= done
            if not done:
                time.sleep(0.2)
            for f in done:
                r = _collect(f, futures[f])
                results[r["name"]] = r
                echo(_line(r))
            if stop["sig"] is None:
                continue
            if not stopping:
                stopping = True
                echo(f"hydro sweep: {signal.Signals(stop['sig']).name}: cancelling the points "
                     "not started, asking the running ones to stop with a snapshot (again: "
                     "quit without waiting)")
                for f in list(pending):
                    if futures[f] not in started:
                        f.cancel()
                        pending.discard(f)
                        results[futures[f]] = {"name": futures[f], "status": "cancelled",
                                               "start": "", "error": "", "wall_s": 0.0}
            if stop["count"] > 1:
                break
            for f in pending:                     # a point still building gets it later
                folder = out / futures[f]
                if folder not in stop_files and (folder / "params.toml").exists():
                    (folder / "STOP").touch()
                    stop_files.add(folder)
        for folder in stop_files:                 # a point that never saw its STOP file
            (folder / "STOP").unlink(missing_ok=True)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        client.close()
        if cluster is not None:
            cluster.close()
    ordered = []
    for p, name in zip(points, names):
        r = results.get(name, {"name": name, "status": "cancelled", "start": "", "error": "",
                               "wall_s": 0.0})
        ordered.append({**r, "params": {k: _value_text(v) for k, v in p.items()},
                        "folder": name})
    write_results(out, scene, grid, sets, ordered, metric, echo)
    if stop["sig"] is not None:
        raise KeyboardInterrupt(stop["sig"])
    return ordered


def _bokeh_note(cluster) -> str:
    """The local dashboard only shows its plots with bokeh installed."""
    if cluster is None:
        return ""
    from importlib.util import find_spec
    return "" if find_spec("bokeh") else " (its plots need bokeh: pip install bokeh)"


def threading_main() -> bool:
    import threading
    return threading.current_thread() is threading.main_thread()


def _collect(f, name) -> dict:
    try:
        return f.result()
    except Exception as e:                        # the worker died, the task was lost, ...
        return {"name": name, "status": "failed", "start": "", "error": _one_line(e),
                "wall_s": 0.0}


# ------------------------------------------------------------------ results
def number_names(results, part) -> list[str]:
    """The keys of the results' ``part`` ("summary" or "diagnostics"), first seen first."""
    return list(dict.fromkeys(k for r in results for k in r.get(part, {})))


def write_results(out: Path, scene, grid, sets, results, metric=None, echo=_echo) -> None:
    """sweep.json, sweep.csv, sweep.png (``metric`` against the grid) and sweep_series.png."""
    summ = number_names(results, "summary")
    diag = [k for k in number_names(results, "diagnostics") if k not in summ]
    numbers = [*summ, *diag]
    (out / "sweep.json").write_text(json.dumps(
        {"scene": str(scene), "grid": {k: [_value_text(v) for v in vals]
                                       for k, vals in grid.items()},
         "set": list(sets), "points": results}, indent=1))
    cols = (["name", *grid, "status", "start", "wall_s", *GENERIC, *numbers, "error"])
    with open(out / "sweep.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in results:
            row = {**r, **r["params"], **r.get("diagnostics", {}), **r.get("summary", {})}
            w.writerow(["" if row.get(c) is None else row.get(c, "") for c in cols])
    default = numbers[0] if numbers else "energy_rel_error"
    if metric is not None and metric not in (*GENERIC, "wall_s", *numbers):
        echo(f"warning: --metric {metric!r} is not a result of this sweep (one of "
             f"{', '.join((*GENERIC, 'wall_s', *numbers))}); the figure shows {default}")
        metric = None
    metric = metric or default
    plot(out / "sweep.png", grid, results, metric)
    series = plot_series(out / "sweep_series.png", out, results, diag, echo)
    n_ok = sum(r["status"] in ("done", "skipped") for r in results)
    echo(f"hydro sweep: {n_ok}/{len(results)} points finished; wrote {out / 'sweep.json'}, "
         f"sweep.csv, sweep.png ({metric}), sweep_series.png ({series})")


def _value(r, metric) -> float:
    v = {**r.get("diagnostics", {}), **r.get("summary", {})}.get(metric, r.get(metric))
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def _label(r, keys) -> str:
    """A point's grid values as a legend label ('effects.' dropped)."""
    return ", ".join(f"{k.removeprefix('effects.')}={r['params'][k]}" for k in keys)


def _point_params(folder: Path) -> dict | None:
    try:
        return tomllib.loads((folder / "params.toml").read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return None


def plot_series(path, out: Path, results, diag, echo=_echo) -> str:
    """All points on one plot, one line each, labelled by its grid values: SFR(t) [Msun/yr]
    in 10 Myr bins of the star-formation event logs (hydro.analysis.sfr) when the points
    form stars, else the first of the diagnostics ``diag`` in the run.log progress lines
    (hydro.analysis.runlog), else the step count (the cost), against t. A point without data (not
    run, no log, no physical units for the SFR) is left out with a note. Returns what is
    plotted, e.g. 'SFR(t)'."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from . import units as U
    from .analysis.runlog import log_series
    from .analysis.sfr import run_sfr_history
    from .summary import SFR_BIN_MYR, time_myr
    params = {r["name"]: _point_params(out / r["folder"]) for r in results}
    sf = any(p is not None and "star_formation" in p.get("effects", {})
             for p in params.values())
    logs = {} if sf else {r["name"]: log_series(out / r["folder"]) for r in results}
    logged = {k for v in logs.values() for k in v}
    key = "SFR" if sf else next((k for k in diag if k in logged), "step")
    keys = list(results[0]["params"]) if results else []
    fig, ax = plt.subplots(figsize=(6, 4))
    physical, plotted = None, 0
    for r in results:
        par, why = params[r["name"]], None
        if par is None or r.get("t") is None:
            why = f"status {r['status']}, no finished run"
        elif sf:
            units = U.get_system(par["units"]["system"])
            hist = (run_sfr_history(out / r["folder"], time_myr(r["t"], units), units,
                                    SFR_BIN_MYR)
                    if "star_formation" in par.get("effects", {}) else None)
            if hist is None:
                why = "no star formation in physical units"
            else:
                ax.stairs(hist[1], hist[0], label=_label(r, keys))
        elif logs[r["name"]].get(key) is None:
            why = f"no {key} in its run.log"
        else:
            ax.plot(logs[r["name"]]["t"], logs[r["name"]][key], label=_label(r, keys))
        if why:
            echo(f"sweep_series.png: {r['name']} left out ({why})")
            continue
        plotted += 1
        physical = physical or par["units"]["system"] != "none"
    ax.set_xlabel("t [Myr]" if physical else "t")
    ax.set_ylabel("SFR [Msun/yr]" if sf else key)
    if plotted:
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no point has data", ha="center", transform=ax.transAxes)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return f"{key}(t)"


def plot(path, grid, results, metric) -> None:
    """``metric`` against the first grid key, one line per value of the other keys."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = list(grid)
    xs = [_value_text(v) for v in grid[keys[0]]]
    try:
        xnum = [float(x) for x in xs]
    except ValueError:
        xnum = list(range(len(xs)))
    fig, ax = plt.subplots(figsize=(6, 4))
    lines = {}
    for r in results:
        label = _label(r, keys[1:]) or metric
        lines.setdefault(label, {})[r["params"][keys[0]]] = _value(r, metric)
    for label, vals in lines.items():
        ax.plot(xnum, [vals.get(x, float("nan")) for x in xs], "o-", label=label)
    ax.set_xticks(xnum, xs)
    ax.set_xlabel(keys[0])
    ax.set_ylabel(metric)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------ command line
def cmd_sweep(args) -> int:
    scene, grid, sets = args.scene, {}, []
    path = Path(args.scene)
    if args.scene.endswith(".toml") and path.is_file():
        try:
            is_sweep = "grid" in tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError:
            is_sweep = False                     # S.load reports the syntax error
        if is_sweep:
            scene, grid, sets = read_sweep_file(path)
    for k, v in parse_grid(args.grid).items():
        grid[k] = v                              # a flag replaces the file's grid of a key
    sets = sets + list(args.set)
    for n, label in ((args.workers, "--workers"), (args.threads_per_worker,
                                                   "--threads-per-worker")):
        if n is not None and n < 1:
            raise InputError(f"{label} {n}: must be at least 1")
    if args.scheduler and args.workers:
        raise InputError("--workers sizes the local cluster; with --scheduler the cluster's "
                         "own workers run the points")
    try:
        results = sweep(scene, grid, sets, args.out, args.scheduler, args.workers,
                        args.threads_per_worker, args.metric)
    except KeyboardInterrupt as e:
        sig = e.args[0] if e.args and isinstance(e.args[0], int) else signal.SIGINT
        return 128 + int(sig)
    return 0 if all(r["status"] in ("done", "skipped") for r in results) else 1


def add_sweep_parser(sub):
    p = sub.add_parser("sweep", help="run a scene over a parameter grid (Dask)",
                       description=SWEEP_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", help="shipped scene name, scene TOML file, or sweep TOML file")
    p.add_argument("--grid", action="append", default=[], metavar="SECTION.KEY=V1,V2,...",
                   help="values of one key (repeatable; the points are all combinations)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene parameter at every point (repeatable)")
    p.add_argument("--out", required=True, help="sweep folder: one run folder per point")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address (default: a LocalCluster on this machine)")
    p.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: cores / threads)")
    p.add_argument("--threads-per-worker", type=int, default=None, metavar="T",
                   help="numba threads per LocalCluster worker (default: cores / workers)")
    p.add_argument("--metric", default=None,
                   help="result shown in sweep.png (default: the first headline number, "
                   "else the first diagnostic)")
    p.set_defaults(func=cmd_sweep)
