//! Trajectories from the tracker's links: the chains of `ptv_is` rows joined by their
//! `prev`/`next` indices, with velocity and acceleration by finite differences.
//!
//! This is the step PyPTV leaves to flowtracks (`trajectories_ptvis`, "Show trajectories",
//! "Save Paraview files"). Conventions, all in the world frame:
//! * positions in **mm**, as in `rt_is`/`ptv_is` (flowtracks divides by 1000 to metres);
//! * velocities in **mm per frame** and accelerations in **mm per frame²**; multiply by the
//!   frame rate (and its square) for mm/s and mm/s² ([`Derivatives::scaled`]);
//! * derivatives by second-order central differences inside a trajectory and first-order
//!   one-sided differences at its ends (numpy's `gradient`, applied to positions, then to the
//!   velocities). flowtracks differs at the ends: it uses forward differences everywhere and
//!   sets the last velocity (and the last two accelerations) to zero.
//!
//! Trajectory ids follow flowtracks' numbering: the rows of the first frame are trajectories
//! `0..n` in row order; each later row without a previous link starts the next id.

use crate::error::{Error, Result};
use crate::formats::results::LinkRecord;
use crate::vec3::Vec3;

/// One frame's tracking links: the `ptv_is` rows of `frame`, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameLinks {
    /// Frame number.
    pub frame: i32,
    /// Rows: `prev`/`next` index the rows of frames `frame - 1`/`frame + 1` (negative: none).
    pub rows: Vec<LinkRecord>,
}

/// One point of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryPoint {
    /// Frame number.
    pub frame: i32,
    /// Row of the point in its frame's `ptv_is` file (0-based).
    pub row: usize,
    /// Position, world mm.
    pub pos: Vec3,
}

/// A particle followed through consecutive frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Id, in flowtracks' numbering (see the module documentation).
    pub id: usize,
    /// Points in frame order, one per consecutive frame.
    pub points: Vec<TrajectoryPoint>,
}

/// Velocity and acceleration at every point of a trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Derivatives {
    /// Velocity per point (mm per frame, unless [`Derivatives::scaled`]).
    pub vel: Vec<Vec3>,
    /// Acceleration per point (mm per frame², unless [`Derivatives::scaled`]).
    pub acc: Vec<Vec3>,
}

impl Derivatives {
    /// The same derivatives per second for `frame_rate` frames per second: velocities times
    /// the rate, accelerations times its square.
    pub fn scaled(mut self, frame_rate: f64) -> Self {
        for v in &mut self.vel {
            *v = v.map(|c| c * frame_rate);
        }
        let r2 = frame_rate * frame_rate;
        for a in &mut self.acc {
            *a = a.map(|c| c * r2);
        }
        self
    }
}

/// numpy's `gradient` with unit spacing: central differences inside, one-sided at the ends;
/// zero for a single value.
fn gradient(x: &[Vec3]) -> Vec<Vec3> {
    let n = x.len();
    let diff = |a: Vec3, b: Vec3, scale: f64| -> Vec3 {
        [
            (b[0] - a[0]) * scale,
            (b[1] - a[1]) * scale,
            (b[2] - a[2]) * scale,
        ]
    };
    match n {
        0 => Vec::new(),
        1 => vec![[0.0; 3]],
        _ => (0..n)
            .map(|i| match i {
                0 => diff(x[0], x[1], 1.0),
                i if i == n - 1 => diff(x[n - 2], x[n - 1], 1.0),
                i => diff(x[i - 1], x[i + 1], 0.5),
            })
            .collect(),
    }
}

impl Trajectory {
    /// Number of points (frames).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the trajectory has no points (never true for built trajectories).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Velocity and acceleration per point, per frame (module documentation).
    pub fn derivatives(&self) -> Derivatives {
        let pos: Vec<Vec3> = self.points.iter().map(|p| p.pos).collect();
        let vel = gradient(&pos);
        let acc = gradient(&vel);
        Derivatives { vel, acc }
    }

    /// [`Trajectory::derivatives`] per second at `frame_rate` frames per second
    /// ([`Derivatives::scaled`]), or per frame when `None`.
    pub fn derivatives_at(&self, frame_rate: Option<f64>) -> Derivatives {
        let d = self.derivatives();
        match frame_rate {
            Some(r) => d.scaled(r),
            None => d,
        }
    }
}

