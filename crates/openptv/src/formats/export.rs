//! Trajectory exports for analysis and visualisation tools: one CSV table (pandas, MATLAB,
//! spreadsheets), a legacy-VTK polyline file (ParaView, VisIt), and PyPTV's "Save Paraview
//! files" layout, one CSV per frame.
//!
//! Units as in [`crate::trajectories`]: positions world mm; velocities and accelerations in
//! mm per frame (and per frame²) unless the caller scaled them to a frame rate. Numbers are
//! written in Rust's shortest round-trip form, so a reader gets back exactly the values
//! computed. The formatters only build the text; writing goes through
//! [`write_atomic`](super::atomic::write_atomic).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::trajectories::{Derivatives, Trajectory};
use crate::vec3::Vec3;

/// The file formats of [`format_csv`], [`format_vtk`] and [`paraview_frames`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// One table, a row per trajectory point: `trajectory,frame,x,y,z,u,v,w,ax,ay,az`.
    Csv,
    /// Legacy ASCII VTK polydata: a polyline per trajectory, with point data.
    Vtk,
    /// One CSV per frame, `ptv_FRAME.txt` (5-digit frame), `particle,x,y,z,dx,dy,dz`:
    /// the layout of PyPTV's "Save Paraview files" (particle = trajectory id).
    Paraview,
}

/// Header of [`format_csv`].
pub const CSV_HEADER: &str = "trajectory,frame,x,y,z,u,v,w,ax,ay,az";

fn push3(s: &mut String, v: Vec3, sep: char) {
    let _ = write!(s, "{}{sep}{}{sep}{}", v[0], v[1], v[2]);
}

/// The CSV table: [`CSV_HEADER`], then every point of every trajectory, trajectories in
/// the order given, points in frame order. `derivs[k]` belongs to `trajs[k]`.
pub fn format_csv(trajs: &[Trajectory], derivs: &[Derivatives]) -> String {
    let n: usize = trajs.iter().map(Trajectory::len).sum();
    let mut s = String::with_capacity(32 + 120 * n);
    s.push_str(CSV_HEADER);
    s.push('\n');
    for (t, d) in trajs.iter().zip(derivs) {
        for (k, p) in t.points.iter().enumerate() {
            let _ = write!(s, "{},{},", t.id, p.frame);
            push3(&mut s, p.pos, ',');
            s.push(',');
            push3(&mut s, d.vel[k], ',');
            s.push(',');
            push3(&mut s, d.acc[k], ',');
            s.push('\n');
        }
    }
    s
}

/// Legacy ASCII VTK (version 3.0) polydata: `POINTS` (world mm), one `LINES` cell per
/// trajectory, `POINT_DATA` with the scalars `trajectory` and `frame` and the vectors
/// `velocity` and `acceleration`.
pub fn format_vtk(trajs: &[Trajectory], derivs: &[Derivatives], title: &str) -> String {
    let n: usize = trajs.iter().map(Trajectory::len).sum();
    let mut s = String::with_capacity(256 + 200 * n);
    // The title line may not hold a newline.
    let title: String = title.chars().filter(|c| *c != '\n' && *c != '\r').collect();
    let _ = write!(
        s,
        "# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET POLYDATA\nPOINTS {n} double\n"
    );
    for t in trajs {
        for p in &t.points {
            push3(&mut s, p.pos, ' ');
            s.push('\n');
        }
    }
    let _ = writeln!(s, "LINES {} {}", trajs.len(), trajs.len() + n);
    let mut first = 0;
    for t in trajs {
        let _ = write!(s, "{}", t.len());
        for k in 0..t.len() {
            let _ = write!(s, " {}", first + k);
        }
        s.push('\n');
        first += t.len();
    }
    let _ = write!(
        s,
        "POINT_DATA {n}\nSCALARS trajectory int 1\nLOOKUP_TABLE default\n"
    );
    for t in trajs {
        for _ in &t.points {
            let _ = writeln!(s, "{}", t.id);
        }
    }
    s.push_str("SCALARS frame int 1\nLOOKUP_TABLE default\n");
    for t in trajs {
        for p in &t.points {
            let _ = writeln!(s, "{}", p.frame);
        }
    }
    for (name, vectors) in [
        (
            "velocity",
            derivs.iter().flat_map(|d| &d.vel).collect::<Vec<_>>(),
        ),
        ("acceleration", derivs.iter().flat_map(|d| &d.acc).collect()),
    ] {
        let _ = writeln!(s, "VECTORS {name} double");
        for v in vectors {
            push3(&mut s, *v, ' ');
            s.push('\n');
        }
    }
    s
}

