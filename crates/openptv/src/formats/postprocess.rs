//! Files of the post-processing ([`crate::postprocess`]): the filtered trajectories as one
//! CSV table (with the velocity gradient columns when computed) or legacy-VTK polylines, and
//! the Eulerian grid statistics as legacy-VTK image data (`STRUCTURED_POINTS`, one cell per
//! bin) for ParaView.
//!
//! Numbers in Rust's shortest round-trip form; a value that is not available is written
//! `NaN` (pandas and numpy read it as NaN). The formatters only build the text; writing goes
//! through [`write_atomic`](super::atomic::write_atomic).

use std::fmt::Write as _;

use crate::postprocess::{FilteredTrajectory, GradientPoint, GridStats};
use crate::vec3::Vec3;

/// Columns of [`format_filtered_csv`] without gradients: trajectory id, frame, filtered
/// position (mm), velocity, acceleration, the measured position (`nan` in a bridged gap),
/// its distance from the filtered one (mm), and the flag bits
/// ([`crate::postprocess::filter::flags`]).
pub const FILTERED_HEADER: &str =
    "trajectory,frame,x,y,z,u,v,w,ax,ay,az,x_raw,y_raw,z_raw,residual,flags";

/// Columns added by the gradients: `dudx .. dwdz` (row-major `du_i/dx_j`), divergence,
/// relative divergence, vorticity, points in the fit (0 without a tensor).
pub const GRADIENT_HEADER: &str =
    "dudx,dudy,dudz,dvdx,dvdy,dvdz,dwdx,dwdy,dwdz,div,rel_div,wx,wy,wz,gradient_points";

fn push3(s: &mut String, v: Vec3, sep: char) {
    let _ = write!(s, "{}{sep}{}{sep}{}", v[0], v[1], v[2]);
}

/// The filtered table: a header, then every point of every trajectory in the order given.
/// `grads[k][i]` (when given) belongs to point `i` of `trajs[k]`.
pub fn format_filtered_csv(
    trajs: &[FilteredTrajectory],
    grads: Option<&[Vec<Option<GradientPoint>>]>,
) -> String {
    let n: usize = trajs.iter().map(|t| t.points.len()).sum();
    let mut s = String::with_capacity(64 + n * if grads.is_some() { 400 } else { 220 });
    s.push_str(FILTERED_HEADER);
    if grads.is_some() {
        s.push(',');
        s.push_str(GRADIENT_HEADER);
    }
    s.push('\n');
    for (k, t) in trajs.iter().enumerate() {
        for (i, p) in t.points.iter().enumerate() {
            let _ = write!(s, "{},{},", t.id, p.frame);
            for v in [p.pos, p.vel, p.acc, p.raw.unwrap_or([f64::NAN; 3])] {
                push3(&mut s, v, ',');
                s.push(',');
            }
            let _ = write!(s, "{},{}", p.residual, p.flags);
            if let Some(g) = grads {
                match g[k][i] {
                    Some(gp) => {
                        for row in gp.grad {
                            s.push(',');
                            push3(&mut s, row, ',');
                        }
                        let _ = write!(s, ",{},{},", gp.div, gp.rel_div);
                        push3(&mut s, gp.vorticity, ',');
                        let _ = write!(s, ",{}", gp.points);
                    }
                    None => s.push_str(&",NaN".repeat(14)),
                }
                if g[k][i].is_none() {
                    s.push_str(",0");
                }
            }
            s.push('\n');
        }
    }
    s
}

/// Legacy ASCII VTK polydata of the filtered trajectories: a polyline each, point data
/// `trajectory`, `frame`, `flags` and the vectors `velocity`, `acceleration`.
pub fn format_filtered_vtk(trajs: &[FilteredTrajectory], title: &str) -> String {
    let n: usize = trajs.iter().map(|t| t.points.len()).sum();
    let title: String = title.chars().filter(|c| *c != '\n' && *c != '\r').collect();
    let mut s = String::with_capacity(256 + 200 * n);
    let _ = write!(
        s,
        "# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET POLYDATA\nPOINTS {n} double\n"
    );
    let all = || {
        trajs
            .iter()
            .flat_map(|t| t.points.iter().map(move |p| (t.id, p)))
    };
    for (_, p) in all() {
        push3(&mut s, p.pos, ' ');
        s.push('\n');
    }
    let _ = writeln!(s, "LINES {} {}", trajs.len(), trajs.len() + n);
    let mut first = 0;
    for t in trajs {
        let _ = write!(s, "{}", t.points.len());
        for k in 0..t.points.len() {
            let _ = write!(s, " {}", first + k);
        }
        s.push('\n');
        first += t.points.len();
    }
    let _ = writeln!(s, "POINT_DATA {n}");
    for name in ["trajectory", "frame", "flags"] {
        let _ = write!(s, "SCALARS {name} int 1\nLOOKUP_TABLE default\n");
        for (id, p) in all() {
            let v = match name {
                "trajectory" => id as i64,
                "frame" => p.frame as i64,
                _ => p.flags as i64,
            };
            let _ = writeln!(s, "{v}");
        }
    }
    for name in ["velocity", "acceleration"] {
        let _ = writeln!(s, "VECTORS {name} double");
        for (_, p) in all() {
            push3(&mut s, if name == "velocity" { p.vel } else { p.acc }, ' ');
            s.push('\n');
        }
    }
    s
}