/// Joins the rows of consecutive frames into trajectories.
///
/// `frames` must be consecutive frame numbers in increasing order. A row continues the
/// trajectory of the row its `prev` names in the previous frame; that row's `next` must
/// name it back. A row of the first frame always starts a trajectory (its `prev` points
/// before the range). Returns the trajectories in id order.
///
/// Errors ([`Error::Invalid`], naming the frame and the 0-based row): frames not
/// consecutive, a link to a row that does not exist, a `prev` whose row does not link back.
pub fn build_trajectories(frames: &[FrameLinks]) -> Result<Vec<Trajectory>> {
    for w in frames.windows(2) {
        if w[1].frame != w[0].frame + 1 {
            return Err(Error::invalid(
                "frames",
                format!(
                    "trajectories need consecutive frames; frame {} follows {}",
                    w[1].frame, w[0].frame
                ),
            ));
        }
    }
    let mut trajs: Vec<Trajectory> = Vec::new();
    // Per row of the previous frame: the index into `trajs` of its trajectory.
    let mut prev_ids: Vec<usize> = Vec::new();
    for (k, fl) in frames.iter().enumerate() {
        let mut ids = Vec::with_capacity(fl.rows.len());
        for (row, r) in fl.rows.iter().enumerate() {
            let point = TrajectoryPoint {
                frame: fl.frame,
                row,
                pos: r.pos,
            };
            if k > 0 && r.prev >= 0 {
                let p = r.prev as usize;
                let before = &frames[k - 1];
                let Some(pr) = before.rows.get(p) else {
                    return Err(Error::invalid(
                        "links",
                        format!(
                            "frame {} row {row}: prev {p} but frame {} has {} rows",
                            fl.frame,
                            before.frame,
                            before.rows.len()
                        ),
                    ));
                };
                if pr.next != row as i32 {
                    return Err(Error::invalid(
                        "links",
                        format!(
                            "frame {} row {row}: prev {p}, but row {p} of frame {} has next {}",
                            fl.frame, before.frame, pr.next
                        ),
                    ));
                }
                let id = prev_ids[p];
                trajs[id].points.push(point);
                ids.push(id);
            } else {
                ids.push(trajs.len());
                trajs.push(Trajectory {
                    id: trajs.len(),
                    points: vec![point],
                });
            }
        }
        // Every forward link must be matched by the next frame's backward link.
        if let Some(after) = frames.get(k + 1) {
            for (row, r) in fl.rows.iter().enumerate() {
                if r.next < 0 {
                    continue;
                }
                let n = r.next as usize;
                match after.rows.get(n) {
                    Some(nr) if nr.prev == row as i32 => {}
                    Some(nr) => {
                        return Err(Error::invalid(
                            "links",
                            format!(
                                "frame {} row {row}: next {n}, but row {n} of frame {} has prev {}",
                                fl.frame, after.frame, nr.prev
                            ),
                        ))
                    }
                    None => {
                        return Err(Error::invalid(
                            "links",
                            format!(
                                "frame {} row {row}: next {n} but frame {} has {} rows",
                                fl.frame,
                                after.frame,
                                after.rows.len()
                            ),
                        ))
                    }
                }
            }
        }
        prev_ids = ids;
    }
    Ok(trajs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(prev: i32, next: i32, pos: Vec3) -> LinkRecord {
        LinkRecord {
            prev,
            next,
            pos,
            prio: 4,
        }
    }

    /// Two particles over three frames, rows swapped in the middle frame, plus a particle
    /// that appears in frame 1: ids in flowtracks' order, points in frame order.
    #[test]
    fn chains_follow_the_links_and_number_like_flowtracks() {
        let frames = vec![
            FrameLinks {
                frame: 7,
                rows: vec![rec(-1, 1, [0.0; 3]), rec(-1, 0, [10.0, 0.0, 0.0])],
            },
            FrameLinks {
                frame: 8,
                rows: vec![
                    rec(1, 0, [11.0, 0.0, 0.0]),
                    rec(0, -2, [1.0, 0.0, 0.0]),
                    rec(-1, 1, [5.0, 5.0, 5.0]),
                ],
            },
            FrameLinks {
                frame: 9,
                rows: vec![rec(0, -2, [12.0, 0.0, 0.0]), rec(2, -2, [5.0, 6.0, 5.0])],
            },
        ];
        let t = build_trajectories(&frames).unwrap();
        assert_eq!(t.len(), 3);
        let frames_rows = |k: usize| -> Vec<(i32, usize)> {
            t[k].points.iter().map(|p| (p.frame, p.row)).collect()
        };
        assert_eq!(frames_rows(0), vec![(7, 0), (8, 1)]);
        assert_eq!(frames_rows(1), vec![(7, 1), (8, 0), (9, 0)]);
        assert_eq!(frames_rows(2), vec![(8, 2), (9, 1)]);
        assert_eq!(t[1].points[2].pos, [12.0, 0.0, 0.0]);
    }

    /// Ground truth: x(t) = x0 + v t + a t²/2 sampled at integer frames. Central
    /// differences are exact for a quadratic inside the trajectory (velocity and
    /// acceleration); the ends use one-sided differences.
    #[test]
    fn derivatives_of_a_parabola() {
        let (x0, v, a) = ([1.0, -2.0, 3.0], [0.5, 0.25, -1.0], [0.2, -0.4, 0.1]);
        let at =
            |t: f64| -> Vec3 { std::array::from_fn(|c| x0[c] + v[c] * t + 0.5 * a[c] * t * t) };
        let tr = Trajectory {
            id: 0,
            points: (0..6)
                .map(|t| TrajectoryPoint {
                    frame: 100 + t,
                    row: 0,
                    pos: at(t as f64),
                })
                .collect(),
        };
        let d = tr.derivatives();
        for t in 1..5 {
            for c in 0..3 {
                let exact_v = v[c] + a[c] * t as f64;
                assert!((d.vel[t][c] - exact_v).abs() < 1e-12, "{t} {c}");
            }
        }
        // At the ends the one-sided difference is the velocity half a frame inside.
        for c in 0..3 {
            assert!((d.vel[0][c] - (v[c] + 0.5 * a[c])).abs() < 1e-12);
            assert!((d.vel[5][c] - (v[c] + 4.5 * a[c])).abs() < 1e-12);
        }
        // Acceleration: exact where the velocities it differences are central (t = 2, 3).
        for t in 2..4 {
            for c in 0..3 {
                assert!((d.acc[t][c] - a[c]).abs() < 1e-12, "{t} {c}");
            }
        }
        let s = d.clone().scaled(10.0);
        assert!((s.vel[2][0] - 10.0 * d.vel[2][0]).abs() < 1e-12);
        assert!((s.acc[2][0] - 100.0 * d.acc[2][0]).abs() < 1e-12);
        // Degenerate lengths.
        let one = Trajectory {
            id: 0,
            points: tr.points[..1].to_vec(),
        };
        assert_eq!(one.derivatives().vel, vec![[0.0; 3]]);
        let two = Trajectory {
            id: 0,
            points: tr.points[..2].to_vec(),
        };
        let d2 = two.derivatives();
        assert_eq!(d2.vel[0], d2.vel[1]);
        assert_eq!(d2.acc, vec![[0.0; 3]; 2]);
    }

    #[test]
    fn inconsistent_links_name_frame_and_row() {
        let mk = |a: Vec<LinkRecord>, b: Vec<LinkRecord>| {
            vec![
                FrameLinks { frame: 1, rows: a },
                FrameLinks { frame: 2, rows: b },
            ]
        };
        let e = build_trajectories(&mk(vec![rec(-1, 0, [0.0; 3])], vec![rec(-1, -2, [0.0; 3])]))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("frame 1 row 0: next 0, but row 0 of frame 2 has prev -1"),
            "{e}"
        );
        let e = build_trajectories(&mk(vec![rec(-1, -2, [0.0; 3])], vec![rec(3, -2, [0.0; 3])]))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("frame 2 row 0: prev 3 but frame 1 has 1 rows"),
            "{e}"
        );
        let e = build_trajectories(&mk(vec![rec(-1, 5, [0.0; 3])], vec![]))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("frame 1 row 0: next 5 but frame 2 has 0 rows"),
            "{e}"
        );
        let gap = vec![
            FrameLinks {
                frame: 1,
                rows: vec![],
            },
            FrameLinks {
                frame: 3,
                rows: vec![],
            },
        ];
        let e = build_trajectories(&gap).unwrap_err().to_string();
        assert!(e.contains("frame 3 follows 1"), "{e}");
    }
}
