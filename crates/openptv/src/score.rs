//! Scores of a reconstruction against ground truth (synthetic experiments, [`crate::synth`]).
//!
//! * **Positions.** In each frame, reconstructed points (world mm) are matched one-to-one
//!   to true particles closer than a tolerance: all pairs within the tolerance are taken in
//!   order of increasing distance, each point and particle at most once (greedy nearest
//!   pairs). `recall` = matched / true particles, `ghost_fraction` = unmatched points /
//!   points, `rms_mm` = root mean square distance of the matched pairs.
//! * **Links.** Between consecutive frames, the links of a tracking result are the pairs
//!   `(i, next_i)` and `(prev_j, j)` of `ptv_is` rows (the union, each link once). A link is
//!   correct when both ends are matched to the same particle id. `precision` = correct /
//!   links, `recall` = correct / particles present in both frames.
//!
//! Ratios with an empty denominator are reported as 0.

use serde::Serialize;

use crate::error::{Error, Result};
use crate::synth::TruthParticle;
use crate::vec3::{sub, Vec3};

/// The default matching tolerance, mm: about 5 pixels' footprint in test_cavity's volume
/// (1 px ~ 0.1 mm there), well under the mean particle spacing at 15,000 particles
/// (~2.7 mm).
pub const DEFAULT_TOLERANCE_MM: f64 = 0.5;

/// The tracking result of one frame: rows of a `ptv_is` file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinkFrame {
    /// Positions, world mm.
    pub pos: Vec<Vec3>,
    /// Per row: the row in the previous frame, or negative for none.
    pub prev: Vec<i32>,
    /// Per row: the row in the next frame, or negative for none.
    pub next: Vec<i32>,
}

/// One frame to score.
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a> {
    /// Frame number (consecutive numbers are linked).
    pub frame: i32,
    /// The true particles.
    pub truth: &'a [TruthParticle],
    /// The reconstructed points (`rt_is`), world mm.
    pub points: &'a [Vec3],
    /// The tracking result, if any (`ptv_is`).
    pub links: Option<&'a LinkFrame>,
}

/// A one-to-one matching of reconstructed points to true particles.
#[derive(Debug, Clone, PartialEq)]
pub struct Matching {
    /// Per point: the index of its true particle.
    pub point_to_truth: Vec<Option<usize>>,
    /// Number of matched pairs.
    pub matched: usize,
    /// Sum of squared errors of the matched pairs per axis, mm^2.
    pub sq_err: [f64; 3],
}

/// Matches `points` to `truth` (both world mm) within `tol_mm`, greedily by increasing
/// distance (ties by point, then particle index). Uses a hash grid of cell `tol_mm`.
pub fn match_points(truth: &[Vec3], points: &[Vec3], tol_mm: f64) -> Matching {
    use std::collections::HashMap;
    let cell = |p: Vec3| -> [i64; 3] { std::array::from_fn(|k| (p[k] / tol_mm).floor() as i64) };
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (t, &p) in truth.iter().enumerate() {
        if p.iter().all(|v| v.is_finite()) {
            grid.entry(cell(p)).or_default().push(t);
        }
    }
    let tol2 = tol_mm * tol_mm;
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (r, &p) in points.iter().enumerate() {
        if !p.iter().all(|v| v.is_finite()) {
            continue;
        }
        let c = cell(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(ts) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) else {
                        continue;
                    };
                    for &t in ts {
                        let d = sub(p, truth[t]);
                        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                        if d2 <= tol2 {
                            pairs.push((d2, r, t));
                        }
                    }
                }
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut point_to_truth = vec![None; points.len()];
    let mut used = vec![false; truth.len()];
    let mut matched = 0;
    let mut sq_err = [0.0; 3];
    for (_, r, t) in pairs {
        if point_to_truth[r].is_none() && !used[t] {
            point_to_truth[r] = Some(t);
            used[t] = true;
            matched += 1;
            let d = sub(points[r], truth[t]);
            for (acc, e) in sq_err.iter_mut().zip(d) {
                *acc += e * e;
            }
        }
    }
    Matching {
        point_to_truth,
        matched,
        sq_err,
    }
}

/// Position scores of one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameScore {
    /// Frame number.
    pub frame: i32,
    /// True particles.
    pub truth: usize,
    /// Reconstructed points.
    pub points: usize,
    /// Matched pairs.
    pub matched: usize,
}

/// Link scores over all consecutive frame pairs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkScores {
    /// Consecutive frame pairs with a tracking result in both frames.
    pub frame_pairs: usize,
    /// Links found.
    pub links: usize,
    /// Links joining two points matched to the same particle.
    pub correct: usize,
    /// Particles present in both frames of a pair, summed over pairs.
    pub true_links: usize,
    /// correct / links.
    pub precision: f64,
    /// correct / true_links.
    pub recall: f64,
}

