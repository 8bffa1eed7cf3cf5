#!/usr/bin/env bash
# Compares two per-part logs of scripts/sweep.sh (PARTS=file), part by part: how many parts have a
# best IoU >= 0.9 in each, over the scenes both logs hold, and every part that crosses 0.9 or
# moves by more than 0.1 (and every scene whose ARI moves by more than 0.01). A difference in the
# sweep's means within the noise floor (README) may still be one-sided part by part.
#
#   PARTS=/tmp/a.log scripts/sweep.sh; PARTS=/tmp/b.log SEGMENT_ARGS=... scripts/sweep.sh
#   scripts/parts-diff.sh /tmp/a.log /tmp/b.log
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 BEFORE.log AFTER.log" >&2; exit 2; }
python3 - "$1" "$2" <<'PY'
import sys

def load(path):
    scenes = {}
    for line in open(path):
        f = line.split()
        if len(f) >= 2:
            parts = {}
            for p in f[2:]:
                part, _, iou = p.split(':')
                parts[part] = float(iou)
            scenes[f[0]] = (float(f[1]), parts)
    return scenes

a, b = load(sys.argv[1]), load(sys.argv[2])
common = [k for k in a if k in b]
found = [0, 0]
total = 0
changes = []
for k in common:
    name = k.rsplit('/', 1)[-1].removesuffix('.ply')
    for part, x in a[k][1].items():
        y = b[k][1].get(part, 0.0)
        total += 1
        found[0] += x >= 0.9
        found[1] += y >= 0.9
        if (x >= 0.9) != (y >= 0.9) or abs(x - y) > 0.1:
            changes.append(f'{name} part {part}: {x:.2f} -> {y:.2f}')
    if abs(a[k][0] - b[k][0]) > 0.01:
        changes.append(f'{name} ARI: {a[k][0]:.3f} -> {b[k][0]:.3f}')
print(f'{len(common)} scenes, {total} parts: best IoU >= 0.9 {found[0]} -> {found[1]}')
for c in changes:
    print(c)
PY
