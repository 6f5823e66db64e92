#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
# Create (once) and print the path of a project virtual environment.
#   tools/venv.sh [PYVER] [BPYVER] [NUMPY_SPEC]
# Defaults: Python 3.13 with bpy==5.3.0 (the current Blender); CI also builds
# 3.11 with bpy==5.0.1 and numpy 1.26 (the oldest supported Blender).
# Development-only packages (never shipped in the extension): pytest, and
# Pillow for the pictures of the demo, the gallery and the manual.
DEV_PACKAGES="pytest pillow"
set -euo pipefail
pyver=${1:-3.13}
bpyver=${2:-5.3.0}
numpy_spec=${3:-numpy}
root=$(cd "$(dirname "$0")/.." && pwd)
venv="$root/.venv/py$pyver-bpy$bpyver"

find_python() {
  local cand
  for cand in "python$pyver" \
              "$(command -v pyenv >/dev/null 2>&1 && pyenv root)/versions/$pyver"*/bin/"python$pyver" \
              "$HOME/.pyenv/versions/$pyver"*/bin/"python$pyver" \
              "/usr/bin/python$pyver" "/usr/local/bin/python$pyver"; do
    [ -n "$cand" ] || continue
    if "$cand" -c "import sys; assert sys.version_info[:2] == tuple(map(int, '$pyver'.split('.')))" >/dev/null 2>&1; then
      command -v "$cand" 2>/dev/null || echo "$cand"
      return 0
    fi
  done
  return 1
}

stamp="$venv/.installed-$bpyver-$(echo "$numpy_spec $DEV_PACKAGES" | tr -c 'A-Za-z0-9.' _)"
if [ ! -f "$stamp" ]; then
  py=$(find_python) || { echo "tools/venv.sh: no Python $pyver found (install it with pyenv)" >&2; exit 1; }
  echo "tools/venv.sh: creating $venv with $py" >&2
  "$py" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
      "bpy==$bpyver" "$numpy_spec" scipy $DEV_PACKAGES >&2
  touch "$stamp"
fi
echo "$venv/bin/python"
