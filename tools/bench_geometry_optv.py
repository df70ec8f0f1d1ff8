#!/usr/bin/env python3
"""Time optv 0.3.2 on the operations of crates/openptv/benches/geometry.rs, same inputs.

  project_4cams:     imgcoord.image_coordinates + transforms.convert_arr_metric_to_pixel of
                     N points, for each of test_cavity's 4 cameras;
  triangulate_4cams: orientation.point_positions of N 4-camera points (flat coordinates
                     from distorted_to_flat of the projections, tol 1e-5).

Prints one JSON line: {"project_4cams": median_seconds, "triangulate_4cams": ..., "n": N}.
optv's Python API is vectorised (one call per camera / per point set), so this times the C
loops plus the binding's array handling, which is how optv is used.
"""
import json
import os
import statistics
import sys
import time

import numpy as np
from optv.calibration import Calibration
from optv.imgcoord import image_coordinates
from optv.orientation import point_positions
from optv.parameters import ControlParams, VolumeParams
from optv.transforms import convert_arr_metric_to_pixel, convert_arr_pixel_to_metric, distorted_to_flat

N = 10_000
REPEATS = int(os.environ.get("BENCH_REPEATS", "20"))
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "test_cavity")


def points(n):
    """The same integer-hash points as benches/geometry.rs."""
    f = lambda i, a: ((i * a) % 10007) / 10007.0
    return np.array(
        [[-40.0 + 80.0 * f(i, 7919), -40.0 + 80.0 * f(i, 104729), -20.0 + 40.0 * f(i, 1299709)]
         for i in range(n)]
    )


def median_time(fn):
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main():
    cpar = ControlParams(4)
    cpar.read_control_par(os.path.join(ROOT, "parameters", "ptv.par"))
    vpar = VolumeParams()
    vpar.read_volume_par(os.path.join(ROOT, "parameters", "criteria.par"))
    cals = []
    for k in range(1, 5):
        c = Calibration()
        c.from_file(os.path.join(ROOT, "cal", f"cam{k}.tif.ori"), os.path.join(ROOT, "cal", f"cam{k}.tif.addpar"))
        cals.append(c)
    mm = cpar.get_multimedia_params()
    pts = points(N)

    def project():
        for cal in cals:
            convert_arr_metric_to_pixel(image_coordinates(pts, cal, mm), cpar)

    targets = np.empty((N, 4, 2))
    for i, cal in enumerate(cals):
        pix = convert_arr_metric_to_pixel(image_coordinates(pts, cal, mm), cpar)
        targets[:, i] = distorted_to_flat(convert_arr_pixel_to_metric(pix, cpar), cal)

    def triangulate():
        point_positions(targets, cpar, cals, vpar)

    out = {"n": N, "repeats": REPEATS,
           "project_4cams": median_time(project), "triangulate_4cams": median_time(triangulate)}
    print(json.dumps(out))


if __name__ == "__main__":
    sys.exit(main())
