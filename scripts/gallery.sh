#!/usr/bin/env bash
# Renders the README's gallery (docs/gallery/*.png) from the team's data folder.
#   scripts/gallery.sh                 # data from ../shared/data
#   DATA=/path/to/data scripts/gallery.sh
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-../shared/data}
OUT=docs/gallery
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
mkdir -p "$OUT"
cargo build --release --quiet
HAGG=target/release/hagg
# The bunny mesh: normals and signed curvature from the cotangent mesh graph.
$HAGG features "$DATA/meshes/bun_zipper.ply" -o "$TMP/bunny.ply" -q
$HAGG render "$TMP/bunny.ply" -o "$OUT/bunny-curvature.png" --view front --size 800x600
# The building scan coloured by its ground-truth planes (segment_index, -1 = none).
$HAGG render "$DATA/points/building.ply" -o "$OUT/building-planes.png" --color-by segment_index --size 800x600
# ... and segmented with --planar (--rest planes): each colour one plane.
$HAGG segment "$DATA/points/building.ply" -o "$TMP/building.ply" -q --planar
$HAGG render "$TMP/building.ply" -o "$OUT/building-segments.png" --color-by label --size 800x600
# PCL's table scene, unoriented PCA normals and curvature, four views.
$HAGG features "$DATA/points/table_scene_lms400.ply" -o "$TMP/table.ply" -q
$HAGG render "$TMP/table.ply" -o "$OUT/table-curvature.png" --views iso,top,front,side --size 1000x750
# hagg segment on the Swiss airborne tile: salient parts (the tree clumps) on the terrain.
$HAGG segment "$DATA/lidar/vol_total.las" -o "$TMP/vol.laz" -q
$HAGG render "$TMP/vol.laz" -o "$OUT/vol-segments.png" --color-by label --view top --size 900x600
# The elephant mesh's level-8 aggregates (15): legs, trunk, ears and tail are parts of their own.
$HAGG segment "$DATA/meshes/refined_elephant.ply" -o "$TMP/elephant.ply" --levels 8 -q
$HAGG render "$TMP/elephant.ply" -o "$OUT/elephant-level8.png" --color-by level_8 --size 800x600
ls -l "$OUT"
