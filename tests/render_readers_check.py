#!/usr/bin/python3
"""Pictures written by `mmt render` and `mmt mesh --preview`, read back independently: SVG by
CairoSVG, PDF by poppler (pdftoppm, pdfinfo), PNG by the decoder below; sizes and colours match.

Usage: render_readers_check.py MMT_BINARY WORK_DIR
Exits 77 (skipped) when CairoSVG or poppler-utils is not installed.
"""
import os
import re
import shutil
import struct
import subprocess
import sys
import zlib

try:
    import cairosvg
except ImportError as e:  # the CTest registration maps 77 to "skipped"
    print(f"skipped: {e}")
    sys.exit(77)
if shutil.which("pdftoppm") is None or shutil.which("pdfinfo") is None:
    print("skipped: pdftoppm/pdfinfo (poppler-utils) not installed")
    sys.exit(77)

W, H = 640, 400


def run(*args):
    return subprocess.run(list(args), check=True, stdout=subprocess.PIPE, text=True).stdout


def decode_png(data):
    """(width, height, rows of (r, g, b) tuples) of an 8-bit RGB or RGBA PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, width = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, height, depth, color = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and color in (2, 6), f"PNG depth {depth} colour type {color}"
            channels = 3 if color == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw, stride = zlib.decompress(idat), width * channels
    rows, previous = [], bytearray(stride)
    for y in range(height):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b = previous[i]
            c = previous[i - channels] if i >= channels else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append([tuple(line[x * channels:x * channels + 3]) for x in range(width)])
        previous = line
    return width, height, rows


def close(p, q, tolerance=12):
    return all(abs(a - b) <= tolerance for a, b in zip(p, q))


def main():
    mmt, work = sys.argv[1], sys.argv[2]
    os.makedirs(work, exist_ok=True)
    image = os.path.join(work, "spheres.nii.gz")
    run(mmt, "phantom", "spheres", image, "--size", "32", "--labels", "3", "-q")
    surface, volume = os.path.join(work, "s.vtu"), os.path.join(work, "v.vtu")
    previews = []
    for threads in ("1", "2"):
        previews.append(os.path.join(work, f"preview_{threads}.png"))
        run(mmt, "mesh", image, "--surface", surface, "--volume", volume, "--threads", threads,
            "--preview", previews[-1], "--preview-cut", "y", "-q")
    with open(previews[0], "rb") as a, open(previews[1], "rb") as b:
        first = a.read()
        assert first == b.read(), "the preview depends on the thread count"
    w, h, _ = decode_png(first)
    assert (w, h) == (1200, 800), (w, h)

    out = {ext: os.path.join(work, f"render.{ext}") for ext in ("png", "svg", "pdf")}
    for ext, path in out.items():
        run(mmt, "render", surface, path, "--volume-image", image, "--size", f"{W}x{H}", "-q")
    again = os.path.join(work, "again.svg")
    run(mmt, "render", surface, again, "--volume-image", image, "--size", f"{W}x{H}", "-q")
    with open(out["svg"], "rb") as a, open(again, "rb") as b:
        assert a.read() == b.read(), "SVG differs between runs"
    with open(out["png"], "rb") as f:
        reference = decode_png(f.read())
    assert reference[:2] == (W, H), reference[:2]

    svg_png = os.path.join(work, "svg.png")
    cairosvg.svg2png(url=out["svg"], write_to=svg_png)
    prefix = os.path.join(work, "pdf")
    subprocess.run(["pdftoppm", "-png", "-r", "72", "-singlefile", out["pdf"], prefix], check=True)
    info = run("pdfinfo", out["pdf"])
    assert re.search(rf"Page size:\s+{W} x {H} pts", info), info
    # The 3-D view's centre (the sphere; the view is 254 x 354 at (10, 36) in this layout) and
    # corners (background), as the PNG has them.
    points = [(10 + 127, 36 + 177), (2, 2), (W - 3, H - 3)]
    for name, path in (("svg", svg_png), ("pdf", prefix + ".png")):
        with open(path, "rb") as f:
            w, h, rows = decode_png(f.read())
        assert (w, h) == (W, H), f"{name}: {w}x{h}, expected {W}x{H}"
        for x, y in points:
            assert close(rows[y][x], reference[2][y][x]), (name, x, y, rows[y][x], reference[2][y][x])
    centre = reference[2][points[0][1]][points[0][0]]
    assert not close(centre, (255, 255, 255), 20), f"no sphere at the view's centre: {centre}"

    run(mmt, "render", volume, os.path.join(work, "volume.pdf"), "--volume-image", image, "-q")
    bad = subprocess.run([mmt, "render", surface, os.path.join(work, "x.jpg")], capture_output=True)
    assert bad.returncode == 1 and b"png, .svg or .pdf" in bad.stderr, bad.stderr
    print("render readers: SVG (CairoSVG), PDF (poppler) and PNG agree")


if __name__ == "__main__":
    main()
