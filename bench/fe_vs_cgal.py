#!/usr/bin/python3
"""FE meshes: `mmt mesh --fe-volume` against CGAL Mesh_3 (python3-pygalmesh), same run.

Usage: fe_vs_cgal.py BUILD_DIR VOLUME [--smooth N] [--simplify F] [--threads T]
mmt: the whole FE stage (`fe_s`: every level's tetrahedralization and checks) after
smoothing and simplification, tetrahedra per second of it, and the dihedral figures from the
report. CGAL (single-threaded, as volume_vs_cgal.py runs it): tetrahedra per second on the same
volume. Prints the ratio of the two rates.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from volume_vs_cgal import cgal  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("build")
    parser.add_argument("volume")
    parser.add_argument("--smooth", type=int, default=10)
    parser.add_argument("--simplify", default="0.1")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as work:
        report = os.path.join(work, "r.json")
        subprocess.run([f"{args.build}/client/mmt", "mesh", args.volume, "--smooth", str(args.smooth),
                        "--simplify", args.simplify, "--fe-volume", os.path.join(work, "fe.vtu"),
                        "--report", report, "--threads", str(args.threads), "-q"], check=True)
        with open(report) as f:
            r = json.load(f)
    fe_s = r["timings"]["fe_s"]
    tets = sum(f["elements"] for f in r["fe_volumes"])
    print(f"{args.volume}: mmt FE stage (--smooth {args.smooth} --simplify {args.simplify}, "
          f"{args.threads} threads): {tets} tetrahedra in {fe_s:.2f} s = {tets / fe_s / 1e3:.0f} k tets/s"
          f" (surface shaping {r['timings'].get('fe_shape_s', 0):.2f} s of it; load average before "
          f"{load_before:.1f}, after {os.getloadavg()[0]:.1f})")
    for f in r["fe_volumes"]:
        print(f"  level {f['fraction']}: {f['elements']} tetrahedra, {f['seconds']:.2f} s, smallest dihedral "
              f"{f['min_dihedral_deg']:.2f} deg, 1st percentile {f['min_dihedral_p1_deg']:.1f}, "
              f"5th {f['min_dihedral_p5_deg']:.1f}")
    seconds, cgal_tets, cgal_min = cgal(args.volume)
    print(f"  CGAL Mesh_3 (1 thread): {cgal_tets} tetrahedra in {seconds:.2f} s = "
          f"{cgal_tets / seconds / 1e3:.0f} k tets/s, smallest dihedral {cgal_min:.2f} deg")
    print(f"  mmt FE / CGAL rate: {(tets / fe_s) / (cgal_tets / seconds):.2f}x "
          f"(load average {os.getloadavg()[0]:.1f}: wall-clock rates move with it)")


if __name__ == "__main__":
    main()
