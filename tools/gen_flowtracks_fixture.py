#!/usr/bin/env python3
"""Reference trajectories for the trajectory export: flowtracks 1.8.0 (OpenPTV/postptv, the
package PyPTV uses for "Show trajectories" and "Save Paraview files") reading liboptv
0.3.2's backward-pass ptv_is files of test_cavity.

usage (a venv with flowtracks: python3 -m venv /work/venv-ft && /work/venv-ft/bin/pip install
flowtracks==1.8.0):
  /work/venv-ft/bin/python tools/gen_flowtracks_fixture.py

Writes data/test_cavity/reference_flowtracks/trajectories.csv: one row per trajectory
point, `trajid,frame,x,y,z,vx,vy,vz` as flowtracks gives them (positions in metres = ptv_is
mm / 1000; velocity by forward difference per frame, frate = 1, zero at a trajectory's last
point), trajectories of every length (traj_min_len=1), sorted by trajid then frame.
Read by crates/openptv/tests/trajectories_vs_flowtracks.rs.
"""
from pathlib import Path
from flowtracks.io import trajectories_ptvis

root = Path(__file__).resolve().parent.parent
cav = root / "data/test_cavity"
trajs = trajectories_ptvis(str(cav / "reference_liboptv/backward/ptv_is.%d"), 10000, 10004,
                           frate=1.0, traj_min_len=1)
rows = []
for t in trajs:
    for k in range(len(t)):
        rows.append((int(t.trajid()), int(t.time()[k]), *t.pos()[k], *t.velocity()[k]))
rows.sort(key=lambda r: (r[0], r[1]))
out = cav / "reference_flowtracks/trajectories.csv"
out.parent.mkdir(exist_ok=True)
with open(out, "w") as f:
    f.write("trajid,frame,x,y,z,vx,vy,vz\n")
    for r in rows:
        f.write(f"{r[0]},{r[1]}," + ",".join(repr(float(v)) for v in r[2:]) + "\n")
print(f"{out}: {len(trajs)} trajectories, {len(rows)} points")
