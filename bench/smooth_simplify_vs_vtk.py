#!/usr/bin/python3
"""Smoothing and simplification: mmt against VTK on the same surfaces, in the same run.

Usage: smooth_simplify_vs_vtk.py BUILD_DIR VOLUME [VOLUME ...] [--downsample K]
Per volume, the raw interface surface from mmt, then
  smoothing:      mmt --smooth 10 (Taubin: 20 Laplacian steps) against
                  vtkWindowedSincPolyDataFilter, 20 iterations (20 Laplacian steps);
  simplification: mmt --simplify 0.1 against vtkQuadricDecimation, 90 % reduction (which
                  has no notion of labels, junctions or intersections);
times (mmt's from its report: smooth_s, simplify_s, both at --threads 2; VTK's around
Update()), ratio VTK / mmt (> 1: mmt is faster), and the symmetric Hausdorff distance of each
simplified surface to the raw one, vertices to triangles, by VTK's
vtkHausdorffDistancePointSetFilter (the same judge for both).
Then the time per removed triangle, the goal's measure: vtkQuadricDecimation (90 %) on VTK's
own surface of the volume (vtkDiscreteFlyingEdges3D over every label but 0, each interface
twice; with --downsample K the image is subsampled by vtkImageShrink3D, every K-th voxel,
where mmt takes the mode of each block) against mmt --simplify 0.1 at --threads 2, the best
of --repeat runs of each (default 3), and the ratio VTK / mmt (goal: 10 or more).
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import vtk


def read_surface(path):
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(path)
    geometry = vtk.vtkGeometryFilter()
    geometry.SetInputConnection(reader.GetOutputPort())
    geometry.Update()
    out = vtk.vtkPolyData()
    out.DeepCopy(geometry.GetOutput())
    return out


def timed(f):
    t0 = time.perf_counter()
    f.Update()
    return time.perf_counter() - t0


def hausdorff(a, b):
    h = vtk.vtkHausdorffDistancePointSetFilter()
    h.SetInputData(0, a)
    h.SetInputData(1, b)
    h.SetTargetDistanceMethod(vtk.vtkHausdorffDistancePointSetFilter.POINT_TO_CELL)
    h.Update()
    return h.GetOutput(0).GetFieldData().GetArray("HausdorffDistance").GetValue(0)


def mmt(build, volume, out, report, extra):
    subprocess.run([f"{build}/client/mmt", "mesh", volume, "--surface", out, "--report", report,
                    "--threads", "2", "-q"] + extra, check=True)
    with open(report) as f:
        return json.load(f)


def vtk_surface(volume, downsample):
    reader = vtk.vtkNIFTIImageReader()
    reader.SetFileName(volume)
    reader.Update()
    image = reader.GetOutputPort()
    if downsample > 1:
        shrink = vtk.vtkImageShrink3D()
        shrink.SetInputConnection(image)
        shrink.SetShrinkFactors(downsample, downsample, downsample)
        shrink.Update()
        image = shrink.GetOutputPort()
        data = shrink.GetOutput()
    else:
        data = reader.GetOutput()
    lo, hi = data.GetScalarRange()
    fe = vtk.vtkDiscreteFlyingEdges3D()
    fe.SetInputConnection(image)
    labels = [v for v in range(int(lo), int(hi) + 1) if v != 0]
    fe.SetNumberOfContours(len(labels))
    for i, v in enumerate(labels):
        fe.SetValue(i, v)
    fe.ComputeNormalsOff()
    fe.ComputeGradientsOff()
    fe.ComputeScalarsOff()
    fe.Update()
    out = vtk.vtkPolyData()
    out.DeepCopy(fe.GetOutput())
    return out


def per_removed_triangle(build, volume, extra, downsample, repeat, tmp):
    surface = vtk_surface(volume, downsample)
    n_vtk = surface.GetNumberOfCells()
    t_vtk, kept_vtk = float("inf"), 0
    t_mmt, n_mmt, kept_mmt = float("inf"), 0, 0
    for _ in range(repeat):
        decimate = vtk.vtkQuadricDecimation()
        decimate.SetInputData(surface)
        decimate.SetTargetReduction(0.9)
        t_vtk = min(t_vtk, timed(decimate))
        kept_vtk = decimate.GetOutput().GetNumberOfCells()
        r = mmt(build, volume, os.path.join(tmp, "p.vtu"), os.path.join(tmp, "p.json"),
                extra + ["--simplify", "0.1"])
        t_mmt = min(t_mmt, r["timings"]["simplify_s"])
        n_mmt, kept_mmt = r["surface"]["triangles"], r["simplified"][0]["triangles"]
        shape = r["simplified"][0]["triangle_shape"]
    us_vtk = 1e6 * t_vtk / max(1, n_vtk - kept_vtk)
    us_mmt = 1e6 * t_mmt / max(1, n_mmt - kept_mmt)
    print(f"  per removed triangle, best of {repeat}: VTK {us_vtk:.3f} us ({n_vtk} -> {kept_vtk} "
          f"triangles of its own surface, {t_vtk:.3f} s)   mmt {us_mmt:.3f} us ({n_mmt} -> "
          f"{kept_mmt}, {t_mmt:.3f} s)   ratio VTK/mmt {us_vtk / us_mmt:5.2f} (goal >= 10)")
    print(f"  mmt shapes at 10 %: smallest angle {shape['min_angle_deg']:.2f} deg, 1st percentile "
          f"{shape['min_angle_p1_deg']:.2f}, 5th {shape['min_angle_p5_deg']:.2f}")


def main():
    args = sys.argv[1:]
    repeat = 3
    if "--repeat" in args:
        i = args.index("--repeat")
        repeat = int(args[i + 1])
        del args[i:i + 2]
    extra = []
    if "--downsample" in args:
        i = args.index("--downsample")
        extra = ["--downsample", args[i + 1]]
        del args[i:i + 2]
    build, volumes = args[0], args[1:]
    print(f"VTK {vtk.vtkVersion.GetVTKVersion()}")
    with tempfile.TemporaryDirectory() as tmp:
        for volume in volumes:
            raw_path = os.path.join(tmp, "raw.vtu")
            r = mmt(build, volume, raw_path, os.path.join(tmp, "raw.json"), extra)
            raw = read_surface(raw_path)
            spacing = r["mesh_grid"]["spacing"]  # after downsampling
            print(f"\n{os.path.basename(volume)} {' '.join(extra)}: {raw.GetNumberOfCells()} "
                  f"triangles, meshed voxel {' x '.join(f'{s:g}' for s in spacing)} mm")

            sm = mmt(build, volume, os.path.join(tmp, "smooth.vtu"), os.path.join(tmp, "s.json"),
                     extra + ["--smooth", "10"])
            sinc = vtk.vtkWindowedSincPolyDataFilter()
            sinc.SetInputData(raw)
            sinc.SetNumberOfIterations(20)
            t_sinc = timed(sinc)
            t_smooth = sm["timings"]["smooth_s"]
            print(f"  smoothing   mmt {t_smooth:7.3f} s   VTK windowed sinc {t_sinc:7.3f} s   "
                  f"ratio VTK/mmt {t_sinc / t_smooth:5.2f}")

            simplified_path = os.path.join(tmp, "simple.vtu")
            si = mmt(build, volume, simplified_path, os.path.join(tmp, "d.json"),
                     extra + ["--simplify", "0.1"])
            decimate = vtk.vtkQuadricDecimation()
            decimate.SetInputData(raw)
            decimate.SetTargetReduction(0.9)
            t_vtk = timed(decimate)
            t_mmt = si["timings"]["simplify_s"]
            ours = read_surface(simplified_path)
            h_mmt = hausdorff(raw, ours)
            h_vtk = hausdorff(raw, decimate.GetOutput())
            print(f"  simplify    mmt {t_mmt:7.3f} s ({ours.GetNumberOfCells()} triangles)   "
                  f"VTK quadric {t_vtk:7.3f} s ({decimate.GetOutput().GetNumberOfCells()})   "
                  f"ratio VTK/mmt {t_vtk / t_mmt:5.2f}")
            print(f"  Hausdorff   mmt {h_mmt:.4f} mm   VTK {h_vtk:.4f} mm   "
                  f"(smallest voxel side {min(spacing):g} mm)")
            per_removed_triangle(build, volume, extra, int(extra[1]) if extra else 1, repeat, tmp)


if __name__ == "__main__":
    main()
