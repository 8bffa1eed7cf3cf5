#!/usr/bin/env bash
# Runs `hagg features` on every scan and mesh of the team's data folder (../shared/data by default)
# and checks that each output holds every input point; prints one line per file.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-../shared/data}
OUT=${OUT:-bench-out/shared}
mkdir -p "$OUT"
cargo build --release --quiet
HAGG=target/release/hagg
status=0
for f in "$DATA"/meshes/*.ply "$DATA"/points/*.ply "$DATA"/lidar/*.la[sz]; do
  name=$(basename "$f")
  start=$(date +%s.%N)
  if $HAGG features "$f" -o "$OUT/$name.ply" --report "$OUT/$name.json" -q; then
    secs=$(echo "$(date +%s.%N) - $start" | bc)
    n_in=$($HAGG info "$f" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["points"])')
    n_out=$($HAGG info "$OUT/$name.ply" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["points"])')
    summary=$(python3 - "$OUT/$name.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); g = r["graph"]
print(f"{g['kind']:<4} edges {g['edges']:>9} degree {g['degree_min']}-{g['degree_max']}"
      f" degenerate {r['degenerate_neighbourhoods']} normals {r['normal_orientation']}")
PY
)
    ok=$([ "$n_in" = "$n_out" ] && echo ok || echo "LOST POINTS")
    [ "$ok" = ok ] || status=1
    printf '%-45s %9s points  %5.2f s  %s  %s\n' "$name" "$n_in" "$secs" "$summary" "$ok"
  else
    status=1
  fi
done
exit $status
