#!/usr/bin/env bash
# Normal orientation against the truth: for each synthetic scene (`hagg generate`, once with its
# true normals, once without), runs `hagg features` on the points alone and `hagg score --normals`
# against the true normals, and prints one row per scene: the share of normals inside out, the
# median angle between estimate and truth as lines, and the part with the largest share inside
# out; then the mean share over the scenes (the figure ARCHITECTURE.md quotes).
#
#   scripts/orientation.sh                                  # 60 scenes, a few minutes on 2 cores
#   SIZES=100000 FALLOFFS=10 scripts/orientation.sh
#   FEATURES_ARGS="--geom-k 40" scripts/orientation.sh      # measure an option
#   HAGG=/other/build/hagg scripts/orientation.sh           # a given binary (no cargo build)
set -euo pipefail
cd "$(dirname "$0")/.."
SIZES=${SIZES:-"25000 100000 400000"}
NOISES=${NOISES:-"0.0005 0.003"}
FALLOFFS=${FALLOFFS:-"1 10"}
SCENES=${SCENES:-"eight-parts layout:1 layout:2 layout:3 layout:4"}
SEED=${SEED:-1}
FEATURES_ARGS=${FEATURES_ARGS:-}
OUT=${OUT:-bench-out/orient}
mkdir -p "$OUT"
feat="$OUT/features-$$.ply"
score="$OUT/score-$$.json"
shares="$OUT/shares-$$.txt"
trap 'rm -f "$feat" "$score" "$shares"' EXIT
: > "$shares"
if [ -z "${HAGG:-}" ]; then
  cargo build --release --quiet
  HAGG=target/release/hagg
fi
echo "features options: ${FEATURES_ARGS:-(defaults)}; seed $SEED"
echo
echo "| scene | points | noise | falloff | inside out | median line angle | worst part (inside out / points) |"
echo "|---|---|---|---|---|---|---|"
for scene in $SCENES; do
  shape=${scene%%:*}
  layout=1
  [ "$shape" != "$scene" ] && layout=${scene#*:}
  for n in $SIZES; do
    for noise in $NOISES; do
      for falloff in $FALLOFFS; do
        base="$OUT/$shape-$layout-$n-$noise-$falloff-$SEED"
        gen=(generate "$shape" --layout "$layout" -n "$n" --noise "$noise" --falloff "$falloff"
          --seed "$SEED" -q)
        [ -f "$base-normals.ply" ] || $HAGG "${gen[@]}" --normals -o "$base-normals.ply"
        [ -f "$base.ply" ] || $HAGG "${gen[@]}" -o "$base.ply"
        # shellcheck disable=SC2086
        $HAGG features "$base.ply" -o "$feat" -q $FEATURES_ARGS
        $HAGG score "$feat" --truth "$base-normals.ply" --truth-property part --property part \
          --normals --json > "$score"
        python3 - "$score" "$scene" "$n" "$noise" "$falloff" "$shares" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))["normals"]
scene, n, noise, falloff, shares = sys.argv[2:7]
worst = max(s["parts"], key=lambda p: p[2] / max(p[1], 1))
print(f'| {scene} | {n} | {noise} | {falloff} | {100 * s["share_inside_out"]:.2f}% '
      f'| {s["median_line_angle_degrees"]:.2f}° | {worst[0]} ({worst[2]} / {worst[1]}) |')
open(shares, "a").write(f'{s["share_inside_out"]}\n')
PY
      done
    done
  done
done
python3 - "$shares" <<'PY'
import sys
v = [float(l) for l in open(sys.argv[1]) if l.strip()]
print(f'\n{len(v)} scenes: mean share inside out {100 * sum(v) / max(len(v), 1):.2f}%')
PY
