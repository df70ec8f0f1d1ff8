#!/usr/bin/env python3
"""Seed corpus of the reader fuzz tests (crates/openptv/tests/fuzz_readers.rs): real files
of data/test_cavity and liboptv's test data (/work/shared/datasets/liboptv_fodder), trimmed
so a mutated copy parses in microseconds.

- text files are copied as they are, except tables (`_targets`, `rt_is`, `ptv_is`,
  `added`, calibration bodies), cut to their first rows (a count header is rewritten to
  match);
- images: two strips (12 rows) of test_cavity's camera TIFF cam1.10000 (LZW, as the
  camera wrote them: the fast LZW path's input), the same rows decoded (by the LZW decoder
  below) and cut to 64 x 12 px, written as an uncompressed TIFF, a PNG (zlib) and a
  headerless .raw; plus the small image fixtures of crates/openptv/tests/fixtures/images
  (made by tools/gen_tiff_fixtures.py with Pillow: deflate, packbits, 16 bit, RGB).

Standard library only. usage: python3 tools/gen_fuzz_corpus.py [FODDER_DIR]
writes crates/openptv/tests/fuzz_corpus/<reader>/*
"""
import struct
import sys
import zlib
from pathlib import Path

root = Path(__file__).resolve().parent.parent
fodder = Path(sys.argv[1] if len(sys.argv) > 1 else "/work/shared/datasets/liboptv_fodder")
cavity = root / "data/test_cavity"
out = root / "crates/openptv/tests/fuzz_corpus"
# Regenerated seeds are replaced; the inputs that broke a reader (`crash__*`) and the
# hand-made ones (`crafted__*`) stay.
for f in out.glob("*/*"):
    if f.name.split("__")[0] in ("cavity", "fodder", "fixture"):
        f.unlink()
MAX_ROWS = 12


def put(reader, name, data):
    d = out / reader
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())


def seed_name(p):
    for base in (cavity, fodder):
        try:
            rel = p.relative_to(base)
            tag = "cavity" if base == cavity else "fodder"
            return tag + "__" + "__".join(rel.parts)
        except ValueError:
            pass
    return p.name


def copy(reader, p):
    put(reader, seed_name(p), p.read_bytes())


def table(reader, p, header=True):
    """First MAX_ROWS rows; a leading count line rewritten to the rows kept."""
    lines = p.read_text().splitlines(keepends=True)
    if header and lines and lines[0].strip().lstrip("-").isdigit():
        rows = lines[1 : 1 + MAX_ROWS]
        n = int(lines[0])
        count = str(len(rows)) if n >= 0 else lines[0].strip()
        text = count + "\n" + "".join(rows)
    else:
        text = "".join(lines[:MAX_ROWS])
    put(reader, seed_name(p), text)


def files(pattern, limit=None):
    """test_cavity's matches, then up to `limit` of liboptv's."""
    theirs = sorted(fodder.glob(pattern))
    return sorted(cavity.glob(pattern)) + (theirs[:limit] if limit else theirs)


PAR = {
    "ptv_par": "ptv.par",
    "sequence_par": "sequence.par",
    "criteria_par": "criteria.par",
    "track_par": "track.par",
    "targ_rec_par": "targ_rec*.par",
    "orient_par": "orient.par",
    "cal_ori_par": "cal_ori.par",
    "man_ori_par": "man_ori.par",
    "man_ori_dat": "man_ori.dat",
    "dumbbell_par": "dumbbell.par",
    "sortgrid_par": "sortgrid.par",
    "shaking_par": "shaking.par",
    "examine_par": "examine.par",
    "multi_planes_par": "multi_planes.par",
    "unsharp_mask_par": "unsharp_mask.par",
    "pft_version_par": "pft_version*",
}
for reader, pat in PAR.items():
    seen = set()
    for p in files("**/" + pat):
        data = p.read_bytes()
        if data in seen:  # identical copies add nothing
            continue
        seen.add(data)
        copy(reader, p)
for p in files("**/detect_plate.par"):
    copy("targ_rec_par", p)
for p in files("**/*.yaml"):
    copy("yaml", p)
for p in files("**/*.ori", 12):
    copy("ori", p)
for p in files("**/*.addpar", 12) + files("**/addpar.raw"):
    copy("addpar", p)
for p in files("**/cal/*.txt") + files("**/calblock.txt"):
    table("calblock", p, header=False)
for p in files("**/*_targets", 8):
    table("targets", p)
for p in files("**/rt_is.*", 6):
    table("rt_is", p)
for p in files("**/ptv_is.*", 4):
    table("ptv_is", p)
for p in files("**/added.*", 4):
    table("added", p)