/// All scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scores {
    /// The matching tolerance, mm.
    pub tolerance_mm: f64,
    /// Frames scored.
    pub frames: usize,
    /// True particles, summed over frames.
    pub truth: usize,
    /// Reconstructed points, summed over frames.
    pub points: usize,
    /// Matched pairs, summed over frames.
    pub matched: usize,
    /// matched / truth.
    pub recall: f64,
    /// (points - matched) / points.
    pub ghost_fraction: f64,
    /// RMS 3D error of the matched pairs, mm.
    pub rms_mm: f64,
    /// RMS error per axis (x, y, z), mm.
    pub rms_xyz_mm: [f64; 3],
    /// Per-frame counts.
    pub per_frame: Vec<FrameScore>,
    /// Link scores, when tracking results were given.
    pub links: Option<LinkScores>,
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// Scores `frames` with the matching tolerance `tol_mm` (> 0).
///
/// Link scores are computed when at least one pair of consecutive frames both carry
/// `links`; a link index outside the other frame's rows is an [`Error::Invalid`].
pub fn score(frames: &[FrameInput], tol_mm: f64) -> Result<Scores> {
    if !(tol_mm > 0.0 && tol_mm.is_finite()) {
        return Err(Error::invalid(
            "tolerance",
            "must be a positive distance in mm",
        ));
    }
    let mut s = Scores {
        tolerance_mm: tol_mm,
        frames: frames.len(),
        truth: 0,
        points: 0,
        matched: 0,
        recall: 0.0,
        ghost_fraction: 0.0,
        rms_mm: 0.0,
        rms_xyz_mm: [0.0; 3],
        per_frame: Vec::with_capacity(frames.len()),
        links: None,
    };
    let mut sq = [0.0; 3];
    // Matchings of the tracking results' rows, per frame.
    let mut link_match: Vec<Option<Matching>> = Vec::with_capacity(frames.len());
    for f in frames {
        let tpos: Vec<Vec3> = f.truth.iter().map(|t| t.pos).collect();
        let m = match_points(&tpos, f.points, tol_mm);
        s.truth += f.truth.len();
        s.points += f.points.len();
        s.matched += m.matched;
        for (acc, e) in sq.iter_mut().zip(m.sq_err) {
            *acc += e;
        }
        s.per_frame.push(FrameScore {
            frame: f.frame,
            truth: f.truth.len(),
            points: f.points.len(),
            matched: m.matched,
        });
        link_match.push(f.links.map(|l| {
            if l.pos == f.points {
                m.clone()
            } else {
                match_points(&tpos, &l.pos, tol_mm)
            }
        }));
    }
    s.recall = ratio(s.matched, s.truth);
    s.ghost_fraction = ratio(s.points - s.matched, s.points);
    if s.matched > 0 {
        let n = s.matched as f64;
        s.rms_xyz_mm = sq.map(|v| (v / n).sqrt());
        s.rms_mm = ((sq[0] + sq[1] + sq[2]) / n).sqrt();
    }
    let mut ls = LinkScores {
        frame_pairs: 0,
        links: 0,
        correct: 0,
        true_links: 0,
        precision: 0.0,
        recall: 0.0,
    };
    for w in 0..frames.len().saturating_sub(1) {
        let (a, b) = (&frames[w], &frames[w + 1]);
        let (Some(la), Some(lb), Some(ma), Some(mb)) =
            (a.links, b.links, &link_match[w], &link_match[w + 1])
        else {
            continue;
        };
        if b.frame != a.frame + 1 {
            continue;
        }
        ls.frame_pairs += 1;
        let check = |idx: i32, n: usize, what: &str, frame: i32, row: usize| -> Result<usize> {
            usize::try_from(idx).ok().filter(|&i| i < n).ok_or_else(|| {
                Error::invalid(
                    "ptv_is links",
                    format!("frame {frame} row {row}: {what} {idx} is not a row of the other frame ({n} rows)"),
                )
            })
        };
        let mut links = std::collections::BTreeSet::new();
        for (i, &n) in la.next.iter().enumerate() {
            if n >= 0 {
                links.insert((i, check(n, lb.pos.len(), "next", a.frame, i)?));
            }
        }
        for (j, &p) in lb.prev.iter().enumerate() {
            if p >= 0 {
                links.insert((check(p, la.pos.len(), "prev", b.frame, j)?, j));
            }
        }
        ls.links += links.len();
        for (i, j) in links {
            if let (Some(Some(ti)), Some(Some(tj))) =
                (ma.point_to_truth.get(i), mb.point_to_truth.get(j))
            {
                if a.truth[*ti].id == b.truth[*tj].id {
                    ls.correct += 1;
                }
            }
        }
        let ids: std::collections::HashSet<u64> = a.truth.iter().map(|t| t.id).collect();
        ls.true_links += b.truth.iter().filter(|t| ids.contains(&t.id)).count();
    }
    if ls.frame_pairs > 0 {
        ls.precision = ratio(ls.correct, ls.links);
        ls.recall = ratio(ls.correct, ls.true_links);
        s.links = Some(ls);
    }
    Ok(s)
}

#[cfg(test)]
mod tests;
