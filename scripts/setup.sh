#!/usr/bin/env bash
# Idempotent set-up: system libraries, .venv, CPU torch, the package with its dev extras.
# Fast when already done: a stamp records the hash of what was installed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
VENV=.venv

need_pkgs=()
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then need_pkgs+=(libusb-1.0-0); fi
if ! ldconfig -p 2>/dev/null | grep -q 'libGL.so.1'; then need_pkgs+=(libgl1); fi
if ! ldconfig -p 2>/dev/null | grep -q 'libgomp.so.1'; then need_pkgs+=(libgomp1); fi
if [ ${#need_pkgs[@]} -gt 0 ]; then
  if [ "$(id -u)" = "0" ]; then
    echo "[setup] installing system packages: ${need_pkgs[*]}"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_pkgs[@]}"
  else
    echo "[setup] missing system libraries. Run this, then re-run make:" >&2
    echo "    sudo apt-get install -y ${need_pkgs[*]}" >&2
    exit 1
  fi
fi

stamp_src=$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -d' ' -f1)
if [ -f "$VENV/.setup-stamp" ] && [ "$(cat "$VENV/.setup-stamp")" = "$stamp_src" ]; then
  exit 0
fi
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
# The CPU build of torch on this machine's disk; a plain `torch` would pull a multi-GB CUDA build.
"$VENV/bin/python" -m pip install -q "torch==2.13.0"
"$VENV/bin/python" -m pip install -q -e ".[dev]"
echo "$stamp_src" > "$VENV/.setup-stamp"
echo "[setup] environment ready in $VENV"
