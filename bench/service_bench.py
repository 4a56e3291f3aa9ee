#!/usr/bin/python3
"""The meshing service on loopback, against in-process runs in the same run.

Usage: service_bench.py BUILD_DIR [--repeat N] [--only SECTION,...]
  wire:       bytes the client receives for the 256x192x256 mouse, surface and lattice volume
              (--exclude none, and the default), and for /work/shared/data/mcxlab_colin27.nii.gz
              when present: the compact mesh encoding against the plain one (today's), per
              voxel and per element (triangles + cells + boundary faces), files compared;
  latency:    `mmt mesh` of the 256x192x256 mouse with --server (mmt-server --workers 1
              --job-threads 2) against the same command in-process (--threads 2); best of N;
              the whole command (read, mesh, statistics, write), and the meshing alone
              (remote_s: upload, server, download; against extract_s); and the CPU time (user +
              system) of the whole command, client + server against in-process, which a loaded
              machine disturbs less than wall time; surface, then surface and volume;
  memory:     the server's peak RSS (VmHWM) over a streamed surface-only job on a 512^3 uint8
              volume (nested spheres), against the volume's size, and its RSS when idle; then
              per voxel of the 256 mouse, a fresh server for each job kind: streamed surface,
              streamed surface and volume, refined (surface and volume, --smooth 5);
  throughput: 8 jobs (the mouse at 128x96x128) from 1 client one after the other, then from 4
              clients at once (bench/service_load: uploads, reads and drops, so that the
              clients cost little CPU), on mmt-server's defaults (--workers = cores, one meshing
              thread per job); jobs per second, ratio;
  scale-out:  the 256 mouse's surface and volume from one server against three (each
              --workers 1 --job-threads 1; on one machine they share its cores), remote_s
              (upload, meshing, download, joining) best of N, the files compared; then with
              5 smoothing iterations, the largest server peak RSS (one server holds the whole
              mesh; scale-out servers stream their pieces and the client smooths).
"""
import json
import os
import resource
import subprocess
import sys
import tempfile
import time


