#!/usr/bin/python3
"""The scan stage's steps done with Open3D (Debian's python3-open3d 0.16), for comparison.

Same steps and parameters as the stock-PCL pipeline of scan_bench.cc, on one thread
(OMP_NUM_THREADS=1): voxel grid 1.5 mm, statistical outlier removal (k = 50, 1 sigma), a sphere
fit, the groove band 0.5-6 mm below the sphere, Euclidean clusters of 3 mm (DBSCAN with one
point, clusters under 30 points dropped). Open3D 0.16 has no sphere model, so the sphere is an
algebraic least-squares fit in numpy on the cleaned cloud (it has no RANSAC: it relies on the
outlier removal before it).

  /usr/bin/python3 tools/bench/open3d_scan.py SCAN.ply [--repeat 5] [--truth SCAN.truth.json]

Prints one line per step, "step ms", then "total ms", the centre and, with --truth, the centre
error against the simulator's ground truth.
"""
import argparse
import json
import os
import statistics
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
try:
    import numpy as np
    import open3d as o3d
except ImportError as e:  # the benchmark scripts say what is missing, never a traceback
    print(f"open3d_scan: {e} (apt-get install python3-open3d)", file=sys.stderr)
    sys.exit(3)


def run(pcd):
    t = {}
    t0 = time.perf_counter()
    down = pcd.voxel_down_sample(1.5)
    t1 = time.perf_counter()
    clean, _ = down.remove_statistical_outlier(nb_neighbors=50, std_ratio=1.0)
    t2 = time.perf_counter()
    p = np.asarray(clean.points)
    # |x|^2 = 2 c.x + (r^2 - |c|^2): linear in (c, k).
    a = np.hstack([2.0 * p, np.ones((len(p), 1))])
    sol, *_ = np.linalg.lstsq(a, (p * p).sum(axis=1), rcond=None)
    centre = sol[:3]
    radius = float(np.sqrt(sol[3] + centre @ centre))
    t3 = time.perf_counter()
    r = np.linalg.norm(p - centre, axis=1)
    band = o3d.geometry.PointCloud(
        o3d.utility.Vector3dVector(p[(r < radius - 0.5) & (r > radius - 6.0)] - centre))
    labels = np.asarray(band.cluster_dbscan(eps=3.0, min_points=1))
    groove_points = 0
    if labels.size:
        counts = np.bincount(labels[labels >= 0])
        groove_points = int(counts[counts >= 30].sum())
    t4 = time.perf_counter()
    t["voxel grid 1.5 mm"] = (t1 - t0) * 1e3
    t["outlier removal"] = (t2 - t1) * 1e3
    t["sphere fit"] = (t3 - t2) * 1e3
    t["groove points + clusters"] = (t4 - t3) * 1e3
    t["total"] = (t4 - t0) * 1e3
    return t, centre, radius, groove_points


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scan")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--truth", default="")
    args = ap.parse_args()
    pcd = o3d.io.read_point_cloud(args.scan)
    if len(pcd.points) == 0:
        print(f"open3d_scan: {args.scan}: no points read", file=sys.stderr)
        return 1
    run(pcd)  # warm-up, as scan_bench.cc does for its two pipelines
    runs = [run(pcd) for _ in range(max(args.repeat, 1))]
    for step in runs[0][0]:
        print(f"{step}\t{statistics.median(r[0][step] for r in runs):.2f}")
    _, centre, radius, groove = runs[-1]
    print(f"centre\t{centre[0]:.4f} {centre[1]:.4f} {centre[2]:.4f}\nradius\t{radius:.4f}")
    print(f"groove points\t{groove}")
    if args.truth:
        with open(args.truth) as f:
            sphere = json.load(f)["sphere"]  # the simulator's truth file (mm, scan frame)
        print(f"centre error\t{np.linalg.norm(centre - np.array(sphere['center'])):.4f}")
        print(f"radius error\t{radius - sphere['radius']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
