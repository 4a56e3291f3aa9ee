#!/usr/bin/python3
"""Surface extraction: mmt against VTK's vtkDiscreteFlyingEdges3D on the same volumes, same run.

Usage: surface_vs_vtk.py BUILD_DIR VOLUME [VOLUME ...]
Prints, per volume and thread count, both times (best of the repeats, warm), the ratio
VTK time / mmt time (> 1: mmt is faster), and mmt's peak memory against input + 2 x output.
"""
import json
import subprocess
import sys
import time

import numpy as np
import vtk
from vtk.util import numpy_support


def read_with_vtk_types(path):
    """The volume as vtkImageData (through mmt's own reader: dump to raw via numpy)."""
    reader = vtk.vtkNIFTIImageReader() if path.endswith((".nii", ".nii.gz")) else vtk.vtkNrrdReader()
    reader.SetFileName(path)
    reader.Update()
    return reader.GetOutput()


def vtk_seconds(image, labels, threads, repeat):
    vtk.vtkSMPTools.Initialize(threads)
    times, cells = [], 0
    for _ in range(repeat):
        f = vtk.vtkDiscreteFlyingEdges3D()
        f.SetInputData(image)
        for n, label in enumerate(labels):
            f.SetValue(n, label)
        t0 = time.perf_counter()
        f.Update()
        times.append(time.perf_counter() - t0)
        cells = f.GetOutput().GetNumberOfCells()
    return min(times), sorted(times)[len(times) // 2], cells


def main():
    build, volumes = sys.argv[1], sys.argv[2:]
    bench = f"{build}/bench/mesh_bench"
    print(f"VTK {vtk.vtkVersion.GetVTKVersion()} SMP backend {vtk.vtkSMPTools.GetBackend()}")
    for path in volumes:
        image = read_with_vtk_types(path)
        scalars = numpy_support.vtk_to_numpy(image.GetPointData().GetScalars())
        labels = [int(v) for v in np.unique(scalars) if v != 0]
        voxels = scalars.size
        print(f"\n{path}: {image.GetDimensions()} = {voxels / 1e6:.1f} Mvoxels, labels {labels}")
        for threads in (1, 2):
            out = subprocess.run([bench, path, "--threads", str(threads), "--repeat", "7"],
                                 check=True, capture_output=True, text=True).stdout
            m = json.loads(out)
            v_best, v_median, v_cells = vtk_seconds(image, labels, threads, 7)
            print(f"  {threads} thread{'s' if threads > 1 else ' '}: mmt {m['best_s'] * 1e3:7.1f} ms"
                  f" (median {m['median_s'] * 1e3:.1f}, first {m['first_s'] * 1e3:.1f}),"
                  f" {voxels / m['best_s'] / 1e6:6.0f} Mvoxel/s, {m['triangles']} triangles | "
                  f"VTK {v_best * 1e3:7.1f} ms (median {v_median * 1e3:.1f}), {voxels / v_best / 1e6:6.0f} "
                  f"Mvoxel/s, {v_cells} triangles | ratio VTK/mmt {v_best / m['best_s']:.2f}")
        out = subprocess.run([bench, path, "--threads", "2", "--peak"], check=True,
                             capture_output=True, text=True).stdout
        m = json.loads(out)
        budget = m["input_bytes"] + 2 * m["output_bytes"]
        print(f"  peak memory {m['peak_rss_bytes'] / 2**20:.0f} MiB (before meshing "
              f"{m['rss_before_mesh_bytes'] / 2**20:.0f} MiB); input {m['input_bytes'] / 2**20:.0f} MiB,"
              f" output {m['output_bytes'] / 2**20:.0f} MiB; peak / (input + 2 x output) = "
              f"{m['peak_rss_bytes'] / budget:.2f}")


if __name__ == "__main__":
    main()
