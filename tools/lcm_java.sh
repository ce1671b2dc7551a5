#!/usr/bin/env bash
# lcm-gen --java for phomo's messages, compiled against lcm.jar into one jar (for lcm-spy).
# usage: lcm_java.sh LCM_GEN LCM_JAR OUT_DIR FILE.lcm...
set -euo pipefail
gen=$1 lcmjar=$2 out=$3
shift 3
rm -rf "$out/src" "$out/classes"
mkdir -p "$out/src" "$out/classes"
"$gen" --java --jpath "$out/src" "$@"
find "$out/src" -name '*.java' > "$out/sources.txt"
javac -nowarn -cp "$lcmjar" -d "$out/classes" @"$out/sources.txt"
jar cf "$out/phomo_lcmtypes.jar.tmp" -C "$out/classes" .
mv "$out/phomo_lcmtypes.jar.tmp" "$out/phomo_lcmtypes.jar"
