#!/usr/bin/env python3
"""Small TIFF/PNG/BMP/JPEG files for openptv-rs's image reader tests, written by Pillow
(libtiff) in the layouts cameras and PyPTV produce: 8/16-bit grey, uncompressed, LZW,
deflate, little- and big-endian, multi-strip; plus RGB. Pixel values are seeded noise on
gradients (so LZW builds long strings and resets its table).

usage: /work/venv-optv/bin/python tools/gen_tiff_fixtures.py
writes crates/openptv/tests/fixtures/images/*
"""
from pathlib import Path
import numpy as np
from PIL import Image

out = Path(__file__).resolve().parent.parent / "crates/openptv/tests/fixtures/images"
out.mkdir(parents=True, exist_ok=True)
rng = np.random.default_rng(7)
h, w = 131, 257
yy, xx = np.mgrid[0:h, 0:w]
g8 = np.clip((xx * 0.7 + yy * 0.4) % 256 + rng.normal(0, 3, (h, w)), 0, 255).astype(np.uint8)
g16 = np.clip(xx * 200.0 + yy * 90.0 + rng.normal(0, 40, (h, w)), 0, 65535).astype(np.uint16)
im8 = Image.fromarray(g8, mode="L")
im16 = Image.fromarray(g16)  # mode I;16
im8.save(out / "grey8_raw.tif", compression="raw")
im8.save(out / "grey8_lzw.tif", compression="tiff_lzw")
im8.save(out / "grey8_deflate.tif", compression="tiff_adobe_deflate")
im8.save(out / "grey8_packbits.tif", compression="packbits")
im8.save(out / "grey8.png")
im8.save(out / "grey8.bmp")
im8.save(out / "grey8.jpg", quality=95)
im16.save(out / "grey16_raw.tif", compression="raw")
im16.save(out / "grey16_lzw.tif", compression="tiff_lzw")
im16.save(out / "grey16.png")
rgb = np.stack([g8, np.flipud(g8), np.fliplr(g8)], axis=-1)
Image.fromarray(rgb, mode="RGB").save(out / "rgb8_lzw.tif", compression="tiff_lzw")
Image.fromarray(rgb, mode="RGB").save(out / "rgb8.png")
g8.tofile(out / "grey8.raw")  # headerless, 257 x 131
g16.astype("<u2").tofile(out / "grey16_le.bin")
print(sorted(p.name for p in out.iterdir()))
