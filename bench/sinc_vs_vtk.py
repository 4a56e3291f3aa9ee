#!/usr/bin/python3
"""Windowed-sinc smoothing: mmt against VTK's vtkWindowedSincPolyDataFilter, in the same run.

Usage: sinc_vs_vtk.py BUILD_DIR [--size N] [--iterations N] [--threads T[,T...]] [--repeat R]
                      [VOLUME.nii[.gz] ...]

Nested spheres (generated: an N^3 box, default 128, 1 mm voxels, concentric spheres of radius
0.45 N, 0.3 N and 0.15 N voxels), then each VOLUME given:
  speed:    time per triangle per iteration, best of R runs (default 3): mmt --smooth N
            (sinc, default 20 iterations) at each of --threads T (default 1,2: one line each;
            VTK 9.1's filter is single-threaded, so its time is the same for every line) from
            its report's smooth_s (everything: topology, the filter, the validity and
            intersection checks, the volume restoration), against
            vtkWindowedSincPolyDataFilter with N iterations (pass band 0.01, normalized
            coordinates) around Update(), on VTK's own surface (vtkDiscreteFlyingEdges3D over
            every label but 0) and on mmt's raw surface; ratio VTK / mmt (>= 1: mmt as fast);
  fidelity: on the spheres, the area-weighted mean and 95th percentile of the angle between
            each triangle's normal and the sphere's, the RMS radial error of the vertices
            (voxels) and (mmt) the enclosed volume against the unsmoothed surface's, for mmt at
            N and 2N iterations and VTK (its surface, pass band 0.1 and 0.01).
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import vtk
from vtk.util.numpy_support import numpy_to_vtk, vtk_to_numpy


def spheres_image(n):
    c = 0.5 * (n - 1)
    radii = [0.45 * n, 0.3 * n, 0.15 * n]
    z, y, x = np.mgrid[0:n, 0:n, 0:n]
    r = np.sqrt((x - c) ** 2 + (y - c) ** 2 + (z - c) ** 2)
    labels = sum((r < radius).astype(np.uint8) for radius in radii)
    image = vtk.vtkImageData()
    image.SetDimensions(n, n, n)
    image.SetSpacing(1, 1, 1)
    image.SetOrigin(0, 0, 0)
    array = numpy_to_vtk(labels.ravel(order="C"), deep=True, array_type=vtk.VTK_UNSIGNED_CHAR)
    image.GetPointData().SetScalars(array)
    return image, radii


def write_nifti(image, path):
    w = vtk.vtkNIFTIImageWriter()
    w.SetInputData(image)
    w.SetFileName(path)
    w.Write()


def read_image(path):
    r = vtk.vtkNIFTIImageReader()
    r.SetFileName(path)
    r.Update()
    out = vtk.vtkImageData()
    out.DeepCopy(r.GetOutput())
    return out


def flying_edges(image):
    lo, hi = image.GetScalarRange()
    fe = vtk.vtkDiscreteFlyingEdges3D()
    fe.SetInputData(image)
    labels = [v for v in range(int(lo), int(hi) + 1) if v != 0]
    fe.SetNumberOfContours(len(labels))
    for i, v in enumerate(labels):
        fe.SetValue(i, v)
    fe.ComputeNormalsOff()
    fe.ComputeGradientsOff()
    fe.ComputeScalarsOn()
    fe.Update()
    out = vtk.vtkPolyData()
    out.DeepCopy(fe.GetOutput())
    return out


def vtk_sinc(surface, iterations, pass_band):
    f = vtk.vtkWindowedSincPolyDataFilter()
    f.SetInputData(surface)
    f.SetNumberOfIterations(iterations)
    f.SetPassBand(pass_band)
    f.NormalizeCoordinatesOn()
    f.BoundarySmoothingOff()
    f.FeatureEdgeSmoothingOff()
    f.NonManifoldSmoothingOn()
    t0 = time.perf_counter()
    f.Update()
    t = time.perf_counter() - t0
    out = vtk.vtkPolyData()
    out.DeepCopy(f.GetOutput())
    return out, t


def mmt(build, volume, out, report, extra):
    subprocess.run([f"{build}/client/mmt", "mesh", volume, "--surface", out, "--report", report,
                    "-q"] + extra, check=True)
    with open(report) as f:
        return json.load(f)


def read_vtu(path):
    """Points, triangles and per-triangle label pairs of an mmt surface .vtu."""
    r = vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(path)
    r.Update()
    g = r.GetOutput()
    points = vtk_to_numpy(g.GetPoints().GetData()).astype(float)
    tris = vtk_to_numpy(g.GetCells().GetConnectivityArray()).reshape(-1, 3)
    labels = vtk_to_numpy(g.GetCellData().GetArray("labels")).reshape(-1, 2)
    return points, tris, labels


def polydata_arrays(pd):
    points = vtk_to_numpy(pd.GetPoints().GetData()).astype(float)
    tris = vtk_to_numpy(pd.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    return points, tris


def fidelity(points, tris, radius, centre):
    a, b, d = points[tris[:, 0]], points[tris[:, 1]], points[tris[:, 2]]
    n = np.cross(b - a, d - a)
    length = np.linalg.norm(n, axis=1)
    area = 0.5 * length
    radial = (a + b + d) / 3 - centre
    radial /= np.linalg.norm(radial, axis=1)[:, None]
    angle = np.degrees(np.arccos(np.clip(np.abs((n * radial).sum(1)) / np.maximum(length, 1e-300), 0, 1)))
    order = np.argsort(angle)
    cum = np.cumsum(area[order])
    p95 = angle[order][min(len(order) - 1, np.searchsorted(cum, 0.95 * cum[-1]))]
    used = np.unique(tris)
    rms = np.sqrt(np.mean((np.linalg.norm(points[used] - centre, axis=1) - radius) ** 2))
    volume = abs(np.einsum("ij,ij->i", a - centre, np.cross(b - centre, d - centre)).sum()) / 6
    return (angle * area).sum() / area.sum(), p95, rms, volume


def mmt_spheres(path, radii):
    """Per sphere j (label j inside it, j from 1): the interface (j - 1, j)."""
    points, tris, labels = read_vtu(path)
    out = []
    for j in range(1, len(radii) + 1):
        t = tris[(labels[:, 0] == j - 1) & (labels[:, 1] == j)]
        out.append((points, t))
    return out


def vtk_spheres(pd, radii):
    """Flying edges' surface of label j (j >= 1) is the boundary of label j's region: split
    into connected pieces, sphere j is the outer piece of region j."""
    scalars = vtk_to_numpy(pd.GetCellData().GetScalars()) if pd.GetCellData().GetScalars() else None
    points, tris = polydata_arrays(pd)
    out = []
    for j in range(1, len(radii) + 1):
        t = tris if scalars is None else tris[scalars.ravel() == j]
        # Keep the triangles nearer sphere j than sphere j + 1.
        centre = points[np.unique(t)].mean(0)
        rr = np.linalg.norm(points[t].mean(1) - centre, axis=1)
        out.append((points, t[np.abs(rr - radii[j - 1]) < 0.5 * (radii[0] - radii[1])]))
    return out


def main():
    args = sys.argv[1:]
    opts = {"--size": "128", "--iterations": "20", "--threads": "1,2", "--repeat": "3"}
    for k in list(opts):
        if k in args:
            i = args.index(k)
            opts[k] = args[i + 1]
            del args[i:i + 2]
    build, volumes = args[0], args[1:]
    n, it, repeat = int(opts["--size"]), int(opts["--iterations"]), int(opts["--repeat"])
    thread_counts = [int(t) for t in opts["--threads"].split(",")]
    threads = thread_counts[0]
    print(f"VTK {vtk.vtkVersion.GetVTKVersion()} (its filter single-threaded), mmt --threads "
          f"{','.join(map(str, thread_counts))}, {it} iterations, best of {repeat}")
    with tempfile.TemporaryDirectory() as tmp:
        image, radii = spheres_image(n)
        spheres = os.path.join(tmp, "spheres.nii.gz")
        write_nifti(image, spheres)
        cases = [(f"nested spheres {n}^3", spheres, radii)] + [(os.path.basename(v), v, None) for v in volumes]
        for name, volume, radii in cases:
            img = read_image(volume)
            fe = flying_edges(img)
            raw_path = os.path.join(tmp, "raw.vtu")
            mmt(build, volume, raw_path, os.path.join(tmp, "raw.json"), ["--threads", str(threads)])
            r = vtk.vtkXMLUnstructuredGridReader()
            r.SetFileName(raw_path)
            geometry = vtk.vtkGeometryFilter()
            geometry.SetInputConnection(r.GetOutputPort())
            geometry.Update()
            mmt_raw = vtk.vtkPolyData()
            mmt_raw.DeepCopy(geometry.GetOutput())
            t_mmt = {t: float("inf") for t in thread_counts}
            t_fe, t_raw = float("inf"), float("inf")
            smoothed = os.path.join(tmp, "s.vtu")
            for _ in range(repeat):
                # Output is byte-identical for any thread count: `smoothed` serves them all.
                for t in thread_counts:
                    rep = mmt(build, volume, smoothed, os.path.join(tmp, "s.json"),
                              ["--threads", str(t), "--smooth", str(it)])
                    t_mmt[t] = min(t_mmt[t], rep["timings"]["smooth_s"])
                fe_s, t = vtk_sinc(fe, it, 0.01)
                t_fe = min(t_fe, t)
                _, t = vtk_sinc(mmt_raw, it, 0.01)
                t_raw = min(t_raw, t)
            nt_mmt, nt_fe = rep["surface"]["triangles"], fe.GetNumberOfCells()
            us = lambda t, nt: 1e6 * t / (nt * it)
            print(f"\n{name}: mmt {nt_mmt} triangles, VTK flying edges {nt_fe}")
            for t in thread_counts:
                print(f"  per triangle per iteration, mmt at {t} thread{'s' if t > 1 else ''}: "
                      f"mmt {us(t_mmt[t], nt_mmt):.4f} us ({t_mmt[t]:.3f} s)   "
                      f"VTK on its surface {us(t_fe, nt_fe):.4f} us ({t_fe:.3f} s), on mmt's "
                      f"{us(t_raw, nt_mmt):.4f} us ({t_raw:.3f} s)   ratio VTK/mmt "
                      f"{us(t_fe, nt_fe) / us(t_mmt[t], nt_mmt):.2f} (its surface), "
                      f"{us(t_raw, nt_mmt) / us(t_mmt[t], nt_mmt):.2f} (mmt's) (goal >= 1)")
            if radii is None:
                continue
            raw = mmt_spheres(raw_path, radii)
            rows = [("mmt raw", raw)]
            rows.append((f"mmt sinc {it}", mmt_spheres(smoothed, radii)))
            mmt(build, volume, smoothed, os.path.join(tmp, "s2.json"),
                ["--threads", str(threads), "--smooth", str(2 * it)])
            rows.append((f"mmt sinc {2 * it}", mmt_spheres(smoothed, radii)))
            fe_raw = vtk_spheres(fe, radii)
            rows.append(("VTK FE raw", fe_raw))
            for pb in (0.1, 0.01):
                rows.append((f"VTK FE + sinc {it}, pb {pb}", vtk_spheres(vtk_sinc(fe, it, pb)[0], radii)))
            centres = [p[np.unique(t)].mean(0) for p, t in raw]
            print("  surface                    | " + " | ".join(
                f"r {r:.1f}: mean, p95 deg, rms vox, vol %" for r in radii))
            base = {}
            for label, per in rows:
                cells = []
                for j, (p, t) in enumerate(per):
                    centre = centres[j] if label.startswith("mmt") else p[np.unique(t)].mean(0)
                    m, p95, rms, vol = fidelity(p, t, radii[j], centre)
                    key = "mmt" if label.startswith("mmt") else "vtk"
                    if "raw" in label:
                        base[(key, j)] = vol
                    # Flying edges gives every interface twice, once per region: no volume.
                    change = f"{100 * (vol / base[(key, j)] - 1):+.3f}" if key == "mmt" else "n/a"
                    cells.append(f"{m:5.2f} {p95:5.2f} {rms:.3f} {change}")
                print(f"  {label:26s} | " + " | ".join(cells))


if __name__ == "__main__":
    main()
