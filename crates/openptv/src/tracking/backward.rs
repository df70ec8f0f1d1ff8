//! liboptv's `trackback_c`: the backward pass over forward results, on the in-memory ring.

use crate::error::Result;
use crate::vec3::{sub, Vec3};

use super::candidates::{
    angle_acc, motion_ok, pos3d_in_bounds, search_volume_center_moving, sort_links,
};
use super::frame::{FrameData, Ring, Slot, NEXT_NONE, PREV_NONE};
use super::track::{
    check_frames, dist, put_back, read_at_end, take4, write_from_start, Proj, Recorder,
};
use super::{StepStats, TrackSummary, Tracker, TR_BUFSPACE};

/// Backward tracking over forward results (`frames` = `first..=last` as
/// [`track_forward`] left them), optv's `Tracker.full_backward()` / liboptv's
/// `trackback_c`. Returns the summary and the frames rewritten (liboptv writes
/// `first..last-1`, never `last`).
pub fn track_backward(
    tr: &Tracker,
    frames: &mut [FrameData],
) -> Result<(TrackSummary, std::ops::RangeInclusive<i32>)> {
    track_backward_with(tr, frames, &mut |_| {})
}

/// [`track_backward`], calling `done` with every rewritten frame as soon as it is final
/// (from `last - 1` down to `first`; each frame once, exactly the frames of the returned
/// range). The tracker does not read a frame after handing it to `done`, which may take
/// its content (the frame then holds what `done` left).
pub fn track_backward_with(
    tr: &Tracker,
    frames: &mut [FrameData],
    done: &mut dyn FnMut(&mut FrameData),
) -> Result<(TrackSummary, std::ops::RangeInclusive<i32>)> {
    check_frames(tr, frames)?;
    let first = frames[0].frame;
    let last = first + frames.len() as i32 - 1;
    let mut ring = Ring::new(TR_BUFSPACE, tr.cpar.num_cams);
    for step in (last - TR_BUFSPACE as i32 + 1..=last).rev() {
        // `last` is never rewritten: copy (the caller keeps it as it was).
        read_at_end(tr, &mut ring, (frames, first), step, true, false);
        ring.next();
    }
    ring.prev();
    let mut summary = TrackSummary {
        steps: Vec::new(),
        npart: 0,
        nlinks: 0,
        range: last - first - 1,
    };
    let mut step = last - 1;
    while step > first {
        let st = backward_step(tr, &mut ring, step);
        summary.npart += st.curr as i64;
        summary.nlinks += st.links as i64;
        summary.steps.push(st);
        ring.next();
        write_from_start(&ring, (frames, first), step, done);
        if step > first + 2 {
            read_at_end(tr, &mut ring, (frames, first), step - 3, true, false);
        }
        step -= 1;
    }
    ring.next();
    write_from_start(&ring, (frames, first), step, done);
    Ok((summary, step.max(first)..=last - 1))
}

/// Whether the backward pass can create particles: only with `add` and
/// `fix_backward_add` (liboptv leaves the y range of its creations empty) and a non-empty
/// y range of the volume. Without creations, the backward pass changes only links
/// (`prev`, `next`, the link decisions): the positions, correspondences and targets of a
/// readable frame come back as they went in (targets change only in
/// [`super::frame::Slot::add_particle`]).
pub fn backward_creates(tr: &Tracker) -> bool {
    tr.tpar.add && tr.options.fix_backward_add && tr.volume.y[0] < tr.volume.y[1]
}

