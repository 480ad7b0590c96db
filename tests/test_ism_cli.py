"""The ``hydro equilibrium`` subcommand (hydro.ism.cli)."""
import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from hydro.ism.cli import add_equilibrium_parser, main, run_equilibrium

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("n", "T", "P_over_k", "x_e", "P_min_over_k", "n_at_P_min", "P_max_over_k",
        "n_at_P_max")


def test_json_output_parses_and_has_keys(capsys):
    assert main(["equilibrium", "--model", "koyama-inutsuka", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in KEYS:
        assert k in d
    assert len(d["n"]) == len(d["T"]) == len(d["P_over_k"]) == len(d["x_e"])
    # same numbers as ism-data.md 9 (1 %: quoted digits)
    assert d["P_min_over_k"] == pytest.approx(1.60e3, rel=0.01)


def test_subparser_wiring_and_table(capsys, tmp_path):
    # the way the hydro console script will use it
    parser = argparse.ArgumentParser(prog="hydro")
    sub = parser.add_subparsers(dest="command")
    add_equilibrium_parser(sub)
    args = parser.parse_args(["equilibrium", "--model", "dalgarno-mccray", "--g0", "1.7",
                              "--xe", "0.05", "--num", "21", "--plot", str(tmp_path / "c.png")])
    assert args.func is run_equilibrium and run_equilibrium(args) == 0
    out = capsys.readouterr().out
    assert "P/k [K cm^-3]" in out and "unstable" in out
    assert (tmp_path / "c.png").stat().st_size > 1000


def test_bad_option_returns_error(capsys):
    assert main(["equilibrium", "--model", "D", "--xe", "0.1"]) == 2
    assert "solves for x_e" in capsys.readouterr().err


def test_module_help_explains_units():
    r = subprocess.run([sys.executable, "-m", "hydro.ism.cli", "equilibrium", "--help"],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    for word in ("cm^-3", "K cm^-3", "Habing", "s^-1", "n_H T"):
        assert word in r.stdout
