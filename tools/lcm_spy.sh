#!/usr/bin/env bash
# lcm-spy with phomo's types on its class path (make lcm-spy [LCM_URL=...]). Debian's own
# lcm-spy script passes -Xincgc, which Java 17 refuses, and has no way to add types: this
# runs the same main class with lcm.jar, jchart2d.jar and build/java/phomo_lcmtypes.jar.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
JAR="$BUILD/java/phomo_lcmtypes.jar"
[ -f "$JAR" ] || { echo "lcm_spy.sh: $JAR missing (make lcm-spy-types)" >&2; exit 1; }
URL=${1:-"udpm://239.255.76.67:7667?ttl=0"}
exec java -Djava.net.preferIPv4Stack=true -Xmx128m \
  -cp "/usr/share/java/lcm.jar:/usr/share/java/jchart2d.jar:$JAR" lcm.spy.Spy --lcm-url="$URL"
