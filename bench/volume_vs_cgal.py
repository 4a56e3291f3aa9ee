#!/usr/bin/python3
"""Volume meshing: mmt against CGAL Mesh_3 (python3-pygalmesh) on the same volumes, same run.

Usage: volume_vs_cgal.py BUILD_DIR MMT_VOLUME [...] --cgal CGAL_VOLUME [...]
mmt: elements per second (best of 3, in-process, reading excluded) at 1 and 2 threads, mixed and
pure tetrahedra, air (label 0) excluded, and peak memory per element. CGAL (single-threaded):
time, tetrahedra, smallest dihedral angle, on the volumes after --cgal (CGAL is slow: give it
the smaller ones), next to mmt's figures on the same volumes.
"""
import json
import os
import subprocess
import sys
import time

import numpy as np
import pygalmesh
import vtk
from vtk.util import numpy_support


def load(path):
    reader = vtk.vtkNIFTIImageReader()
    reader.SetFileName(path)
    reader.Update()
    image = reader.GetOutput()
    nx, ny, nz = image.GetDimensions()
    labels = numpy_support.vtk_to_numpy(image.GetPointData().GetScalars())
    return labels.reshape(nz, ny, nx).transpose(2, 1, 0).astype(np.uint8).copy(), image.GetSpacing()


def dihedral_min(points, tets):
    """Smallest dihedral angle (degrees) of a tetrahedral mesh."""
    p = points[tets]
    faces = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
    normals = []
    for a, b, c in faces:
        n = np.cross(p[:, b] - p[:, a], p[:, c] - p[:, a])
        # orient outward: away from the fourth vertex
        d = [x for x in range(4) if x not in (a, b, c)][0]
        sign = np.sign(np.einsum("ij,ij->i", n, p[:, d] - p[:, a]))
        normals.append(-n * sign[:, None] / np.linalg.norm(n, axis=1)[:, None])
    lowest = 180.0
    for i in range(4):
        for j in range(i + 1, 4):
            cos = np.clip(np.einsum("ij,ij->i", normals[i], normals[j]), -1, 1)
            lowest = min(lowest, float((180 - np.degrees(np.arccos(cos))).min()))
    return lowest


def cgal(path):
    labels, spacing = load(path)
    h = min(spacing)
    # CGAL prints its refinement progress regardless of verbose=False: silence it at the fd level.
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    try:
        t0 = time.perf_counter()
        mesh = pygalmesh.generate_from_array(labels, spacing, max_facet_distance=1.0 * h,
                                             max_cell_circumradius=2.0 * h, perturb=False,
                                             exude=False, verbose=False)
        seconds = time.perf_counter() - t0
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(devnull)
    tets = np.concatenate([c.data for c in mesh.cells if c.type == "tetra"])
    return seconds, len(tets), dihedral_min(mesh.points, tets)


def mmt(build, path, threads, pure, peak=False):
    args = [f"{build}/bench/mesh_bench", path, "--volume", "--threads", str(threads)]
    args += ["--pure-tets"] if pure else []
    args += ["--peak"] if peak else ["--repeat", "3"]
    return json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)


def main():
    build, rest = sys.argv[1], sys.argv[2:]
    split = rest.index("--cgal") if "--cgal" in rest else len(rest)
    volumes, cgal_volumes = rest[:split], rest[split + 1:]
    for path in volumes:
        print(f"\n{path}")
        for pure in (False, True):
            line = []
            for threads in (1, 2):
                m = mmt(build, path, threads, pure)
                line.append(f"{threads} thread{'s' if threads > 1 else ''}: "
                            f"{m['best_s'] * 1e3:.0f} ms = {m['elements'] / m['best_s'] / 1e6:.1f} M elements/s")
            p = mmt(build, path, 2, pure, peak=True)
            print(f"  mmt {'pure' if pure else 'mixed'}: {p['elements']} elements, {p['volume_vertices']} "
                  f"vertices; {'; '.join(line)}; peak {p['peak_rss_bytes'] / 2**20:.0f} MiB = "
                  f"{p['peak_rss_bytes'] / p['elements']:.1f} bytes/element")
    for path in cgal_volumes:
        seconds, tets, dmin = cgal(path)
        m = mmt(build, path, 1, True)
        stats = subprocess.run([f"{build}/client/mmt", "mesh", path, "--volume", "/tmp/mmt_bench.vtu",
                                "--pure-tets", "--report", "/tmp/mmt_bench.json", "-q", "--threads", "1"],
                               check=True)
        with open("/tmp/mmt_bench.json") as f:
            report = json.load(f)["volume"]
        print(f"\n{path}: CGAL Mesh_3 (1 thread, facet distance 1 voxel, circumradius 2 voxels, no "
              f"perturb/exude) {seconds:.2f} s, {tets} tetrahedra = {tets / seconds / 1e3:.0f} k/s, min "
              f"dihedral {dmin:.2f} deg | mmt --pure-tets (1 thread) {m['best_s']:.3f} s, "
              f"{m['elements']} tetrahedra = {m['elements'] / m['best_s'] / 1e6:.1f} M/s, min dihedral "
              f"{report['min_dihedral_deg']:.2f} deg | time ratio CGAL/mmt {seconds / m['best_s']:.0f}")


if __name__ == "__main__":
    main()