class Server:
    def __init__(self, build, *flags):
        # The server binds a free port itself and writes it to --port-file once it listens.
        self.port_dir = tempfile.TemporaryDirectory()
        port_file = os.path.join(self.port_dir.name, "port")
        self.process = subprocess.Popen([f"{build}/server/mmt-server", "--listen", "127.0.0.1:0",
                                         "--port-file", port_file, "--log-level", "warn", *flags],
                                        stdout=subprocess.DEVNULL)
        for _ in range(1200):  # slow to start on a loaded machine
            if os.path.exists(port_file):
                break
            if self.process.poll() is not None:
                sys.exit(f"mmt-server exited with {self.process.returncode}")
            time.sleep(0.05)
        with open(port_file) as f:
            self.port = int(f.read())

    def address(self):
        return f"127.0.0.1:{self.port}"

    def rss(self, field):
        with open(f"/proc/{self.process.pid}/status") as f:
            for line in f:
                if line.startswith(field):
                    return int(line.split()[1]) * 1024
        return 0

    def cpu_s(self):
        """The server's CPU time so far (user + system), seconds."""
        with open(f"/proc/{self.process.pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def stop(self):
        self.process.terminate()
        self.process.wait(timeout=60)


def mmt_quiet(build, *args):
    subprocess.run([f"{build}/client/mmt", *args], check=True, stdout=subprocess.DEVNULL)


def mmt(build, *args):
    t0 = time.perf_counter()
    subprocess.run([f"{build}/client/mmt", *args], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def mmt_cpu(build, *args):
    """Wall time and the command's CPU time (user + system), seconds."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = mmt(build, *args)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return t, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def report(path):
    with open(path) as f:
        return json.load(f)


def elements(rep):
    """Triangles, cells and boundary faces of a report."""
    n = rep["surface"]["triangles"] if rep.get("surface") else 0
    v = rep.get("volume") or {}
    if v:
        n += v["elements"] + v["boundary_faces"]["triangles"] + v["boundary_faces"]["quads"]
    return n


def same_files(*paths):
    first = open(paths[0], "rb").read()
    return all(open(p, "rb").read() == first for p in paths[1:])


def wire(build, tmp, name, volume, flags):
    """Received bytes, plain against compact, for one volume; the files compared with local."""
    server = Server(build, "--workers", "1", "--job-threads", "2")
    got = {}
    for encoding in ("plain", "compact", "local"):
        rep = os.path.join(tmp, f"w_{encoding}.json")
        args = ["mesh", volume, "--surface", os.path.join(tmp, f"w_{encoding}.vtu"), "--volume",
                os.path.join(tmp, f"w_{encoding}_v.vtu"), "--report", rep, *flags, "-q"]
        if encoding != "local":
            args += ["--server", server.address(), "--mesh-encoding", encoding]
        mmt_quiet(build, *args)
        got[encoding] = report(rep)
    server.stop()
    same = all(same_files(*(os.path.join(tmp, f"w_{e}{x}") for e in ("local", "plain", "compact")))
               for x in (".vtu", "_v.vtu"))
    for x in (".vtu", "_v.vtu"):
        for e in ("local", "plain", "compact"):
            os.remove(os.path.join(tmp, f"w_{e}{x}"))
    plain, compact = (got[e]["wire"]["received_bytes"] for e in ("plain", "compact"))
    n = elements(got["compact"])
    dims = got["local"]["input"]["dims"]
    voxels = dims[0] * dims[1] * dims[2]
    name = name.replace("DIMS", "x".join(str(d) for d in dims))
    print(f"  {name}: plain {plain / 1e6:.1f} MB ({plain / voxels:.1f} B/voxel, {plain / n:.1f} B/element), "
          f"compact {compact / 1e6:.1f} MB ({compact / voxels:.2f} B/voxel, {compact / n:.2f} B/element): "
          f"ratio {compact / plain:.3f} (1/{plain / compact:.1f}); {n} elements; files identical: {same}")


def peak_per_voxel(build, tmp, volume, voxels, flags):
    server = Server(build, "--workers", "1", "--job-threads", "2")
    idle = server.rss("VmRSS")
    mmt_quiet(build, "mesh", volume, "--surface", os.path.join(tmp, "p.vtu"), *flags, "--server",
              server.address(), "-q")
    peak = server.rss("VmHWM")
    server.stop()
    return peak, idle


def main():
    build = sys.argv[1]
    repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 5
    only = sys.argv[sys.argv.index("--only") + 1].split(",") if "--only" in sys.argv else None

    def run(section):
        return only is None or section in only
    tmp_dir = tempfile.TemporaryDirectory(prefix="mmt_service_bench_")  # removed at exit (~1 GB)
    tmp = tmp_dir.name
    mouse256, mouse128, spheres = (os.path.join(tmp, n) for n in ("m256.nii.gz", "m128.nii.gz", "s512.nii.gz"))
    mmt(build, "phantom", "mouse", mouse256, "--size", "256", "-q")
    mmt(build, "phantom", "mouse", mouse128, "--size", "128", "-q")
    mmt(build, "phantom", "spheres", spheres, "--size", "512", "-q")
    out = os.path.join(tmp, "s.vtu")
    rep = os.path.join(tmp, "r.json")
    mouse_voxels = 256 * 192 * 256

    if run("wire"):
        print("== wire: bytes received, compact mesh encoding against plain (today's)")
        wire(build, tmp, "mouse 256, surface + lattice volume, --exclude none", mouse256, ["--exclude", "none"])
        wire(build, tmp, "mouse 256, surface + lattice volume", mouse256, [])
        colin = "/work/shared/data/mcxlab_colin27.nii.gz"
        if os.path.exists(colin):
            wire(build, tmp, "colin27 DIMS, surface + lattice volume, --exclude none", colin, ["--exclude", "none"])

    for title, flags in (("surface", []), ("surface and volume", ["--volume", os.path.join(tmp, "v.vtu")])):
        if not run("latency"):
            break
        print(f"== latency: mouse 256x192x256, {title}")
        server = Server(build, "--workers", "1", "--job-threads", "2")
        local, remote, local_cpu, remote_cpu = [], [], [], []
        for _ in range(repeat):
            t, cpu = mmt_cpu(build, "mesh", mouse256, "--surface", out, *flags, "--report", rep, "--threads", "2",
                             "-q")
            local.append((t, report(rep)["timings"]["extract_s"]))
            local_cpu.append(cpu)
            server_before = server.cpu_s()
            t, cpu = mmt_cpu(build, "mesh", mouse256, "--surface", out, *flags, "--report", rep, "--server",
                             server.address(), "-q")
            remote.append((t, report(rep)["timings"]["remote_s"]))
            remote_cpu.append((cpu + server.cpu_s() - server_before, cpu))
        server.stop()
        (lt, le), (rt, re) = min(local), min(remote)
        print(f"  whole command: in-process {lt:.3f} s, remote {rt:.3f} s: ratio {rt / lt:.2f}")
        print(f"  meshing alone: in-process {min(x[1] for x in local):.3f} s (extract_s), "
              f"remote {min(x[1] for x in remote):.3f} s (remote_s): ratio "
              f"{min(x[1] for x in remote) / min(x[1] for x in local):.2f}")
        lc, (rc, rcc) = min(local_cpu), min(remote_cpu)
        print(f"  CPU time (user + system), whole command: in-process {lc:.2f} s, remote {rc:.2f} s "
              f"(client {rcc:.2f} s + server {rc - rcc:.2f} s): ratio {rc / lc:.2f}")

    if run("memory"):
        print("== memory per voxel: mouse 256x192x256 (12.6 M voxels), server peak RSS (VmHWM), a fresh "
              "server per job")
        for title, flags in (("streamed surface", []),
                             ("streamed surface + volume", ["--volume", os.path.join(tmp, "p_v.vtu")]),
                             ("refined: surface + volume, --smooth 5",
                              ["--volume", os.path.join(tmp, "p_v.vtu"), "--smooth", "5"])):
            peak, idle = peak_per_voxel(build, tmp, mouse256, mouse_voxels, flags)
            print(f"  {title}: peak {peak / 2**20:.0f} MiB = {peak / mouse_voxels:.0f} B/voxel "
                  f"(idle {idle / 2**20:.0f} MiB; the job added {(peak - idle) / mouse_voxels:.0f} B/voxel)")
    if only is not None and not any(run(x) for x in ("spheres", "throughput", "scale-out")):
        return

    print("== memory: spheres 512^3 uint8 (134 MB), streamed surface-only job")
    server = Server(build, "--workers", "1", "--job-threads", "2")
    idle = server.rss("VmRSS")
    mmt(build, "mesh", spheres, "--surface", os.path.join(tmp, "s512.ply"), "--server", server.address(), "-q")
    peak = server.rss("VmHWM")
    size = 512 ** 3
    print(f"  server peak RSS {peak / 2**20:.1f} MiB = {peak / size:.2f} of the volume "
          f"({size / 2**20:.0f} MiB); idle {idle / 2**20:.1f} MiB, so the job added "
          f"{(peak - idle) / 2**20:.1f} MiB = {(peak - idle) / size:.2f}")
    server.stop()

    server = Server(build)
    for title, flags in (("surface and volume (transfer-bound: ~0.1 GB of mesh per job)", ["--volume"]),
                         ("surface, 10 Taubin iterations (compute-bound)", ["--smooth", "10"])):
        print(f"== throughput: 8 jobs, mouse 128x96x128, {title}")
        runs = {}
        for clients in (1, 4):
            r = subprocess.run([f"{build}/bench/service_load", server.address(), mouse128, "--clients",
                                str(clients), "--jobs", "8", *flags], check=True,
                               capture_output=True, text=True)
            runs[clients] = json.loads(r.stdout)
        print(f"  1 client: {runs[1]['jobs_per_s']:.2f} jobs/s; 4 clients: {runs[4]['jobs_per_s']:.2f} "
              f"jobs/s; ratio {runs[4]['jobs_per_s'] / runs[1]['jobs_per_s']:.2f} (on {os.cpu_count()} "
              "cores, mmt-server defaults: a worker per core, one meshing thread per job)")
    server.stop()

    print("== scale-out: mouse 256x192x256, surface and volume, 1 server against 3 (loopback)")
    servers = [Server(build, "--workers", "1", "--job-threads", "1") for _ in range(3)]
    times = {}
    for name, targets in (("one", servers[0].address()), ("three", ",".join(s.address() for s in servers))):
        best = None
        for _ in range(min(repeat, 3)):
            mmt(build, "mesh", mouse256, "--surface", os.path.join(tmp, f"{name}.vtu"), "--volume",
                os.path.join(tmp, f"{name}_v.vtu"), "--report", rep, "--server", targets, "-q")
            t = report(rep)["timings"]["remote_s"]
            best = t if best is None else min(best, t)
        times[name] = best
    same = all(open(os.path.join(tmp, f"one{e}"), "rb").read() == open(os.path.join(tmp, f"three{e}"), "rb").read()
               for e in (".vtu", "_v.vtu"))
    print(f"  remote_s: one server {times['one']:.3f} s, three {times['three']:.3f} s: ratio "
          f"{times['three'] / times['one']:.2f} on {os.cpu_count()} cores; files identical: {same}")
    for s in servers:
        s.stop()
    peaks = {}
    for name, count in (("one", 1), ("three", 3)):
        servers = [Server(build, "--workers", "1", "--job-threads", "1") for _ in range(count)]
        mmt(build, "mesh", mouse256, "--surface", os.path.join(tmp, f"{name}_smooth.vtu"), "--volume",
            os.path.join(tmp, f"{name}_smooth_v.vtu"), "--smooth", "5", "--server",
            ",".join(s.address() for s in servers), "-q")
        peaks[name] = max(s.rss("VmHWM") for s in servers)
        for s in servers:
            s.stop()
    print(f"  with --smooth 5: largest server peak RSS {peaks['one'] / 2**20:.0f} MiB (one server), "
          f"{peaks['three'] / 2**20:.0f} MiB (three): ratio {peaks['three'] / peaks['one']:.2f}")


if __name__ == "__main__":
    main()
