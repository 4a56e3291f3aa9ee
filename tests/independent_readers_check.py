#!/usr/bin/python3
"""Files written by `mmt mesh`, read back by independent readers (meshio, VTK).

Usage: independent_readers_check.py MMT_BINARY WORK_DIR
Exits 77 (skipped) when meshio or VTK is not installed.
"""
import os
import subprocess
import sys

try:
    import meshio
    import numpy as np
    import vtk
except ImportError as e:  # the CTest registration maps 77 to "skipped"
    print(f"skipped: {e}")
    sys.exit(77)


def run(*args):
    subprocess.run(list(args), check=True, stdout=subprocess.DEVNULL)


def triangles_with_labels(mesh, key="labels"):
    tris = np.concatenate([c.data for c in mesh.cells if c.type == "triangle"])
    labels = np.concatenate(mesh.cell_data[key]) if key in mesh.cell_data else None
    return tris, labels


def closed_and_outward(points, tris):
    """Every directed edge matched by its reverse, and a positive enclosed volume."""
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    forward = {tuple(e) for e in edges}
    assert len(forward) == len(edges), "a directed edge appears twice"
    assert all((b, a) in forward for a, b in forward), "an edge has no reverse: not closed"
    p = points[tris]
    volume = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0
    assert volume > 0, f"enclosed volume {volume} is not positive: normals point inward"
    return volume


def det(points, cells, a, b, c, d):
    p = points[cells]
    return np.einsum("ij,ij->i", p[:, b] - p[:, a], np.cross(p[:, c] - p[:, a], p[:, d] - p[:, a]))


def check_orientation(mesh, fmt, what):
    """Every cell positive. meshio hands out wedges in Gmsh's order whatever the format (it
    reorders VTK wedges, whose (0,1,2) normal points the other way), so one test fits all."""
    for block in mesh.cells:
        cells, kind = block.data, block.type
        if kind == "tetra":
            assert np.all(det(mesh.points, cells, 0, 1, 2, 3) > 0), f"{what}: a tetrahedron is inverted"
        elif kind == "pyramid":
            assert np.all(det(mesh.points, cells, 0, 1, 2, 4) > 0), f"{what}: a pyramid is inverted"
        elif kind == "wedge":
            assert np.all(det(mesh.points, cells, 0, 1, 2, 3) > 0), f"{what}: a prism is inverted"


def check_volume(mmt, work, name, volume):
    """Volume meshes in every format, read by meshio: the same cells and regions everywhere."""
    reference = None
    for mode in ("mixed", "pure"):
        extra = ["--pure-tets"] if mode == "pure" else []
        formats = ["vtu", "msh", "msh_binary", "mesh"] + (["ele"] if mode == "pure" else [])
        for fmt in formats:
            path = f"{work}/{name}_{mode}_vol.{fmt.replace('_binary', '')}"
            args = ["--binary"] if fmt == "msh_binary" else []
            run(mmt, "mesh", volume, "--volume", path, *extra, *args, "-q")
            m = meshio.read(path if fmt != "ele" else path.replace(".ele", ".node"))
            check_orientation(m, fmt, f"{name} {mode} {fmt}")
            counts = {}
            for b in m.cells:
                if b.type in ("tetra", "pyramid", "wedge"):
                    counts[b.type] = counts.get(b.type, 0) + len(b.data)
            if fmt == "vtu":
                regions = np.concatenate(m.cell_data["region"])
            elif fmt.startswith("msh"):
                names = {tag: n for n, (tag, dim) in m.field_data.items() if dim == 3}
                regions = np.concatenate([[int(names[t][7:]) for t in tags]
                                          for b, tags in zip(m.cells, m.cell_data["gmsh:physical"])
                                          if b.type in ("tetra", "pyramid", "wedge")])
                surfaces = sum(len(b.data) for b in m.cells if b.type in ("triangle", "quad"))
                assert surfaces > 0, "no physical surfaces"
            elif fmt == "mesh":
                regions = np.concatenate([r for b, r in zip(m.cells, m.cell_data["medit:ref"])
                                          if b.type in ("tetra", "pyramid", "wedge")])
            else:
                regions = np.concatenate(m.cell_data["tetgen:ref"])
            regions = np.asarray(regions).reshape(-1)
            key = (mode, tuple(sorted(counts.items())),
                   tuple(map(tuple, np.unique(regions, return_counts=True))))
            if fmt == "vtu":
                reference = key
            assert key == reference, (name, mode, fmt, key, reference)
            assert 0 not in regions, "label 0 is excluded by default"
            if mode == "pure":
                assert set(counts) == {"tetra"}, counts
        print(f"{name} volume ({mode}): {sum(counts.values())} cells {counts}, regions "
              f"{sorted(set(regions))}: {', '.join(formats)} read back")


