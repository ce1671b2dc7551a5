#!/usr/bin/env bash
# make demo: phomo-sim (default scene), phomo-ctl (default configuration) and lcm-logger
# in lockstep until the controller converges; writes out/demo/run.lcmlog and summary.json.
# As root it runs inside a private network namespace with only loopback; otherwise on the
# host with LCM's ttl=0 (no datagram leaves the machine either way).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
PY=${PY:-.venv/bin/python}
OUT=${OUT:-out/demo}
URL="udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
MAX_FRAMES=${MAX_FRAMES:-1500}
# optional: another scene (phomo-sim) and configuration (phomo-ctl) than the defaults
SCENE_ARGS=(); [ -n "${SCENE:-}" ] && SCENE_ARGS=(--scene "$SCENE")
CONFIG_ARGS=(); [ -n "${CONFIG:-}" ] && CONFIG_ARGS=(--config "$CONFIG")
if [ "${1:-}" != "--inner" ]; then rm -rf "$OUT"; fi
mkdir -p "$OUT/desired"

# The desired image: the default scene seen from its desired pose, with its calibration.
"$BUILD/bin/phomo-sim" "${SCENE_ARGS[@]}" --snapshot "$OUT/desired/desired.png" --at desired 2>/dev/null
mv "$OUT/desired/desired.png.yml" "$OUT/desired/camera.yml"
mv "$OUT/desired/desired.png.goal.yml" "$OUT/desired/goal.yml"  # the goal depth, as --teach records it

run() {
  lcm-logger --lcm-url="$URL" --channel='PHOMO_.*' --quiet "$OUT/run.lcmlog" &
  local logger=$!
  "$BUILD/bin/phomo-ctl" "${CONFIG_ARGS[@]}" --desired "$OUT/desired" --lcm-url "$URL" 2> "$OUT/ctl.log" &
  local ctl=$!
  sleep 0.5
  local rc=0
  "$BUILD/bin/phomo-sim" "${SCENE_ARGS[@]}" --lockstep --frames "$MAX_FRAMES" --stop-on-converged --lcm-url "$URL" > "$OUT/sim.json" || rc=$?
  sleep 0.3
  kill -TERM "$ctl" 2>/dev/null || true
  wait "$ctl" || true
  sleep 0.2
  kill -INT "$logger" 2>/dev/null || true
  wait "$logger" || true
  return $rc
}

if [ "$(id -u)" -eq 0 ] && command -v ip >/dev/null && [ -z "${PHOMO_IN_NETNS:-}" ]; then
  exec tools/in_netns.sh env BUILD="$BUILD" PY="$PY" MAX_FRAMES="$MAX_FRAMES" OUT="$OUT" \
    SCENE="${SCENE:-}" CONFIG="${CONFIG:-}" bash "$0" --inner
fi
run
"$PY" tools/demo_summary.py "$OUT/run.lcmlog" "$OUT/sim.json" > "$OUT/summary.json"
cat "$OUT/summary.json"
# the report of the run (host tools): out/demo/report/index.html
report="(phomo-plot failed: no report)"
"$(dirname "$PY")/phomo-plot" "$OUT/run.lcmlog" --out "$OUT/report" > /dev/null 2>&1 \
  && report="the run's report, verdict first" || echo "phomo-plot failed: no report" >&2
cat <<EOT

wrote $OUT/:
  summary.json       the figures above (converged, iterations, errors, timing, path)
  run.lcmlog         every PHOMO_* message of the run (an LCM log)
  report/index.html  $report
  ctl.log            the controller's own log (its stderr)
  sim.json           the simulator's final state and counters
  desired/           the taught image and its calibration (camera.yml)
next:
  $(dirname "$PY")/phomo-log info $OUT/run.lcmlog     # channels, rates, damage
  xdg-open $OUT/report/index.html                   # or open it in any browser
EOT
