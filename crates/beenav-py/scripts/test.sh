#!/usr/bin/env bash
# The Python suite of the `beenav` package: a virtual environment under
# target/py-venv with maturin, pytest and numpy from PyPI (opencv-python-headless
# too, for tests/test_opencv.py only), the extension built into it with
# `maturin develop --release`, the command line it is compared with, pytest.
# Needs python3 (>= 3.9) with venv and pip, and the Rust toolchain.
set -euo pipefail
root="$(cd "$(dirname "$0")/../../.." && pwd)"
crate="$root/crates/beenav-py"
venv="$root/target/py-venv"
cd "$root"
start=$(date +%s)

[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
pip() { "$venv/bin/python" -m pip --disable-pip-version-check -q "$@"; }
pip install "maturin>=1.9.4,<2" pytest numpy
pip install opencv-python-headless  # tests/test_opencv.py only

# the command line the tests compare with, bit for bit
cargo build --release -p beenav --quiet
(cd "$crate" && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" maturin develop --release --quiet)

BEENAV_CLI="$root/target/release/beenav" "$venv/bin/python" -m pytest -q -p no:cacheprovider "$crate/tests"
echo "python suite: $(( $(date +%s) - start )) s"