/// The name of frame `frame`'s file in the [`ExportFormat::Paraview`] layout.
pub fn paraview_name(frame: i32) -> String {
    format!("ptv_{frame:05}.txt")
}

/// The [`ExportFormat::Paraview`] files: per frame (increasing), its file's text, with one
/// row per trajectory point in that frame, in trajectory order.
pub fn paraview_frames(trajs: &[Trajectory], derivs: &[Derivatives]) -> Vec<(i32, String)> {
    let mut frames: BTreeMap<i32, String> = BTreeMap::new();
    for (t, d) in trajs.iter().zip(derivs) {
        for (k, p) in t.points.iter().enumerate() {
            let s = frames
                .entry(p.frame)
                .or_insert_with(|| String::from("particle,x,y,z,dx,dy,dz\n"));
            let _ = write!(s, "{},", t.id);
            push3(s, p.pos, ',');
            s.push(',');
            push3(s, d.vel[k], ',');
            s.push('\n');
        }
    }
    frames.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectories::TrajectoryPoint;

    fn sample() -> (Vec<Trajectory>, Vec<Derivatives>) {
        let pt = |frame, x: f64| TrajectoryPoint {
            frame,
            row: 0,
            pos: [x, 2.0 * x, -x],
        };
        let trajs = vec![
            Trajectory {
                id: 0,
                points: vec![pt(10, 0.0), pt(11, 1.0), pt(12, 3.0)],
            },
            Trajectory {
                id: 1,
                points: vec![pt(11, 0.5), pt(12, 0.25)],
            },
        ];
        let derivs = trajs.iter().map(Trajectory::derivatives).collect();
        (trajs, derivs)
    }

    #[test]
    fn csv_rows_round_trip() {
        let (t, d) = sample();
        let s = format_csv(&t, &d);
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], CSV_HEADER);
        assert_eq!(lines.len(), 1 + 5);
        // Trajectory 0 at frame 11: central velocity (3 - 0) / 2 = 1.5 in x.
        assert_eq!(lines[2], "0,11,1,2,-1,1.5,3,-1.5,0.5,1,-0.5");
        for l in &lines[1..] {
            let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
            assert_eq!(v.len(), 11);
        }
        assert_eq!(lines[5], "1,12,0.25,0.5,-0.25,-0.25,-0.5,0.25,0,0,0");
    }

    /// The VTK text is structurally valid: the counts in each section header match the
    /// rows that follow, and the polyline indices cover the points exactly once.
    #[test]
    fn vtk_sections_are_consistent() {
        let (t, d) = sample();
        let s = format_vtk(&t, &d, "test\ntitle");
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "# vtk DataFile Version 3.0");
        assert_eq!(lines[1], "testtitle");
        assert_eq!(lines[4], "POINTS 5 double");
        assert_eq!(lines[10], "LINES 2 7");
        assert_eq!(lines[11], "3 0 1 2");
        assert_eq!(lines[12], "2 3 4");
        assert_eq!(lines[13], "POINT_DATA 5");
        let vel = lines
            .iter()
            .position(|l| *l == "VECTORS velocity double")
            .unwrap();
        let acc = lines
            .iter()
            .position(|l| *l == "VECTORS acceleration double")
            .unwrap();
        assert_eq!(acc - vel, 6);
        assert_eq!(lines.len() - acc, 6);
        assert_eq!(lines[vel + 2], "1.5 3 -1.5");
    }

    #[test]
    fn paraview_files_per_frame() {
        let (t, d) = sample();
        let f = paraview_frames(&t, &d);
        assert_eq!(
            f.iter().map(|(k, _)| *k).collect::<Vec<_>>(),
            vec![10, 11, 12]
        );
        assert_eq!(paraview_name(10), "ptv_00010.txt");
        let rows: Vec<&str> = f[1].1.lines().collect();
        assert_eq!(
            rows,
            vec![
                "particle,x,y,z,dx,dy,dz",
                "0,1,2,-1,1.5,3,-1.5",
                "1,0.5,1,-0.5,-0.25,-0.5,0.25"
            ]
        );
    }
}
