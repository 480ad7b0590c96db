"""hydro sweep: grid expansion and folder names, a 2 x 2 sweep on a LocalCluster with a failing
point, a resumed interrupted point and skipped finished points on rerun, its progress lines,
summary columns and figures, and the same kind of sweep (from a sweep file) through a
scheduler and a worker started as separate processes; the headline numbers (hydro.summary)
of a small Sedov run and of a hand-made star-formation log."""
from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest

from hydro import cli, eventlog
from hydro import scene as S
from hydro import sweep as SW
from hydro import units as U
from hydro.analytic import sedov
from hydro.analysis.sfr import EVENT_LOG, run_sfr_history, sfr_history
from hydro.run import Runner
from hydro.schema import InputError
from hydro.summary import summary
from hydro.units import MYR

# dask[distributed] is in the test extras: without it the sweep tests fail, they do not skip

SEDOV = ["run.t_end=0.005"]
GRID = ["--grid", "ic.n=400,800", "--grid", "ic.n_inject=1,500"]     # (400, 500) must fail


def _rows(path):
    with open(path, newline="") as fh:
        return {r["name"]: r for r in csv.DictReader(fh)}


def _mtimes(folder):
    return {p.name: p.stat().st_mtime_ns for p in folder.glob("*/snapshot_*.hdf5")}


def test_grid_expansion_names_and_sweep_file(tmp_path):
    assert SW.split_values("A,'x,y',[1,2], B") == ["A", "'x,y'", "[1,2]", "B"]
    grid = SW.parse_grid(["effects.cooling.model=A,B", "run.t_end='1 Myr','2 Myr'"])
    points = SW.expand(grid)
    assert len(points) == 4 and points[0] == {"effects.cooling.model": "A",
                                              "run.t_end": "'1 Myr'"}
    assert [SW.point_name(p) for p in points[:2]] == ["cooling.model=A__run.t_end=1_Myr",
                                                      "cooling.model=A__run.t_end=2_Myr"]
    assert SW.point_name({"x.y": "'a/b'"}) == "x.y=a_b"             # filesystem-safe
    with pytest.raises(InputError, match="both map to the folder name"):
        SW.expand(SW.parse_grid(["x.y='a b','a_b'"]))
    with pytest.raises(InputError, match="expected section.key=V1,V2"):
        SW.parse_grid(["ic.n"])
    f = tmp_path / "s.toml"
    f.write_text('scene = "sedov"\n[grid]\n"ic.n" = [400, 800]\neffects.cooling.model = '
                 '["A"]\n[set]\n"run.t_end" = 0.005\nic.seed = 3\n')
    scene, grid, sets = SW.read_sweep_file(f)
    assert scene == "sedov" and grid == {"ic.n": ["400", "800"],
                                         "effects.cooling.model": ['"A"']}
    assert sets == ["run.t_end=0.005", "ic.seed=3"]
    assert SW.local_size(4, ncores=2) == (2, 1)
    assert SW.local_size(4, workers=1, ncores=2) == (1, 2)
    assert SW.local_size(1, ncores=8) == (1, 8)