# --- images -------------------------------------------------------------------------
def lzw_decode(src, expected):
    """TIFF (MSB-first) LZW."""
    out = bytearray()
    table = [bytes([i]) for i in range(256)] + [b"", b""]
    bits, nbits, pos, width, prev = 0, 0, 0, 9, None
    while len(out) < expected:
        while nbits < width:
            bits = (bits << 8) | (src[pos] if pos < len(src) else 0)
            pos += 1
            nbits += 8
        code = (bits >> (nbits - width)) & ((1 << width) - 1)
        nbits -= width
        if code == 256:
            table = table[:258]
            width, prev = 9, None
            continue
        if code == 257:
            break
        if prev is None:
            s = table[code]
        else:
            s = table[code] if code < len(table) else prev + prev[:1]
            table.append(prev + s[:1])
        out += s
        prev = s
        if len(table) + 1 >= (1 << width) and width < 12:
            width += 1
    return bytes(out[:expected])


def ifd_entries(b):
    off = struct.unpack_from("<I", b, 4)[0]
    n = struct.unpack_from("<H", b, off)[0]
    e = {}
    for i in range(n):
        tag, typ, cnt, val = struct.unpack_from("<HHII", b, off + 2 + 12 * i)
        e[tag] = (typ, cnt, val)
    return e


def tiff(width, height, strips, rows_per_strip, compression):
    """Little-endian grey 8-bit TIFF, the strips after the IFD."""
    tags = [
        (256, 3, 1, width),
        (257, 3, 1, height),
        (258, 3, 1, 8),
        (259, 3, 1, compression),
        (262, 3, 1, 1),
        (273, 4, len(strips), 0),
        (277, 3, 1, 1),
        (278, 3, 1, rows_per_strip),
        (279, 4, len(strips), 0),
        (284, 3, 1, 1),
    ]
    ifd_size = 2 + 12 * len(tags) + 4
    arrays = 8 + ifd_size
    data = arrays + (8 * len(strips) if len(strips) > 1 else 0)
    offs, o = [], data
    for s in strips:
        offs.append(o)
        o += len(s)
    b = bytearray(b"II*\0" + struct.pack("<I", 8) + struct.pack("<H", len(tags)))
    for tag, typ, cnt, val in tags:
        if tag in (273, 279):
            vals = offs if tag == 273 else [len(s) for s in strips]
            val = vals[0] if len(strips) == 1 else arrays + (0 if tag == 273 else 4 * len(strips))
        b += struct.pack("<HHII", tag, typ, cnt, val)
    b += struct.pack("<I", 0)
    if len(strips) > 1:
        b += struct.pack("<%dI" % len(strips), *offs)
        b += struct.pack("<%dI" % len(strips), *[len(s) for s in strips])
    for s in strips:
        b += s
    return bytes(b)


def png(width, height, pixels):
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    raw = b"".join(b"\0" + pixels[r * width : (r + 1) * width] for r in range(height))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


cam = (cavity / "img/cam1.10000").read_bytes()
e = ifd_entries(cam)
width, rps = e[256][2], e[278][2]
nstrips = e[273][1]
offsets = struct.unpack_from("<%dI" % nstrips, cam, e[273][2])
counts = struct.unpack_from("<%dI" % nstrips, cam, e[279][2])
first = 85  # strips 85, 86: rows 510..521, the middle of the image
strips = [cam[offsets[s] : offsets[s] + counts[s]] for s in (first, first + 1)]
put("tiff", "cavity__cam1.10000__2strips_lzw.tif", tiff(width, 2 * rps, strips, rps, 5))
rows = b"".join(lzw_decode(s, width * rps) for s in strips)
w = 64
crop = b"".join(rows[r * width + 600 : r * width + 600 + w] for r in range(2 * rps))
put("tiff", "cavity__cam1.10000__crop64x12_raw.tif", tiff(w, 2 * rps, [crop], 2 * rps, 1))
put("tiff", "cavity__cam1.10000__crop64x12_2strips_raw.tif",
    tiff(w, 2 * rps, [crop[: w * rps], crop[w * rps :]], rps, 1))
put("png", "cavity__cam1.10000__crop64x12.png", png(w, 2 * rps, crop))
put("raw", "cavity__cam1.10000__crop64x12.raw", crop)
fixtures = root / "crates/openptv/tests/fixtures/images"
for p in sorted(fixtures.glob("*.tif")):
    put("tiff", "fixture__" + p.name, p.read_bytes())
for p in sorted(fixtures.glob("*.png")):
    put("png", "fixture__" + p.name, p.read_bytes())
total = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
print(f"{sum(1 for f in out.rglob('*') if f.is_file())} files, {total} bytes in {out}")
