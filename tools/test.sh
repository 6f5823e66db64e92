#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
# Run the whole test suite on every supported Blender:
#   bpy 5.3.0 on Python 3.13 (current) and bpy 5.0.1 on Python 3.11 (minimum).
# Extra arguments go to pytest; the docstring examples of core/ run after
# each suite.  Fails if any run fails or collects no test.
set -euo pipefail
cd "$(dirname "$0")/.."
status=0
for env in "3.13 5.3.0 numpy" "3.11 5.0.1 numpy<2"; do
  set -- $env "${@:4}"
  py=$(tools/venv.sh "$1" "$2" "$3")
  echo "== tests on Python $1, bpy $2 ($("$py" -c 'import numpy, scipy; print("numpy", numpy.__version__, "scipy", scipy.__version__)'))"
  "$py" -m pytest "${@:4}" || status=$?
  # the docstring examples of the engine (pytest.ini's -p devpkg loads the package)
  "$py" -m pytest -q --doctest-modules core || status=$?
done
exit $status
