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
  # the controller is ready once it says it listens (after it subscribed); the logger once a
  # probe it was sent is in its log: events, not a fixed wait
  local i=0
  until grep -q "listening on" "$OUT/ctl.log" 2>/dev/null; do
    kill -0 "$ctl" 2>/dev/null || { echo "phomo-ctl exited: $(cat "$OUT/ctl.log")" >&2; return 1; }
    i=$((i + 1)); [ $i -lt 6000 ] || { echo "phomo-ctl never said it listens" >&2; return 1; }
    sleep 0.01
  done
  until [ -s "$OUT/run.lcmlog" ]; do
    "$PY" -c "import lcm, sys; lcm.LCM(sys.argv[1]).publish('PHOMO_LOGGER_PROBE', b'probe')" "$URL"
    i=$((i + 1)); [ $i -lt 12000 ] || { echo "lcm-logger never wrote its log" >&2; return 1; }
    sleep 0.05
  done
  local rc=0
  "$BUILD/bin/phomo-sim" "${SCENE_ARGS[@]}" --lockstep --frames "$MAX_FRAMES" --stop-on-converged --lcm-url "$URL" > "$OUT/sim.json" || rc=$?
  # the last twist reaches the logger as it reaches the simulator (one datagram, both listen);
  # the controller's stop twist is the last message, waited for before the logger stops
  kill -TERM "$ctl" 2>/dev/null || true
  wait "$ctl" || true
  "$PY" - "$OUT/run.lcmlog" "$BUILD/python" <<'PYEOF' || true
import sys, time, lcm
sys.path.insert(0, sys.argv[2])
from phomo import status_t
end = time.monotonic() + 30
while time.monotonic() < end:  # the controller's last status (MODE_STOPPED) is in the log
    try:
        last = [status_t.decode(e.data).mode for e in lcm.EventLog(sys.argv[1], "r") if e.channel == "PHOMO_STATUS"]
    except Exception:
        last = []
    if status_t.MODE_STOPPED in last:
        break
    time.sleep(0.05)
PYEOF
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
