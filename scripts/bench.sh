#!/usr/bin/env bash
# End-to-end benchmark of `hagg features`: generates a noisy 1M-point surface (a bumpy sphere,
# noise 0.1% of its radius, seed 1) in shuffled and in Morton order, runs it REPEAT times (default
# 3), and prints per stage the median seconds and points/s, plus the process's peak RSS.
#
#   scripts/bench.sh            # 1M points
#   N=4000000 scripts/bench.sh  # another size
#   GEOM_K=20 scripts/bench.sh  # the geometry neighbourhood the peers use
#   ORIENT=propagate scripts/bench.sh  # with the default orientation (the peers do not orient)
#   PEERS=/path/to/venv scripts/bench.sh   # also time Open3D estimate_normals (k=20) on the same files
#   PCL=/path/to/pcl_seg scripts/bench.sh  # also time PCL NormalEstimationOMP (k=20), built from
#                                          # shared/peers/pcl (see shared/PEERS.md)
set -euo pipefail
cd "$(dirname "$0")/.."
N=${N:-1000000}
REPEAT=${REPEAT:-3}
GEOM_K=${GEOM_K:-40}
ORIENT=${ORIENT:-none}
OUT=${OUT:-bench-out}
mkdir -p "$OUT"
cargo build --release --quiet
HAGG=target/release/hagg
echo "machine: $(nproc) cores, $(awk '/MemTotal/ {printf "%.0f GiB", $2/1048576}' /proc/meminfo), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
for order in shuffled morton; do
  in="$OUT/bumpy-$N-$order.ply"
  [ -f "$in" ] || $HAGG generate bumpy-sphere -n "$N" --noise 0.001 --seed 1 --order "$order" -o "$in"
  for r in $(seq 1 "$REPEAT"); do
    $HAGG features "$in" -o "$OUT/out.ply" --geom-k "$GEOM_K" --orient "$ORIENT" --report "$OUT/report-$order-$r.json" -q
  done
  python3 - "$OUT" "$order" "$REPEAT" "$N" <<'PY'
import json, statistics, sys
out, order, repeat, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
reports = [json.load(open(f"{out}/report-{order}-{r}.json")) for r in range(1, repeat + 1)]
stages = [t["stage"] for t in reports[0]["timings"]]
print(f"\n{n} points, {order} order, k=20, geom_k={reports[0]['parameters']['geom_k']}, orientation {reports[0]['normal_orientation']}, {reports[0]['threads']} threads, median of {repeat}")
print(f"  {'stage':<22}{'seconds':>10}{'points/s':>14}")
for s in stages + ["total"]:
    if s == "total":
        v = statistics.median(r["total_seconds"] for r in reports)
    else:
        v = statistics.median(next(t["seconds"] for t in r["timings"] if t["stage"] == s) for r in reports)
    print(f"  {s:<22}{v:>10.3f}{n / v if v > 0 else float('inf'):>14,.0f}")
rss = max(r["peak_rss_bytes"] for r in reports)
print(f"  peak RSS {rss / 1e6:.0f} MB ({rss / n:.0f} bytes/point)")
PY
  if [ -n "${PCL:-}" ]; then
    for r in $(seq 1 "$REPEAT"); do
      "$PCL" "$in" "$OUT/pcl" --modes normals --k 20 --no-write 2>/dev/null | awk '/STAGE (kdtree_build|normals_k20)/ {s += $3} END {print s}'
    done | sort -n | awk '{a[NR] = $1} END {printf "  PCL NormalEstimationOMP k=20 (tree + normals, computation only): %.3f s\n", a[int((NR + 1) / 2)]}'
  fi
  if [ -n "${PEERS:-}" ]; then
    "$PEERS/bin/python" - "$in" <<'PY'
import statistics, sys, time
import open3d as o3d
pc = o3d.io.read_point_cloud(sys.argv[1])
times = []
for _ in range(3):
    q = o3d.geometry.PointCloud(pc)
    t = time.perf_counter(); q.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(20)); times.append(time.perf_counter() - t)
print(f"  Open3D estimate_normals k=20 (computation only): {statistics.median(times):.3f} s")
PY
  fi
done
