#!/usr/bin/env python3
"""Reference fixtures for openptv-rs image preprocessing and detection, from liboptv 0.3.2
(`optv` on PyPI): `preprocess_image` (prepare_image: fast_box_blur lowpass subtracted,
chfield split, optional lowpass_3) and `target_recognition` (targ_rec) + `sort_y`, on small
seeded random images.

usage: /work/venv-optv/bin/python tools/gen_detect_fixtures.py
writes crates/openptv/tests/fixtures/detect/{highpass,targets}.txt (text, see below).
"""
from pathlib import Path
import numpy as np
from optv.parameters import ControlParams, TargetParams
from optv.image_processing import preprocess_image
from optv.segmentation import target_recognition

out = Path(__file__).resolve().parent.parent / "crates/openptv/tests/fixtures/detect"
out.mkdir(parents=True, exist_ok=True)
rng = np.random.default_rng(20260313)

def cpar_for(w, h, chfield=0):
    c = ControlParams(1)
    c.set_image_size((w, h))
    c.set_chfield(chfield)
    return c

def blobs(w, h, n, bg=30):
    """Gaussian blobs of random size/brightness on a noisy background, uint8."""
    yy, xx = np.mgrid[0:h, 0:w]
    img = rng.normal(bg, 6, (h, w))
    for _ in range(n):
        x0, y0 = rng.uniform(-2, w + 2), rng.uniform(-2, h + 2)
        s = rng.uniform(0.6, 3.0); a = rng.uniform(20, 260)
        img += a * np.exp(-((xx - x0) ** 2 + (yy - y0) ** 2) / (2 * s * s))
    return np.clip(img, 0, 255).astype(np.uint8)

def rows(a):
    return "\n".join(" ".join(str(int(v)) for v in r) for r in a)

# highpass: "case W H DIM_LP FILTER_HP CHFIELD", H input rows, H output rows.
cases = []
for (w, h, dims) in [(5, 5, [0, 1, 2]), (7, 9, [1, 2, 3]), (23, 17, [1, 3, 8]),
                     (40, 31, [2, 12, 15]), (60, 53, [25])]:
    for dim in dims:
        for filt in [0, 1]:
            for ch in [0, 1, 2]:
                if (filt, ch) not in [(0, 0), (1, 0), (0, 1), (0, 2)]:
                    continue
                img = rng.integers(0, 256, (h, w)).astype(np.uint8) if rng.random() < 0.5 \
                    else blobs(w, h, 6)
                hp = preprocess_image(img, filt, cpar_for(w, h, ch), dim)
                cases.append(f"case {w} {h} {dim} {filt} {ch}\n{rows(img)}\n{rows(hp)}")
(out / "highpass.txt").write_text(
    "# liboptv 0.3.2 preprocess_image(img, filter_hp, cpar(chfield), lowpass_dim)\n"
    "# by tools/gen_detect_fixtures.py\n" + "\n".join(cases) + "\n")

# targets: "case W H THRES DISCO NNMIN NNMAX NXMIN NXMAX NYMIN NYMAX SUMG_MIN",
# H image rows, "targets N", N lines "pnr x y n nx ny sumg tnr" (x, y as repr floats),
# after target_recognition(img, tpar, 0, cpar) and sort_y().
tcases = []
for k in range(10):
    w, h = [(30, 20), (64, 48), (97, 61), (128, 96)][k % 4]
    img = blobs(w, h, int(rng.integers(3, 40)), bg=int(rng.integers(0, 40)))
    if k % 3 == 1:
        img = preprocess_image(img, 0, cpar_for(w, h), int(rng.integers(1, 8)))
    thres = int(rng.integers(5, 120)); disco = int(rng.integers(1, 120))
    nn = (int(rng.integers(1, 4)), int(rng.integers(10, 200)))
    nx = (int(rng.integers(1, 3)), int(rng.integers(3, 30)))
    ny = (int(rng.integers(1, 3)), int(rng.integers(3, 30)))
    smin = int(rng.integers(0, 400))
    if k == 9:
        thres = 255  # nothing found: liboptv's fake target
    tp = TargetParams(1)
    tp.set_grey_thresholds([thres]); tp.set_max_discontinuity(disco)
    tp.set_pixel_count_bounds(nn); tp.set_xsize_bounds(nx); tp.set_ysize_bounds(ny)
    tp.set_min_sum_grey(smin)
    t = target_recognition(img, tp, 0, cpar_for(w, h))
    t.sort_y()
    lines = []
    for targ in t:
        x, y = targ.pos(); n, tx, ty = targ.count_pixels()
        lines.append(f"{targ.pnr()} {x!r} {y!r} {n} {tx} {ty} {targ.sum_grey_value()} {targ.tnr()}")
    tcases.append(f"case {w} {h} {thres} {disco} {nn[0]} {nn[1]} {nx[0]} {nx[1]} {ny[0]} {ny[1]} {smin}\n"
                  f"{rows(img)}\ntargets {len(lines)}\n" + "\n".join(lines))
(out / "targets.txt").write_text(
    "# liboptv 0.3.2 target_recognition(img, tpar, 0, cpar) + TargetArray.sort_y()\n"
    "# by tools/gen_detect_fixtures.py\n" + "\n".join(tcases) + "\n")
print(len(cases), "highpass cases,", len(tcases), "target cases")
