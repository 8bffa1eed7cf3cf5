#!/usr/bin/env bash
# `hagg segment` against `hagg features` on the same input (issue 3's budget: segment in at most
# 2x the time of features; time per point within 1.5x from 250k to 4M points; peak memory under
# 700 bytes per point). Generates the bumpy sphere of scripts/bench.sh (noise 0.1% of the radius,
# seed 1, shuffled order) at each size, runs both commands REPEAT times in each regime, and prints
# medians (min-max), the ratio, time per point, peak RSS and the host's steal time.
#
#   scripts/ratio.sh                        # 250k, 1M and 4M points, both regimes, 5 runs
#   SIZES=1000000 REGIMES=cold scripts/ratio.sh
#   HAGG=/other/build/hagg scripts/ratio.sh # a given binary (no cargo build)
#
# Regimes. On this machine's VM the kernel reports freed memory to its host, which takes it back,
# so a fresh page costs a host fault unless the page was freed moments ago. A command's time then
# depends on what ran just before it: `features` run right after a `segment` (which frees 600 MB
# at 1M points) took 1.86-2.41 s with 0.13-0.18 s of system time, and 2.43-2.56 s with 0.54-0.73 s
# after 6 s idle. Runs alternated between the two commands therefore favour whichever follows
# the larger one. Both regimes here give each command the same conditions:
#   cold  each run after SLEEP seconds idle (a user running one command);
#   warm  each run right after a run of the same command (a batch of files, one after another).
set -euo pipefail
cd "$(dirname "$0")/.."
SIZES=${SIZES:-"250000 1000000 4000000"}
REPEAT=${REPEAT:-5}
REGIMES=${REGIMES:-"cold warm"}
SLEEP=${SLEEP:-8}
OUT=${OUT:-bench-out}
mkdir -p "$OUT"
if [ -z "${HAGG:-}" ]; then
  cargo build --release --quiet
  HAGG=target/release/hagg
fi
steal() { awk 'NR == 1 { print $9 }' /proc/stat; }
log="$OUT/ratio-$$.txt"
trap 'rm -f "$log" "$log.t" "$OUT/ratio-out-$$.ply"' EXIT
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'); $HAGG"
echo
echo "| points | regime | segment | features | ratio | segment µs/pt | peak RSS | bytes/pt | steal (s per run) |"
echo "|---|---|---|---|---|---|---|---|---|"
for n in $SIZES; do
  in="$OUT/bumpy-$n-shuffled.ply"
  [ -f "$in" ] || $HAGG generate bumpy-sphere -n "$n" --noise 0.001 --seed 1 --order shuffled -o "$in" -q
  for regime in $REGIMES; do
    : > "$log"
    for r in $(seq 1 "$REPEAT"); do
      for cmd in segment features; do
        if [ "$regime" = cold ]; then
          sleep "$SLEEP"
        else
          $HAGG "$cmd" "$in" -o "$OUT/ratio-out-$$.ply" -q
        fi
        s0=$(steal)
        /usr/bin/time -o "$log.t" -f "%e %M" $HAGG "$cmd" "$in" -o "$OUT/ratio-out-$$.ply" -q
        s1=$(steal)
        echo "$cmd $r $(cat "$log.t") $((s1 - s0))" >> "$log"
      done
    done
    python3 - "$log" "$n" "$regime" <<'PY'
import statistics, sys
log, n, regime = sys.argv[1], int(sys.argv[2]), sys.argv[3]
runs = {"segment": {}, "features": {}}
for line in open(log):
    cmd, r, wall, kib, steal = line.split()
    runs[cmd][int(r)] = (float(wall), int(kib) * 1024, int(steal) / 100)
def med(cmd, i):
    return statistics.median(v[i] for v in runs[cmd].values())
def span(cmd):
    w = [v[0] for v in runs[cmd].values()]
    return f"{statistics.median(w):.2f} s ({min(w):.2f}-{max(w):.2f})"
seg, feat = med("segment", 0), med("features", 0)
peak = max(v[1] for v in runs["segment"].values())
steals = [v[2] for c in runs for v in runs[c].values()]
print(f"| {n} | {regime} | {span('segment')} | {span('features')} | **{seg / feat:.2f}x** "
      f"| {seg / n * 1e6:.1f} | {peak / 1e6:.0f} MB | {peak / n:.0f} | {statistics.median(steals):.2f} |")
PY
  done
done
