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
printf 'method:\n  kind: "moments"\nconverged:\n  error: 0.0\nrealtime:\n  priority: 50\n' > "$OUT/latency.yml"  # never converge: every frame does the work; SCHED_FIFO where permitted
"$BUILD/bin/phomo-ctl" --config "$OUT/latency.yml" --desired "$OUT/desired" --lcm-url "$URL" 2> "$OUT/ctl.log" &
CTL=$!
sleep 0.5
"$BUILD/bin/phomo-latency" "$OUT/desired/desired.png" --frames "$FRAMES" --lcm-url "$URL" --label idle
LOAD=()
for _ in $(seq "$(nproc)"); do (while :; do :; done) & LOAD+=($!); done
"$BUILD/bin/phomo-latency" "$OUT/desired/desired.png" --frames "$FRAMES" --lcm-url "$URL" --label "loaded ($(nproc) busy loops)"
kill "${LOAD[@]}" 2>/dev/null || true
kill -TERM "$CTL"; wait "$CTL" || true
