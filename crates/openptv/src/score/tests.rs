//! Scores of constructed cases whose expected numbers follow from the construction.

use super::*;

/// 100 particles on a 10 mm grid (far apart against the tolerance), id = index.
fn grid_truth() -> Vec<TruthParticle> {
    (0..100)
        .map(|i| TruthParticle {
            id: i as u64,
            pos: [(i % 10) as f64 * 10.0, (i / 10) as f64 * 10.0, 5.0],
            pix: vec![],
        })
        .collect()
}

fn pos(t: &[TruthParticle]) -> Vec<Vec3> {
    t.iter().map(|p| p.pos).collect()
}

/// Exact floating tolerance for sums of a few hundred squares of 0.1 mm.
const EPS: f64 = 1e-12;

#[test]
fn truth_against_itself_is_perfect() {
    let t = grid_truth();
    let p = pos(&t);
    let f = [FrameInput {
        frame: 1,
        truth: &t,
        points: &p,
        links: None,
    }];
    let s = score(&f, DEFAULT_TOLERANCE_MM).unwrap();
    assert_eq!((s.truth, s.points, s.matched), (100, 100, 100));
    assert_eq!(s.recall, 1.0);
    assert_eq!(s.ghost_fraction, 0.0);
    assert_eq!(s.rms_mm, 0.0);
    assert!(s.links.is_none());
}

/// 80 particles found 0.1 mm off in x, 20 missed, 20 ghosts 5 mm from any particle, and
/// one point 0.6 mm off (beyond the 0.5 mm tolerance: a ghost, its particle missed).
#[test]
fn shifted_and_ghosted_set() {
    let t = grid_truth();
    let mut p: Vec<Vec3> = t[..80]
        .iter()
        .map(|q| [q.pos[0] + 0.1, q.pos[1], q.pos[2]])
        .collect();
    p[7][0] += 0.5; // now 0.6 mm off
    p.extend((0..20).map(|i| [i as f64 * 10.0 + 5.0, 5.0, 5.0]));
    let f = [FrameInput {
        frame: 1,
        truth: &t,
        points: &p,
        links: None,
    }];
    let s = score(&f, 0.5).unwrap();
    assert_eq!(s.matched, 79);
    assert!((s.recall - 0.79).abs() < EPS);
    assert!((s.ghost_fraction - 21.0 / 100.0).abs() < EPS);
    assert!((s.rms_mm - 0.1).abs() < EPS);
    assert!((s.rms_xyz_mm[0] - 0.1).abs() < EPS && s.rms_xyz_mm[1] == 0.0);
    // With a 1 mm tolerance the 0.6 mm point matches: rms = sqrt((79 * 0.01 + 0.36) / 80).
    let s = score(&f, 1.0).unwrap();
    assert_eq!(s.matched, 80);
    assert!((s.rms_mm - ((79.0 * 0.01 + 0.36) / 80.0f64).sqrt()).abs() < EPS);
}

/// Two points near one particle: only the nearer is matched, the other is a ghost.
#[test]
fn one_to_one() {
    let t = grid_truth();
    let p = vec![[0.2, 0.0, 5.0], [0.1, 0.0, 5.0]];
    let m = match_points(&pos(&t), &p, 0.5);
    assert_eq!(m.point_to_truth, vec![None, Some(0)]);
}

/// Three frames of the same 100 particles (rows shuffled between frames by reversing):
/// frame 1 -> 2 has all 100 links right but 10 of them swapped in pairs, frame 2 -> 3 has
/// 50 right links only. Expected: links 100 + 50, correct 90 + 50, true links 2 x 100.
#[test]
fn link_precision_and_recall() {
    let t = grid_truth();
    let p = pos(&t);
    let rev: Vec<Vec3> = p.iter().rev().copied().collect();
    let rev_t: Vec<TruthParticle> = t.iter().rev().cloned().collect();
    // Frame 1 row i (id i) -> frame 2 row 99 - i (id i).
    let mut next1: Vec<i32> = (0..100).map(|i| 99 - i).collect();
    for k in 0..5 {
        next1.swap(2 * k, 2 * k + 1); // 10 wrong links
    }
    let l1 = LinkFrame {
        pos: p.clone(),
        prev: vec![-1; 100],
        next: next1.clone(),
    };
    // Frame 2: prev consistent with frame 1's next; next: rows 0..50 (ids 99..50) to
    // frame 3 rows with the same id (frame 3 in id order).
    let mut prev2 = vec![-1; 100];
    for (i, &n) in next1.iter().enumerate() {
        prev2[n as usize] = i as i32;
    }
    let next2: Vec<i32> = (0..100).map(|j| if j < 50 { 99 - j } else { -2 }).collect();
    let l2 = LinkFrame {
        pos: rev.clone(),
        prev: prev2,
        next: next2,
    };
    let l3 = LinkFrame {
        pos: p.clone(),
        prev: (0..100)
            .map(|i| if i >= 50 { 99 - i } else { -1 })
            .collect(),
        next: vec![-2; 100],
    };
    let f = [
        FrameInput {
            frame: 1,
            truth: &t,
            points: &p,
            links: Some(&l1),
        },
        FrameInput {
            frame: 2,
            truth: &rev_t,
            points: &rev,
            links: Some(&l2),
        },
        FrameInput {
            frame: 3,
            truth: &t,
            points: &p,
            links: Some(&l3),
        },
    ];
    let s = score(&f, 0.5).unwrap();
    let l = s.links.unwrap();
    assert_eq!(l.frame_pairs, 2);
    assert_eq!((l.links, l.correct, l.true_links), (150, 140, 200));
    assert!((l.precision - 140.0 / 150.0).abs() < EPS);
    assert!((l.recall - 0.7).abs() < EPS);
    assert_eq!(s.recall, 1.0);
}

/// A link to a row that does not exist is an error, not a panic.
#[test]
fn bad_link_index_is_an_error() {
    let t = grid_truth();
    let p = pos(&t);
    let mut l = LinkFrame {
        pos: p.clone(),
        prev: vec![-1; 100],
        next: vec![-2; 100],
    };
    l.next[3] = 100;
    let f = [
        FrameInput {
            frame: 1,
            truth: &t,
            points: &p,
            links: Some(&l),
        },
        FrameInput {
            frame: 2,
            truth: &t,
            points: &p,
            links: Some(&l),
        },
    ];
    let e = score(&f, 0.5).unwrap_err().to_string();
    assert!(e.contains("frame 1 row 3"), "{e}");
}