/// Legacy ASCII VTK image data (`STRUCTURED_POINTS`) of the grid: `nx+1 x ny+1 x nz+1`
/// points from the grid's lower corner with the bin size as spacing (mm), so each bin is a
/// cell; cell data `count`, the vectors `mean_velocity` and `rms_velocity` (0 in empty
/// bins).
pub fn format_grid_vtk(g: &GridStats, title: &str) -> String {
    let title: String = title.chars().filter(|c| *c != '\n' && *c != '\r').collect();
    let sp = g.spec;
    let d = sp.spacing();
    let mut s = String::with_capacity(256 + 120 * sp.len());
    let _ = write!(
        s,
        "# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET STRUCTURED_POINTS\n\
         DIMENSIONS {} {} {}\nORIGIN {} {} {}\nSPACING {} {} {}\nCELL_DATA {}\n\
         SCALARS count int 1\nLOOKUP_TABLE default\n",
        sp.n[0] + 1,
        sp.n[1] + 1,
        sp.n[2] + 1,
        sp.lo[0],
        sp.lo[1],
        sp.lo[2],
        d[0],
        d[1],
        d[2],
        sp.len()
    );
    for c in &g.count {
        let _ = writeln!(s, "{c}");
    }
    for (name, v) in [("mean_velocity", &g.mean), ("rms_velocity", &g.rms)] {
        let _ = writeln!(s, "VECTORS {name} double");
        for x in v {
            push3(&mut s, *x, ' ');
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::postprocess::{FilteredPoint, GridSpec};

    fn point(frame: i32, x: f64) -> FilteredPoint {
        FilteredPoint {
            frame,
            raw: if frame == 2 {
                None
            } else {
                Some([x, 0.0, 0.0])
            },
            pos: [x, 0.0, 0.0],
            vel: [1.0, 0.0, 0.0],
            acc: [0.0; 3],
            jerk: [0.0; 3],
            residual: if frame == 2 { f64::NAN } else { 0.0 },
            flags: if frame == 2 { 8 } else { 0 },
        }
    }

    /// Header, one row per point, `nan` for the gap's raw position and a missing tensor.
    #[test]
    fn csv_rows_and_gradient_columns() {
        let t = vec![FilteredTrajectory {
            id: 4,
            points: vec![point(1, 0.5), point(2, 1.5)],
        }];
        let plain = format_filtered_csv(&t, None);
        let lines: Vec<&str> = plain.lines().collect();
        assert_eq!(lines[0], FILTERED_HEADER);
        assert_eq!(lines[1], "4,1,0.5,0,0,1,0,0,0,0,0,0.5,0,0,0,0");
        assert_eq!(lines[2], "4,2,1.5,0,0,1,0,0,0,0,0,NaN,NaN,NaN,NaN,8");
        let g = vec![vec![
            Some(GradientPoint::from_grad(
                [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0; 3]],
                9,
            )),
            None,
        ]];
        let with = format_filtered_csv(&t, Some(&g));
        let lines: Vec<&str> = with.lines().collect();
        let cols = lines[0].split(',').count();
        assert_eq!(cols, 16 + 15);
        assert!(lines.iter().all(|l| l.split(',').count() == cols), "{with}");
        assert!(
            lines[1].ends_with(",0,1,0,-1,0,0,0,0,0,0,0,0,0,-2,9"),
            "{}",
            lines[1]
        );
        assert!(lines[2].ends_with(",NaN,0"), "{}", lines[2]);
    }

    /// The image data header matches the grid and every section has one value per bin.
    #[test]
    fn grid_vtk_layout() {
        let spec = GridSpec {
            lo: [0.0, -1.0, 2.0],
            hi: [4.0, 1.0, 3.0],
            n: [2, 1, 1],
        };
        let g = GridStats {
            spec,
            frames: (0, 1),
            count: vec![3, 0],
            mean: vec![[1.0, 2.0, 3.0], [0.0; 3]],
            rms: vec![[0.5; 3], [0.0; 3]],
        };
        let s = format_grid_vtk(&g, "t");
        assert!(s.contains("DIMENSIONS 3 2 2\nORIGIN 0 -1 2\nSPACING 2 2 1\nCELL_DATA 2\n"));
        assert!(
            s.contains("LOOKUP_TABLE default\n3\n0\nVECTORS mean_velocity double\n1 2 3\n0 0 0\n")
        );
        let v = format_filtered_vtk(
            &[FilteredTrajectory {
                id: 1,
                points: vec![point(1, 0.0), point(2, 1.0)],
            }],
            "x",
        );
        assert!(v.contains("LINES 1 3\n2 0 1\n"));
        assert!(v.contains("SCALARS flags int 1\nLOOKUP_TABLE default\n0\n8\n"));
    }
}
