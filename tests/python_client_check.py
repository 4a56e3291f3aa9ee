#!/usr/bin/python3
"""The Python example client against a real mmt-server process: it meshes a NIfTI file, and
its meshes are the command line's (same triangles, same positions, same labels).

Usage: python_client_check.py MMT MMT_SERVER CLIENT_PY WORK_DIR. Exit 77 (skip) when
grpcio, grpc-tools, nibabel or vtk are missing.
"""
import os
import signal
import subprocess
import sys
import time

try:
    import grpc  # noqa: F401
    import grpc_tools  # noqa: F401
    import nibabel  # noqa: F401
    import numpy as np
    import vtk
    from vtk.util import numpy_support
except ImportError as e:
    print(f"skipping: {e}")
    sys.exit(77)


def start_server(server_binary, work):
    """An mmt-server on a port it binds itself (port 0); the port comes back in --port-file,
    written once the server listens, so no other process can take it in between."""
    port_file = os.path.join(work, "server.port")
    if os.path.exists(port_file):
        os.remove(port_file)
    server = subprocess.Popen([server_binary, "--listen", "127.0.0.1:0", "--port-file", port_file,
                               "--workers", "1", "--log-level", "warn"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    for _ in range(1200):
        if os.path.exists(port_file):
            with open(port_file) as f:
                return server, int(f.read())
        if server.poll() is not None:
            sys.exit(f"mmt-server exited with {server.returncode}: {server.stderr.read()}")
        time.sleep(0.05)
    server.kill()
    sys.exit("mmt-server did not report its port within 60 s")


def read_grid(path):
    reader = vtk.vtkXMLUnstructuredGridReader() if path.endswith(".vtu") else vtk.vtkUnstructuredGridReader()
    reader.SetFileName(path)
    reader.Update()
    return reader.GetOutput()


def main():
    mmt, server_binary, client, work = sys.argv[1:5]
    os.makedirs(work, exist_ok=True)
    volume = os.path.join(work, "mouse.nii.gz")
    subprocess.run([mmt, "phantom", "mouse", volume, "--size", "40", "-q"], check=True)
    server, port = start_server(server_binary, work)
    try:
        local = os.path.join(work, "local")
        subprocess.run([mmt, "mesh", volume, "--surface", local + ".vtu", "--volume", local + "_v.vtu",
                        "--pure-tets", "--preview", local + "_preview.png", "-q"], check=True)
        encodings = ["plain"]
        try:
            import zstandard  # noqa: F401
            encodings.append("compact")
        except ImportError:
            print("python3-zstandard missing: the compact encoding is not checked")
        for encoding in encodings:
            out = os.path.join(work, "py_" + encoding)
            # The server listens already (it wrote its port file): no retry.
            r = subprocess.run([sys.executable, client, f"127.0.0.1:{port}", volume, out, "--volume",
                                "--mesh-encoding", encoding, "--preview"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit(f"client failed: {r.stderr}")
            print(r.stdout, end="")
            with open(out + "_preview.png", "rb") as f, open(local + "_preview.png", "rb") as g:
                assert f.read() == g.read(), f"{encoding}: the server's preview is not the CLI's"
            a, b = read_grid(out + "_surface.vtk"), read_grid(local + ".vtu")
            pa = numpy_support.vtk_to_numpy(a.GetPoints().GetData())
            pb = numpy_support.vtk_to_numpy(b.GetPoints().GetData())
            assert pa.shape == pb.shape, (pa.shape, pb.shape)
            assert np.array_equal(pa, pb), f"{encoding}: surface positions differ from the command line's"
            la = numpy_support.vtk_to_numpy(a.GetCellData().GetArray("labels"))
            lb = numpy_support.vtk_to_numpy(b.GetCellData().GetArray("labels"))
            assert np.array_equal(la, lb), f"{encoding}: triangle labels differ"
            ta = numpy_support.vtk_to_numpy(a.GetCells().GetConnectivityArray())
            tb = numpy_support.vtk_to_numpy(b.GetCells().GetConnectivityArray())
            assert np.array_equal(ta, tb), f"{encoding}: triangles differ"
            va, vb = read_grid(out + "_volume.vtk"), read_grid(local + "_v.vtu")
            assert va.GetNumberOfCells() == vb.GetNumberOfCells(), (va.GetNumberOfCells(), vb.GetNumberOfCells())
            qa = numpy_support.vtk_to_numpy(va.GetPoints().GetData())
            qb = numpy_support.vtk_to_numpy(vb.GetPoints().GetData())
            assert np.array_equal(qa, qb), f"{encoding}: volume positions differ"
            ca = numpy_support.vtk_to_numpy(va.GetCells().GetConnectivityArray())
            cb = numpy_support.vtk_to_numpy(vb.GetCells().GetConnectivityArray())
            assert np.array_equal(ca, cb), f"{encoding}: tetrahedra differ"
            ra = numpy_support.vtk_to_numpy(va.GetCellData().GetArray("region"))
            rb = numpy_support.vtk_to_numpy(vb.GetCellData().GetArray("region"))
            assert np.array_equal(ra.ravel(), rb.ravel()), f"{encoding}: cell regions differ"
            print(f"python client ({encoding}): {a.GetNumberOfCells()} triangles and {va.GetNumberOfCells()} "
                  "tetrahedra, as the command line makes them")
        # The FE mesh of a simplified level, made by the server: the command line's --fe-volume.
        subprocess.run([mmt, "mesh", volume, "--smooth", "3", "--simplify", "0.3", "--fe-volume",
                        local + "_fe.vtu", "-q"], check=True)
        for encoding in encodings:
            out = os.path.join(work, "py_fe_" + encoding)
            r = subprocess.run([sys.executable, client, f"127.0.0.1:{port}", volume, out, "--smooth", "3",
                                "--simplify", "0.3", "--fe", "--mesh-encoding", encoding],
                               capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit(f"client failed: {r.stderr}")
            assert "fe level 2:" in r.stdout, r.stdout
            fa, fb = read_grid(out + "_fe.vtk"), read_grid(local + "_fe.vtu")
            assert fa.GetNumberOfCells() == fb.GetNumberOfCells() > 0, (fa.GetNumberOfCells(), fb.GetNumberOfCells())
            for what, x, y in [("positions", fa.GetPoints().GetData(), fb.GetPoints().GetData()),
                               ("tetrahedra", fa.GetCells().GetConnectivityArray(), fb.GetCells().GetConnectivityArray()),
                               ("regions", fa.GetCellData().GetArray("region"), fb.GetCellData().GetArray("region"))]:
                assert np.array_equal(numpy_support.vtk_to_numpy(x).ravel(), numpy_support.vtk_to_numpy(y).ravel()), \
                    f"{encoding}: FE {what} differ from the command line's"
            print(f"python client ({encoding}): FE mesh of {fa.GetNumberOfCells()} tetrahedra, as the command "
                  "line makes it")
        # A level asked for by triangle count: the command line's --simplify Nt surface.
        r = subprocess.run([sys.executable, client, f"127.0.0.1:{port}", volume, os.path.join(work, "py_t"),
                            "--target-triangles", "5000"], capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"client failed: {r.stderr}")
        assert "smallest angle" in r.stdout, r.stdout
        subprocess.run([mmt, "mesh", volume, "--surface", local + "_t.vtu", "--simplify", "5000t",
                        "-q"], check=True)
        a, b = read_grid(os.path.join(work, "py_t") + "_surface.vtk"), read_grid(local + "_t.vtu")
        assert a.GetNumberOfCells() <= 5000, a.GetNumberOfCells()
        pa = numpy_support.vtk_to_numpy(a.GetPoints().GetData())
        pb = numpy_support.vtk_to_numpy(b.GetPoints().GetData())
        assert np.array_equal(pa, pb), "simplified surface differs from the command line's"
        print(f"python client: {a.GetNumberOfCells()} triangles for a target of 5000, as the command "
              "line makes them")
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            code = server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            sys.exit("mmt-server did not stop on SIGTERM")
    if code != 0:
        sys.exit(f"mmt-server exited with {code} on SIGTERM: {server.stderr.read()}")


if __name__ == "__main__":
    main()
