"""Shared paths and helpers of the beenav Python suite.

The suite compares the bindings with the `beenav` command line bit for bit;
scripts/test.sh builds both and sets BEENAV_CLI.
"""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
FIXTURES = REPO / "fixtures"
CROP = FIXTURES / "crops" / "olinda-l7-b4-x232-y208-64x64.png"
GOLDEN = FIXTURES / "golden"
L5 = FIXTURES / "landsat" / "l5-2000-2010"
# same sensor (Landsat 5 TM), same grid, 10 years and two seasons apart
L5_2000_B4 = L5 / "LT05_L1TP_167055_20000309_20161214_01_T1_B4.TIF"
L5_2010_B4 = L5 / "LT51670552010352MLK00_B4.tif"
L5_2000_B3 = L5 / "LT05_L1TP_167055_20000309_20161214_01_T1_B3.TIF"


def cli_path() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("BEENAV_CLI", REPO / "target" / "release" / "beenav"))
    if not path.exists():
        pytest.fail(f"the beenav command line is not built at {path}: run `cargo build --release -p beenav` (scripts/test.sh does)")
    return path


def run_cli(*args, ok_codes=(0,)):
    """Run `beenav ARGS`; its stdout (the exit code must be in ok_codes)."""
    done = subprocess.run([str(cli_path()), *map(str, args)], capture_output=True, text=True)
    assert done.returncode in ok_codes, f"beenav {' '.join(map(str, args))}: exit {done.returncode}\n{done.stderr}"
    return done.stdout


def cli_json(*args, ok_codes=(0,)):
    return json.loads(run_cli(*args, ok_codes=ok_codes))


def bit_equal(a, b) -> bool:
    """Same shape, same dtype, same bytes."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()