/// One step of `trackback_c`: `buf[0]` is the later frame, `buf[2]` the earlier one.
fn backward_step(tr: &Tracker, ring: &mut Ring, step: i32) -> StepStats {
    let [b0, mut b1, mut b2, b3] = take4(ring);
    let tpar = tr.tpar;
    let nc = tr.ncams();
    let y_range = if tr.options.fix_backward_add {
        tr.volume.y
    } else {
        [0.0, 0.0]
    };
    // The 3-frame links of one particle of buf[1] (x1, its successor's row `next`).
    let links_of = |x1: Vec3, next: i32, b2: &Slot| -> (Vec3, Vec3, Proj, Vec<(f64, i32)>) {
        let x0 = b0.x(next);
        let x2 = search_volume_center_moving(x0, x1);
        let proj2 = tr.project(x2);
        let w = tr.sorted_candidates(x2, &proj2, &proj2, b2, &mut Recorder::off());
        let mut links: Vec<(f64, i32)> = Vec::new();
        for wi in w.as_slice() {
            let x3 = b2.x(wi.ftnr);
            if pos3d_in_bounds(sub(x1, x3), tpar) {
                let (angle, acc) = angle_acc(x1, x2, x3);
                if motion_ok(angle, acc, tpar) {
                    let dl = (dist(x1, x3) + dist(x0, x1)) / 2.0;
                    links.push((tr.cost(dl, acc, angle, wi.freq as f64), wi.ftnr));
                }
            }
        }
        (x0, x2, proj2, links)
    };
    let todo: Vec<(usize, Vec3, i32)> = b1.parts[..b1.len()]
        .iter()
        .enumerate()
        .filter(|(_, p)| p.next >= 0 && p.prev == PREV_NONE)
        .map(|(h, p)| (h, p.x, p.next))
        .collect();
    // A particle is created only inside the y range, which liboptv leaves empty here
    // (`fix_backward_add` sets it): without creations the particles do not depend on one
    // another and are worked on in parallel, and the search for unused targets, whose
    // result could only feed a creation, is skipped.
    let can_add = tpar.add && y_range[0] < y_range[1];
    debug_assert_eq!(can_add, backward_creates(tr));
    if !can_add && tr.options.parallel {
        use rayon::prelude::*;
        let found: Vec<Vec<(f64, i32)>> = todo
            .par_iter()
            .map(|&(_, x1, next)| links_of(x1, next, &b2).3)
            .collect();
        for (&(h, _, _), links) in todo.iter().zip(found) {
            let p = &mut b1.parts[h];
            p.links.clear();
            for (rr, c) in links {
                p.register(rr, c);
            }
        }
    }
    for &(h, x1, _) in todo.iter().filter(|_| can_add || !tr.options.parallel) {
        b1.parts[h].links.clear();
        let (x0, x2, proj2, mut links) = links_of(x1, b1.parts[h].next, &b2);
        if can_add && links.is_empty() {
            let np = tr.assess_new_position(x2, &proj2, &b2, &mut Recorder::off());
            if np.quali >= 2 {
                let x3 = tr.triangulate(&np);
                let in_volume = tr.volume.contains(x3, y_range);
                if in_volume && pos3d_in_bounds(sub(x1, x3), tpar) {
                    let (angle, acc) = angle_acc(x1, x2, x3);
                    if motion_ok(angle, acc, tpar) {
                        let dl = (dist(x1, x3) + dist(x0, x1)) / 2.0;
                        links.push((tr.cost(dl, acc, angle, np.quali as f64), b2.num_parts));
                        b2.add_particle(x3, &np.philf, nc);
                    }
                }
            }
        }
        let p = &mut b1.parts[h];
        for (rr, c) in links {
            p.register(rr, c);
        }
    }
    let n1 = b1.len();
    for p in b1.parts[..n1].iter_mut() {
        if p.inlist() > 0 {
            sort_links(&mut p.links);
        }
    }
    let mut count1 = 0;
    let mut num_added = 0;
    for h in 0..n1 {
        if b1.parts[h].inlist() > 0 {
            let l0 = b1.parts[h].links[0].1;
            let r = b2.part(l0);
            if r.prev == PREV_NONE && r.next == NEXT_NONE {
                link_back(&mut b1, &mut b2, h, l0);
                num_added += 1;
            }
            let r = b2.part(l0);
            if r.prev != PREV_NONE && r.next == NEXT_NONE {
                let x0 = b0.x(b1.parts[h].next);
                let x1 = b1.parts[h].x;
                let x3 = r.x;
                let x4 = b3.x(r.prev);
                let x5 = [
                    0.5 * (5.0 * x3[0] - 4.0 * x1[0] + x0[0]),
                    0.5 * (5.0 * x3[1] - 4.0 * x1[1] + x0[1]),
                    0.5 * (5.0 * x3[2] - 4.0 * x1[2] + x0[2]),
                ];
                let (angle, acc) = angle_acc(x3, x4, x5);
                if motion_ok(angle, acc, tpar) {
                    link_back(&mut b1, &mut b2, h, l0);
                    num_added += 1;
                }
            }
        }
        if b1.parts[h].prev != PREV_NONE {
            count1 += 1;
        }
    }
    let st = StepStats {
        step,
        curr: b1.num_parts,
        next: b2.num_parts,
        links: count1,
        added: num_added,
    };
    put_back(ring, [b0, b1, b2, b3]);
    st
}

fn link_back(b1: &mut Slot, b2: &mut Slot, h: usize, l0: i32) {
    let p = &mut b1.parts[h];
    p.finaldecis = p.links[0].0;
    p.prev = l0;
    if let Some(r) = b2.part_mut(l0) {
        r.next = h as i32;
    }
}