def test_missing_dask_is_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)          # import fails
    rc = cli.main(["sweep", "sedov", "--grid", "ic.n=400", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and 'pip install -e ".[sweep]"' in err, err


def test_a_grid_that_fails_everywhere_stops_before_any_run(tmp_path, capsys):
    rc = cli.main(["sweep", "sedov", "--grid", "ic.nn=400,800", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 2 and "every point of the grid fails" in err and "ic.nn" in err, err
    assert not (tmp_path / "s").exists()


def test_local_sweep_failure_resume_and_skip(tmp_path, capsys):
    out = tmp_path / "sw"
    # an interrupted point: its run folder stops after 2 steps, before t_end
    name = "ic.n=800__ic.n_inject=1"
    first = Runner(S.load("sedov", SEDOV + ["ic.n=800", "ic.n_inject=1"]), out=out / name,
                   quiet=True)
    first.run(max_steps=2)
    n_snaps = len(first.snapshot_paths())
    argv = ["sweep", "sedov", *GRID, "--set", SEDOV[0], "--set", "run.log_every=1",
            "--workers", "2", "--out", str(out)]
    assert cli.main(argv) == 1                                  # one point failed
    text = capsys.readouterr().out
    assert "dashboard" in text.splitlines()[0]
    assert f"{name}: started (resumed at t = " in text
    # progress events from the workers: t, t_end, percent and ETA, for the fresh and the
    # resumed points alike
    running = re.findall(r"^(\S+): running t = \S+ / 0\.005 \(\d+ %\), ETA \d+m\d\ds$", text,
                         re.M)
    assert {name, "ic.n=400__ic.n_inject=1"} <= set(running), text
    assert "ic.n=400__ic.n_inject=500: running" not in text
    rows = _rows(out / "sweep.csv")
    assert {n: r["status"] for n, r in rows.items()} == {
        "ic.n=400__ic.n_inject=1": "done", "ic.n=400__ic.n_inject=500": "failed",
        "ic.n=800__ic.n_inject=1": "done", "ic.n=800__ic.n_inject=500": "done"}
    bad = rows["ic.n=400__ic.n_inject=500"]
    assert "more than the 400 particles" in bad["error"]
    assert "ic.n=400__ic.n_inject=500: FAILED" in text
    for r in rows.values():
        if r["status"] == "done":
            assert float(r["t"]) == pytest.approx(0.005) and int(r["n_particles"]) > 0
            assert float(r["wall_s"]) > 0
            if r["name"] != name:
                assert float(r["energy_rel_error"]) < 1e-2
            else:                       # the pre-run folder has no sweep record of E(t = 0)
                assert r["energy_rel_error"] == ""
            # the Sedov summary against R_s(t = 0.005) = 0.1383 (at N = 400-800 R_s is about
            # one particle spacing: R_K is off by +38 % and +13 % with n_inject = 1, measured;
            # test_summary_of_a_sedov_run checks its accuracy)
            assert float(r["R_K"]) / (1 + float(r["R_K_rel_error"])) == \
                pytest.approx(sedov.shock_radius(0.005), rel=1e-9)
    # the interrupted point was resumed (same run id, snapshots kept), not restarted
    assert rows[name]["start"].startswith("resumed")
    params = (out / name / "params.toml").read_text()
    assert first.run_id in params and "resumed run" in (out / name / "run.log").read_text()
    assert len(list((out / name).glob("snapshot_*.hdf5"))) > n_snaps
    data = json.loads((out / "sweep.json").read_text())
    assert [p["params"] for p in data["points"]][1] == {"ic.n": "400", "ic.n_inject": "500"}
    assert (out / "sweep.png").stat().st_size > 1000
    assert (out / "sweep_series.png").stat().st_size > 1000      # steps(t): no diagnostics
    assert "sweep_series.png: ic.n=400__ic.n_inject=500 left out (status failed" in text
    assert "sweep.png (R_K), sweep_series.png (step(t))" in text.splitlines()[-1]
    threads = SW.local_size(4, workers=2)[1]                  # NUMBA_NUM_THREADS in the workers
    assert {p.get("numba_threads") for p in data["points"] if p["status"] == "done"} == {threads}
    # rerun: the finished points are skipped (snapshots untouched), the failed one fails again
    before = _mtimes(out)
    assert cli.main(argv) == 1
    rows2 = _rows(out / "sweep.csv")
    assert [r["status"] for r in rows2.values()].count("skipped") == 3
    assert rows2[name]["steps"] == rows[name]["steps"]          # numbers kept from the run
    assert _mtimes(out) == before


def test_sweep_file_through_a_separate_scheduler(tmp_path, capsys):
    sched_file = tmp_path / "scheduler.json"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--no-dashboard",
                               "--port", "0", "--scheduler-file", str(sched_file)],
                              env=env, cwd=tmp_path, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + 30
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address,
                                       "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
                                      env=env, cwd=tmp_path, stderr=subprocess.DEVNULL))
        f = tmp_path / "eps.toml"
        f.write_text('scene = "two-phase-box-small"\n[grid]\n"effects.cooling.eps" = [0.05, '
                     '0.06]\n[set]\n"ic.n" = 300\n"run.t_end" = "2 Myr"\n"run.log_every" = 1\n')
        out = tmp_path / "eps"
        assert cli.main(["sweep", str(f), "--scheduler", address, "--out", str(out)]) == 0
        text = capsys.readouterr().out
        assert f"scheduler {address}" in text
        assert re.search(r"^cooling.eps=0.05: running t = \S+ Myr / 2 Myr \(\d+ %\), ETA ", text,
                         re.M), text                   # progress through the scheduler
        rows = _rows(out / "sweep.csv")
        assert list(rows) == ["cooling.eps=0.05", "cooling.eps=0.06"]
        for r in rows.values():
            assert r["status"] == "done" and r["t"] and int(r["steps"]) >= 1
            assert 0 <= float(r["cold"]) <= 1 and 0 <= float(r["warm"]) <= 1  # diagnostics
        assert "(cold), sweep_series.png (cold(t))" in text.splitlines()[-1]  # default metric
        assert (out / "sweep_series.png").stat().st_size > 1000
    finally:
        for p in procs[::-1]:
            p.terminate()
            p.wait(timeout=30)


def test_sigterm_stops_running_points_with_a_snapshot(tmp_path):
    out = tmp_path / "sw"
    cmd = [sys.executable, "-m", "hydro.cli", "sweep", "sedov", "--grid", "ic.seed=0,1,2",
           "--set", "ic.n=8000", "--set", "run.t_end=0.05", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    lines = []
    for line in proc.stdout:                   # wait until both workers run a point
        lines.append(line)
        if sum("started" in x for x in lines) == 2:
            break
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    rest, _ = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, "".join(lines) + rest
    rows = _rows(out / "sweep.csv")
    assert sorted(r["status"] for r in rows.values()) == ["cancelled", "stopped", "stopped"]
    for n, r in rows.items():
        if r["status"] == "stopped":
            assert 0 < float(r["t"]) < 0.05
            assert "stopped by STOP file" in (out / n / "run.log").read_text()
            assert not (out / n / "STOP").exists()


def test_summary_of_a_sedov_run(tmp_path):
    """R_K of the Sedov scene at N = 2000, t = 0.02 against R_s = 0.2408: measured R_K / R_s - 1
    = +2.4 % (glass seed 0), +1.4 % to +3.1 % over the seeds 0-5 (the shock is ~2 smoothing
    lengths wide at this resolution); bound 6 %, twice the largest of the six."""
    runner = Runner(S.load("sedov", ["ic.n=2000", "run.t_end=0.02"]), out=tmp_path,
                    quiet=True)
    runner.run()
    got = summary(runner.sim, runner.resolved, tmp_path)
    assert set(got) == {"R_K", "R_K_rel_error"}
    assert abs(got["R_K_rel_error"]) < 0.06, got
    assert got["R_K"] == pytest.approx(0.2408 * (1 + got["R_K_rel_error"]), rel=1e-3)


def test_sfr_history_and_summary_by_hand(tmp_path):
    """5 stars at 1, 9.99, 10, 15 and 25 Myr of 1-5e6 Msun, 10 Myr bins to t = 25 Myr: bins
    [0, 10), [10, 20), [20, 25] (the 5 Myr rest is half a bin: a bin of its own) hold 3e6,
    7e6 and 5e6 Msun over 10, 10 and 5 Myr, i.e. 0.3, 0.7 and 1.0 Msun/yr; the mean is
    15e6 Msun / 25 Myr = 0.6 Msun/yr."""
    times, masses = [1.0, 9.99, 10.0, 15.0, 25.0], [1e6, 2e6, 3e6, 4e6, 5e6]
    edges, sfr = sfr_history(times, masses, 10.0, 25.0)
    assert edges.tolist() == [0.0, 10.0, 20.0, 25.0]
    assert sfr == pytest.approx([0.3, 0.7, 1.0], rel=1e-12)
    edges, sfr = sfr_history(times[:2], masses[:2], 10.0, 20.0)     # t_end a multiple of
    assert edges.tolist() == [0.0, 10.0, 20.0] and sfr == pytest.approx([0.3, 0.0])
    # t_end = 22: the 2 Myr rest widens the last bin to [10, 22]: 7e6 Msun / 12 Myr (the
    # star at 25 Myr is after t_end)
    edges, sfr = sfr_history(times, masses, 10.0, 22.0)
    assert edges.tolist() == [0.0, 10.0, 22.0] and sfr == pytest.approx([0.3, 7 / 12])
    assert sfr_history(times, masses, 10.0, 4.0)[0].tolist() == [0.0, 4.0]
    assert sfr_history([], [], 10.0, 0.0)[1].size == 0
    with pytest.raises(ValueError, match="positive width"):
        sfr_history(times, masses, 0.0, 25.0)
    # the summary of a star-forming scene reads the run's event log (code units: Msun)
    code = U.get_system("code")
    eventlog.append(tmp_path / EVENT_LOG, {"time_myr": np.array(times),
                                           "star_mass": np.array(masses)})
    sim = SimpleNamespace(t=25 * MYR / code.time, units=code, n_gas=0)
    got = summary(sim, S.load("sf-cloud"), tmp_path)
    assert got == pytest.approx({"SFR_mean": 0.6, "SFR_peak": 1.0}, rel=1e-9)
    assert summary(sim, S.load("sf-cloud"), tmp_path / "none") == {"SFR_mean": 0.0,
                                                                   "SFR_peak": 0.0}
    assert run_sfr_history(tmp_path, 25.0, U.get_system("none")) is None


def test_series_figure_of_star_forming_points(tmp_path):
    """sweep_series.png of a star-forming scene: SFR(t) from each point's event log; a point
    that did not run is left out with a note."""
    resolved = S.load("sf-cloud")
    code = U.get_system("code")
    results = []
    for k, f in enumerate(("2.5", "5")):
        folder = tmp_path / f"star_formation.f_sf={f}"
        folder.mkdir()
        (folder / "params.toml").write_text(S.to_toml(resolved))
        eventlog.append(folder / EVENT_LOG, {"time_myr": np.array([3.0, 12.0 + k]),
                                             "star_mass": np.array([1e4, 2e4])})
        results.append({"name": folder.name, "folder": folder.name, "status": "done",
                        "t": 20 * MYR / code.time, "params": {"effects.star_formation.f_sf": f}})
    results.append({"name": "star_formation.f_sf=10", "folder": "star_formation.f_sf=10",
                    "status": "failed", "params": {"effects.star_formation.f_sf": "10"}})
    notes = []
    assert SW.plot_series(tmp_path / "s.png", tmp_path, results, ["cold"], notes.append) == \
        "SFR(t)"
    assert (tmp_path / "s.png").stat().st_size > 1000
    assert notes == ["sweep_series.png: star_formation.f_sf=10 left out (status failed, no "
                     "finished run)"]


def test_log_series_drops_what_a_resumed_session_redid(tmp_path):
    """run.log of a run stopped at 3 Myr after logging 4 Myr, resumed from its 2 Myr
    snapshot: the 3 and 4 Myr lines of the first session give way to the second's."""
    from hydro.analysis.runlog import log_series
    line = "[#...] {p:5.1f}% step {s} t={t} Myr dt=1 Myr N=400 cold=0.{c} warm=1 wall=0m00s ETA ?"
    (tmp_path / "run.log").write_text("\n".join([
        line.format(p=10, s=1, t=2, c=1), line.format(p=15, s=2, t=3, c=2),
        line.format(p=20, s=3, t=4, c=3), "stopped by STOP file at t = 4 Myr: wrote ...",
        "resumed run x from snapshot_0001.hdf5 at t = 2 Myr, step 1",
        line.format(p=15, s=2, t=3, c=5), "done: t = 3 Myr in 2 steps; timing {}"]) + "\n")
    got = log_series(tmp_path)
    assert got["t"].tolist() == [2.0, 3.0] and got["step"].tolist() == [1.0, 2.0]
    assert got["cold"].tolist() == [0.1, 0.5] and set(got) == {"t", "step", "dt", "N", "cold",
                                                               "warm"}
    assert log_series(tmp_path / "missing") == {}
