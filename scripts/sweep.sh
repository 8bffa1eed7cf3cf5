#!/usr/bin/env bash
# Quality sweep (issue: one set of defaults at every density and noise level). Generates scenes of
# touching parts with ground truth (`hagg generate ... --falloff --layout`, property `part`), runs
# `hagg segment` with the defaults (plus $SEGMENT_ARGS), scores the `label` partition with `hagg
# score`, and prints one row per cell: adjusted Rand index and parts found (best IoU >= 0.9), each
# as the median / worst over the scenes of that cell; then one line of means over the cells (the
# figures the README quotes for each option).
#
#   scripts/sweep.sh                                 # the default grid (a few minutes on 2 cores)
#   SIZES="25000 100000" NOISES="0.001" scripts/sweep.sh
#   SCENES="eight-parts layout:1 layout:2 layout:3" SEEDS="1 2" scripts/sweep.sh
#   SEGMENT_ARGS="--relax swa" scripts/sweep.sh      # measure an option against the defaults
#   HAGG=/other/build/hagg scripts/sweep.sh          # a given binary (no cargo build)
#   SCENES="blocks:1 blocks:2 blocks:3" TRUTH=face SEGMENT_ARGS=--planar scripts/sweep.sh
#                                                    # planes as the truth (city blocks)
#   ROTATE=1 scripts/sweep.sh                        # the same scenes turned 1° about z: how
#                                                    # much the figures move when nothing should
#   PARTS=a.log scripts/sweep.sh                     # also append each scene's per-part best IoU
#                                                    # to a.log; scripts/parts-diff.sh a.log b.log
#                                                    # compares two options part by part
#
# Noise is the standard deviation along the normal as a fraction of the scene's bounding-box
# diagonal; falloff is the ratio of densest to sparsest density (LiDAR-like, 1 = uniform).
set -euo pipefail
cd "$(dirname "$0")/.."
SIZES=${SIZES:-"25000 100000 400000 1000000"}
NOISES=${NOISES:-"0.0005 0.001 0.003"}
FALLOFFS=${FALLOFFS:-"1 10"}
SCENES=${SCENES:-"eight-parts layout:1 layout:2"}
SEEDS=${SEEDS:-"1"}
SEGMENT_ARGS=${SEGMENT_ARGS:-}
TRUTH=${TRUTH:-part}
PARTS=${PARTS:-}
ROTATE=${ROTATE:-0}
OUT=${OUT:-bench-out/sweep}
mkdir -p "$OUT"
# Per-run scratch files, so sweeps with different options can share $OUT (and its scenes).
seg="$OUT/seg-$$.ply"
score="$OUT/score-$$.json"
cells="$OUT/cells-$$.txt"
trap 'rm -f "$seg" "$score" "$cells"' EXIT
: > "$cells"
if [ -z "${HAGG:-}" ]; then
  cargo build --release --quiet
  HAGG=target/release/hagg
fi
echo "segment options: ${SEGMENT_ARGS:-(defaults)}; scenes: $SCENES; seeds: $SEEDS; truth: $TRUTH; rotated: $ROTATE°"
echo
echo "| points | noise | falloff | ARI median | ARI worst | parts found median | parts found worst | seconds (median) |"
echo "|---|---|---|---|---|---|---|---|"
for n in $SIZES; do
  for noise in $NOISES; do
    for falloff in $FALLOFFS; do
      rows=()
      for scene in $SCENES; do
        shape=${scene%%:*}
        layout=1
        [ "$shape" != "$scene" ] && layout=${scene#*:}
        for seed in $SEEDS; do
          in="$OUT/$shape-$layout-$n-$noise-$falloff-$seed.ply"
          turn=()
          if [ "$ROTATE" != 0 ]; then
            in="${in%.ply}-rot$ROTATE.ply"
            turn=(--rotate "$ROTATE")
          fi
          [ -f "$in" ] || $HAGG generate "$shape" --layout "$layout" -n "$n" --noise "$noise" \
            --falloff "$falloff" --seed "$seed" "${turn[@]}" -o "$in"
          start=$(date +%s.%N)
          # shellcheck disable=SC2086
          $HAGG segment "$in" -o "$seg" -q $SEGMENT_ARGS
          end=$(date +%s.%N)
          $HAGG score "$seg" --truth "$in" --truth-property "$TRUTH" --json -q > "$score"
          if [ -n "$PARTS" ]; then
            # One line a scene: its file, ARI and part:points:best-IoU for every truth part.
            python3 - "$score" "$in" >> "$PARTS" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(sys.argv[2], f'{s["ari"]:.3f}', ' '.join(f'{p[0]}:{p[1]}:{p[2]:.2f}' for p in s['parts']))
PY
          fi
          rows+=("$(python3 - "$score" "$start" "$end" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
found = sum(1 for p in s["parts"] if p[2] >= 0.9)
print(f'{s["ari"]:.3f} {found} {len(s["parts"])} {float(sys.argv[3]) - float(sys.argv[2]):.2f}')
PY
)")
        done
      done
      printf '%s\n' "${rows[@]}" | python3 -c "
import statistics, sys
rows = [l.split() for l in sys.stdin if l.strip()]
ari = [float(r[0]) for r in rows]
found = [(int(r[1]), int(r[2])) for r in rows]
secs = [float(r[3]) for r in rows]
frac = sorted(found, key=lambda f: f[0] / f[1])
med = frac[(len(frac) - 1) // 2]
print(f'| $n | $noise | $falloff | {statistics.median(ari):.3f} | {min(ari):.3f} | {med[0]}/{med[1]} | {frac[0][0]}/{frac[0][1]} | {statistics.median(secs):.2f} |')
" | tee -a "$cells"
    done
  done
done
# The figures the README quotes per option: means over the cells of the median and the worst ARI,
# and the sum over the cells of the median parts found.
python3 - "$cells" <<'PY'
import sys
rows = [[c.strip() for c in l.split('|')[1:-1]] for l in open(sys.argv[1]) if l.startswith('|')]
if rows:
    n = len(rows)
    ari = sum(float(r[3]) for r in rows) / n
    worst = sum(float(r[4]) for r in rows) / n
    parts = sum(int(r[5].split('/')[0]) for r in rows)
    print(f'\n{n} cells: mean ARI {ari:.3f}, mean worst ARI {worst:.3f}, parts found {parts}')
PY