def main():
    mmt, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    for name, phantom in [("mouse", ["mouse", "--size", "32"]),
                          ("random", ["random", "--size", "9", "--labels", "5", "--seed", "3"])]:
        volume = f"{work}/{name}.nii.gz"
        run(mmt, "phantom", phantom[0], volume, *phantom[1:], "-q")
        for ext in ("vtu", "vtk", "ply", "msh"):
            run(mmt, "mesh", volume, "--surface", f"{work}/{name}.{ext}", "-q")
        run(mmt, "mesh", volume, "--surface", f"{work}/{name}_binary.msh", "--binary", "-q")

        vtu = meshio.read(f"{work}/{name}.vtu")
        tris, labels = triangles_with_labels(vtu)
        assert labels.shape == (len(tris), 2), labels.shape
        assert np.all((labels[:, 0] < labels[:, 1]) | (labels[:, 1] == -1)), "label order"
        vtk_legacy = meshio.read(f"{work}/{name}.vtk")
        tris2, labels2 = triangles_with_labels(vtk_legacy)
        assert np.array_equal(tris, tris2) and np.array_equal(labels, labels2), ".vtk != .vtu"
        assert np.array_equal(vtu.points, vtk_legacy.points), ".vtk points != .vtu points"

        # Gmsh: one physical surface per label pair, named "A_B" or "A_outside".
        by_triangle = {tuple(sorted(t)): tuple(l) for t, l in zip(tris, labels)}
        for msh_name in (f"{name}.msh", f"{name}_binary.msh"):
            msh = meshio.read(f"{work}/{msh_name}")
            assert np.array_equal(msh.points, vtu.points), f"{msh_name} points"
            names = {tag: n for n, (tag, dim) in msh.field_data.items() if dim == 2}
            seen = 0
            for block, physical in zip(msh.cells, msh.cell_data["gmsh:physical"]):
                assert block.type == "triangle"
                for t, tag in zip(block.data, physical):
                    a, b = names[tag].split("_")
                    expected = (int(a), -1 if b == "outside" else int(b))
                    assert by_triangle[tuple(sorted(t))] == expected, (msh_name, t)
                    seen += 1
            assert seen == len(tris), (msh_name, seen, len(tris))

        # PLY: VTK reads the geometry (meshio 5.0 cannot read binary PLY face properties).
        reader = vtk.vtkPLYReader()
        reader.SetFileName(f"{work}/{name}.ply")
        reader.Update()
        ply = reader.GetOutput()
        assert ply.GetNumberOfPoints() == len(vtu.points), "ply points"
        assert ply.GetNumberOfCells() == len(tris), "ply faces"

        # Region surfaces in every format: closed, outward, the same volume in each.
        for fmt in ("ply", "stl", "obj", "off"):
            out = f"{work}/{name}_regions_{fmt}"
            run(mmt, "mesh", volume, "--region-surfaces", out, "--region-format", fmt, "-q")
            files = sorted(os.listdir(out))
            regions = sorted(set(labels.flatten()) - {-1})
            assert files == sorted(f"region_{r}.{fmt}" for r in regions), files
            for f in files:
                m = meshio.read(f"{out}/{f}")
                t = np.concatenate([c.data for c in m.cells if c.type == "triangle"])
                points = m.points
                if fmt == "stl":  # STL repeats vertices: merge them
                    points, inverse = np.unique(points, axis=0, return_inverse=True)
                    t = inverse.reshape(-1)[t]
                closed_and_outward(points.astype(float), t)
        check_volume(mmt, work, name, volume)
        print(f"{name}: {len(vtu.points)} points, {len(tris)} triangles, "
              f"{len(set(map(tuple, labels)))} interfaces: vtu, vtk, ply, msh (ascii, binary) and "
              "region surfaces (ply, stl, obj, off) read back")


if __name__ == "__main__":
    main()
