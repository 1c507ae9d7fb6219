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

# SAPIEN renders with Vulkan; on a machine without a GPU that is Mesa's lavapipe, which must be 24.3 or
# newer (older lavapipe lacks VK_KHR_external_semaphore_fd and SAPIEN finds no device). Debian 12 ships
# 22.3; bookworm-backports has 25.x. The backports entry is derived from this machine's own Debian
# source entry (same URIs and Signed-By), never a hard-coded mirror. Optional: without it the SAPIEN
# backend is unavailable and its tests skip with the reason printed.
lavapipe_ok() {
  local v
  v=$(dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null || true)
  [ -n "$v" ] && dpkg --compare-versions "$v" ge 24.3 && ldconfig -p 2>/dev/null | grep -q 'libvulkan.so.1'
}
backports_entry() {  # print a deb822 stanza for $1-backports derived from the existing Debian entry
  local codename=$1 f
  for f in /etc/apt/sources.list.d/*.sources; do
    [ -f "$f" ] || continue
    awk -v c="$codename" 'BEGIN{RS="";FS="\n"} {
        keep=0
        for (i=1;i<=NF;i++) if ($i ~ /^Suites:/ && (" " substr($i,8) " ") ~ (" " c " ")) keep=1
        if (keep) { for (i=1;i<=NF;i++) { if ($i ~ /^#/) continue
                      if ($i ~ /^Suites:/) print "Suites: " c "-backports"; else print $i }
                    found=1; exit } }
      END{exit !found}' "$f" && return 0
  done
  # one-line format (/etc/apt/sources.list): "deb [opts] URI bookworm main ..."
  if [ -f /etc/apt/sources.list ]; then
    awk -v c="$codename" '$1=="deb" { for (i=2;i<=NF;i++) if ($i==c) { $i=c "-backports"; print; found=1; exit } }
      END{exit !found}' /etc/apt/sources.list && return 0
  fi
  return 1
}
if ! lavapipe_ok; then
  codename=$( (. /etc/os-release && echo "${VERSION_CODENAME:-}") 2>/dev/null || true)
  if [ "$codename" = "bookworm" ]; then
    lvp_pkgs=(mesa-vulkan-drivers/bookworm-backports libvulkan1)
  else
    lvp_pkgs=(mesa-vulkan-drivers libvulkan1)
  fi
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
    if [ "$codename" = "bookworm" ] && ! grep -rqs 'bookworm-backports' /etc/apt/sources.list /etc/apt/sources.list.d/; then
      entry=$(backports_entry bookworm || true)
      if [ -n "$entry" ]; then
        case "$entry" in
          deb\ *) echo "$entry" > /etc/apt/sources.list.d/lime-sim-backports.list ;;
          *) echo "$entry" > /etc/apt/sources.list.d/lime-sim-backports.sources ;;
        esac
        echo "[setup] added bookworm-backports (derived from this machine's Debian source entry)"
      fi
    fi
    echo "[setup] installing Mesa lavapipe for SAPIEN: ${lvp_pkgs[*]}"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq || true
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${lvp_pkgs[@]}" || true
  fi
  if ! lavapipe_ok; then
    echo "[setup] note: no Mesa lavapipe >= 24.3: the SAPIEN backend cannot render here and its tests will skip." >&2
    if [ "$(id -u)" != "0" ]; then
      echo "[setup] to enable it, run:" >&2
      if [ "$codename" = "bookworm" ] && ! grep -rqs 'bookworm-backports' /etc/apt/sources.list /etc/apt/sources.list.d/; then
        entry=$(backports_entry bookworm || true)
        case "$entry" in
          "") echo "    # add a bookworm-backports entry to your apt sources (same URIs as your Debian entry)" >&2 ;;
          deb\ *) echo "    echo '$entry' | sudo tee /etc/apt/sources.list.d/lime-sim-backports.list" >&2 ;;
          *) echo "    sudo tee /etc/apt/sources.list.d/lime-sim-backports.sources >/dev/null <<'EOF'" >&2
             echo "$entry" >&2
             echo "EOF" >&2 ;;
        esac
      fi
      echo "    sudo apt-get update && sudo apt-get install -y ${lvp_pkgs[*]}" >&2
    fi
  fi
fi

stamp_src=$(cat pyproject.toml scripts/setup.sh scripts/constraints.txt | sha256sum | cut -d' ' -f1)
if [ -f "$VENV/.setup-stamp" ] && [ "$(cat "$VENV/.setup-stamp")" = "$stamp_src" ]; then
  exit 0
fi
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
# The CPU build of torch on this machine's disk; a plain `torch` would pull a multi-GB CUDA build.
"$VENV/bin/python" -m pip install -q "torch==2.13.0"
echo "torch==2.13.0" > "$VENV/.torch-constraint.txt"
# the package with its dev tools and the extras the test suite exercises: [qwen] (transformers, peft: the
# full-size backbone's tests run on a tiny random Qwen3-VL), [viewer] (rerun-sdk) and [serve] (websockets)
# every other package at the version the reference records were made with (scripts/constraints.txt)
"$VENV/bin/python" -m pip install -q -c "$VENV/.torch-constraint.txt" -c scripts/constraints.txt -e ".[dev,qwen,viewer,serve]"
# The [sapien] extra (sapien, mani-skill) without their declared dependencies: sapien asks for the GUI
# opencv-python, whose cv2 would overwrite opencv-python-headless's; mani-skill is used only for the
# robot assets inside its wheel (its RL stack, mplib, pytorch_kinematics... are not needed here).
# The few modules sapien imports at run time come next, with torch pinned so pip never replaces it.
extra=$(sed -n '/^sapien = \[/,/\]/p' pyproject.toml | grep -o '"[^"]*"' | tr -d '"')
"$VENV/bin/python" -m pip install -q --no-deps -c scripts/constraints.txt $extra
# ... and the [ray] and [gym] extras (Ray scale-out, Gymnasium environments; their tests skip without them)
rg=$(sed -n -e '/^ray = \[/p' -e '/^gym = \[/p' pyproject.toml | grep -o '"[^"]*"' | tr -d '"')
"$VENV/bin/python" -m pip install -q -c "$VENV/.torch-constraint.txt" -c scripts/constraints.txt transforms3d lxml pyperclip importlib_resources networkx requests $rg
echo "$stamp_src" > "$VENV/.setup-stamp"
echo "[setup] environment ready in $VENV"
