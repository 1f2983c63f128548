#!/usr/bin/env bash
# Takes docs/replay_slip.png: the real Rerun viewer (rerun-sdk 0.36.3 from PyPI, in a venv)
# opening slip.toml's replay, headless: under Xvfb, rendering with Mesa's software Vulkan
# (lavapipe), through the viewer's own --screenshot-to.
#   scripts/replay_screenshot.sh [BINARY built with --features replay] [OUT.png]
# Needs the Debian packages xvfb, mesa-vulkan-drivers and imagemagick (apt-get install).
set -euo pipefail
BIN="${1:-target/release/tactile-grasp}"
OUT="${2:-docs/replay_slip.png}"
T="$(mktemp -d "${TMPDIR:-/tmp}/tg-shot.XXXXXX")"
VENV="${VENV:-$T/venv}"
[ -x "$VENV/bin/rerun" ] || { python3 -m venv "$VENV"; "$VENV/bin/pip" install -q rerun-sdk==0.36.3; }
"$BIN" scenario scenarios/slip.toml --out "$T/run" --record "$T/slip.rrd" > /dev/null
Xvfb :97 -screen 0 1600x1000x24 > "$T/xvfb.log" 2>&1 &
XVFB=$!
trap 'kill $XVFB 2>/dev/null || true' EXIT
sleep 2
mkdir -p "$T/xdg" && chmod 700 "$T/xdg"
# --screenshot-to exits with a non-zero code once the picture is taken.
DISPLAY=:97 XDG_RUNTIME_DIR="$T/xdg" WGPU_BACKEND=vulkan timeout 180 \
  "$VENV/bin/rerun" --port 9899 --window-size 1600x1000 --screenshot-to "$T/shot.png" "$T/slip.rrd" \
  > "$T/viewer.log" 2>&1 || true
[ -s "$T/shot.png" ] || { echo "no screenshot; see $T/viewer.log" >&2; exit 1; }
convert "$T/shot.png" -resize 50% "$OUT"
echo "$OUT"
