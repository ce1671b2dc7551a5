#!/usr/bin/env bash
# End-to-end latency over LCM at 640x480 (image published -> twist received), 10,000
# frames idle and 10,000 with a competing CPU load on every core. Inside a private
# network namespace when root.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
FRAMES=${FRAMES:-10000}
OUT=${OUT:-out/bench}
URL="udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
if [ "$(id -u)" -eq 0 ] && command -v ip >/dev/null && [ -z "${PHOMO_IN_NETNS:-}" ]; then
  exec tools/in_netns.sh env BUILD="$BUILD" FRAMES="$FRAMES" OUT="$OUT" bash "$0"
fi
mkdir -p "$OUT/desired"
"$BUILD/bin/phomo-sim" --snapshot "$OUT/desired/desired.png" --at desired 2>/dev/null
mv "$OUT/desired/desired.png.yml" "$OUT/desired/camera.yml"
mv "$OUT/desired/desired.png.goal.yml" "$OUT/desired/goal.yml"
# never converge: every frame does the work; SCHED_FIFO where permitted. The moment kind, then
# the default (homography: its first frame's search beside the frame path, every later frame
# tracked), each with a fresh controller, idle and with a busy loop on every core.
printf 'method:\n  kind: "moments"\nconverged:\n  error: 1.0e-12\nrealtime:\n  priority: 50\n' > "$OUT/latency-moments.yml"
printf 'converged:\n  pose_m: 1.0e-9\n  pose_deg: 1.0e-9\nrealtime:\n  priority: 50\n' > "$OUT/latency-default.yml"
for kind in moments default; do
  "$BUILD/bin/phomo-ctl" --config "$OUT/latency-$kind.yml" --desired "$OUT/desired" --lcm-url "$URL" 2> "$OUT/ctl-$kind.log" &
  CTL=$!
  until grep -q "listening on" "$OUT/ctl-$kind.log" 2>/dev/null; do  # subscribed: an event, not a wait
    kill -0 "$CTL" 2>/dev/null || { cat "$OUT/ctl-$kind.log" >&2; exit 1; }
    sleep 0.01
  done
  # the default tracks: timed on frames that jump back and forth (the worst for its motion
  # prediction) and on frames that move on as a servo's do; the moments are the same on either
  motions="alternate"
  [ "$kind" = default ] && motions="alternate circle"
  for motion in $motions; do
    "$BUILD/bin/phomo-latency" "$OUT/desired/desired.png" --frames "$FRAMES" --lcm-url "$URL" --motion "$motion" \
      --label "$kind, $motion, idle"
  done
  LOAD=()
  for _ in $(seq "$(nproc)"); do (while :; do :; done) & LOAD+=($!); done
  for motion in $motions; do
    "$BUILD/bin/phomo-latency" "$OUT/desired/desired.png" --frames "$FRAMES" --lcm-url "$URL" --motion "$motion" \
      --label "$kind, $motion, loaded ($(nproc) busy loops)"
  done
  kill "${LOAD[@]}" 2>/dev/null || true
  kill -TERM "$CTL"; wait "$CTL" || true
done
# The same load kept off the controller's CPU (realtime.cpu 0, the busy loops on the others): on a
# kernel with the fair deadline server (Linux 6.12 on), a SCHED_FIFO thread that shares its CPU
# with a busy SCHED_OTHER process is stopped for up to its runtime (50 ms) each second so that the
# other process runs (docs/deployment.md). Not on a single CPU.
if [ "$(nproc)" -gt 1 ]; then
  printf 'converged:\n  pose_m: 1.0e-9\n  pose_deg: 1.0e-9\nrealtime:\n  priority: 50\n  cpu: 0\n' > "$OUT/latency-default-pinned.yml"
  "$BUILD/bin/phomo-ctl" --config "$OUT/latency-default-pinned.yml" --desired "$OUT/desired" --lcm-url "$URL" 2> "$OUT/ctl-pinned.log" &
  CTL=$!
  until grep -q "listening on" "$OUT/ctl-pinned.log" 2>/dev/null; do
    kill -0 "$CTL" 2>/dev/null || { cat "$OUT/ctl-pinned.log" >&2; exit 1; }
    sleep 0.01
  done
  LOAD=()
  for _ in $(seq "$(nproc)"); do (exec taskset -c "1-$(($(nproc) - 1))" bash -c 'while :; do :; done') & LOAD+=($!); done
  for motion in alternate circle; do
    "$BUILD/bin/phomo-latency" "$OUT/desired/desired.png" --frames "$FRAMES" --lcm-url "$URL" --motion "$motion" \
      --label "default, $motion, loaded ($(nproc) busy loops off its CPU 0)"
  done
  kill "${LOAD[@]}" 2>/dev/null || true
  kill -TERM "$CTL"; wait "$CTL" || true
fi
