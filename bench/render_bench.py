#!/usr/bin/python3
"""Pictures of the 128 mouse phantom's surface (884 k triangles): `mmt render` wall time, best
of N runs, against the anchor of the same run: `mmt mesh` making that surface (its total_s).

Usage: render_bench.py BUILD_DIR [RUNS]
"""
import json
import os
import subprocess
import sys
import time


def best(args, runs):
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    build = sys.argv[1]
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    mmt = os.path.join(build, "client", "mmt")
    work = os.path.join(build, "bench-data")
    os.makedirs(work, exist_ok=True)
    image = os.path.join(work, "mouse128.nii.gz")
    if not os.path.exists(image):
        subprocess.run([mmt, "phantom", "mouse", image, "--size", "128", "-q"], check=True)
    surface, report = os.path.join(work, "mouse128.vtu"), os.path.join(work, "render_mesh.json")
    mesh_s = best([mmt, "mesh", image, "--surface", surface, "--report", report, "-q"], runs)
    with open(report) as f:
        triangles = json.load(f)["surface"]["triangles"]
    print(f"anchor: mmt mesh (read, extract, measure, write) {mesh_s:.3f} s, {triangles} triangles")
    for name, extra in (("3-D view", ["--view", "3d"]),
                        ("3-D view cut along y + 3 slices", ["--cut", "y", "--volume-image", image]),
                        ("the same as PDF", ["--cut", "y", "--volume-image", image])):
        out = os.path.join(work, "render." + ("pdf" if "PDF" in name else "png"))
        t = best([mmt, "render", surface, out, "-q"] + extra, runs)
        print(f"mmt render, {name}: {t:.3f} s best of {runs} ({t / mesh_s:.2f} x the anchor)")


if __name__ == "__main__":
    main()
