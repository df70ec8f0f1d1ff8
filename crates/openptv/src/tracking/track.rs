//! liboptv's `trackcorr_c_loop` / `trackcorr_c_finish` (forward) and `trackback_c`
//! (backward), on the in-memory frame ring.

use crate::error::{Error, Result};
use crate::projection::point_to_pixel;
use crate::reconstruction::point_position;
use crate::transforms::{dist_to_flat, pixel_to_metric};
use crate::vec3::{norm, sub, Vec3};

use super::candidates::{
    angle_acc, candsearch_in_pix, candsearch_in_pix_rest, motion_ok, pos3d_in_bounds,
    search_volume_center_moving, searchquader, sort_candidates_by_freq, sort_links, FoundPix,
    Quader, ADD_PART, MAX_CAMS, MAX_CANDS, PT_UNUSED, TR_UNUSED,
};
use super::frame::{FrameData, Ring, Slot, NEXT_NONE, PREV_NONE};
use super::{StepStats, TrackSummary, Tracker, TR_BUFSPACE};

type Proj = [[f64; 2]; MAX_CAMS];

/// Candidates of one search, sorted by camera count (liboptv's `foundpix` list without the
/// terminator).
#[derive(Clone, Copy)]
struct Cands {
    items: [FoundPix; MAX_CAMS * MAX_CANDS],
    n: usize,
}

impl Cands {
    fn as_slice(&self) -> &[FoundPix] {
        &self.items[..self.n]
    }
}

/// A created-particle proposal: liboptv's `assess_new_position` output.
struct NewPos {
    quali: usize,
    flat: [Option<(f64, f64)>; MAX_CAMS],
    philf: [i32; MAX_CAMS],
}

impl Tracker<'_> {
    fn ncams(&self) -> usize {
        self.cpar.num_cams.min(MAX_CAMS)
    }

    fn project(&self, x: Vec3) -> Proj {
        let mut p = [[0.0; 2]; MAX_CAMS];
        for (cam, cal) in self.cals.iter().enumerate().take(self.ncams()) {
            let (u, v) = point_to_pixel(x, cal, self.cpar);
            p[cam] = [u, v];
        }
        p
    }

    /// liboptv's `sorted_candidates_in_volume`: `proj` = projections of `center`,
    /// `search` = the window centres (usually the same).
    fn sorted_candidates(&self, center: Vec3, proj: &Proj, search: &Proj, frm: &Slot) -> Cands {
        let nc = self.ncams();
        let mut q = [Quader::default(); MAX_CAMS];
        searchquader(center, self.tpar, self.cpar, self.cals, proj, &mut q[..nc]);
        let mut items = [FoundPix::default(); MAX_CAMS * MAX_CANDS];
        for cam in 0..nc {
            let targets = &frm.targets[cam];
            let (p, _) = candsearch_in_pix(targets, search[cam][0], search[cam][1], &q[cam], self.cpar);
            for (k, &ix) in p.iter().enumerate() {
                let it = &mut items[cam * MAX_CANDS + k];
                if ix == PT_UNUSED {
                    it.ftnr = TR_UNUSED;
                } else {
                    it.whichcam[cam] = 1;
                    it.ftnr = targets[ix as usize].tnr;
                }
            }
        }
        let n = sort_candidates_by_freq(&mut items, nc);
        Cands { items, n }
    }

    /// liboptv's `assess_new_position`: nearest unused target within ±3 px of the
    /// projection of `pos` in every camera, converted to flat mm.
    fn assess_new_position(&self, pos: Vec3, frm: &Slot) -> NewPos {
        let nc = self.ncams();
        let q = Quader {
            left: ADD_PART,
            right: ADD_PART,
            up: ADD_PART,
            down: ADD_PART,
        };
        let mut out = NewPos {
            quali: 0,
            flat: [None; MAX_CAMS],
            philf: [PT_UNUSED; MAX_CAMS],
        };
        for (cam, cal) in self.cals.iter().enumerate().take(nc) {
            let (u, v) = point_to_pixel(pos, cal, self.cpar);
            let ix = candsearch_in_pix_rest(&frm.targets[cam], u, v, &q, self.cpar);
            out.philf[cam] = ix;
            if ix != PT_UNUSED {
                let t = &frm.targets[cam][ix as usize];
                let (xm, ym) = pixel_to_metric(t.x, t.y, self.cpar);
                out.flat[cam] = Some(dist_to_flat(xm, ym, cal, self.flatten_tol()));
                out.quali += 1;
            }
        }
        out
    }

    fn triangulate(&self, np: &NewPos) -> Vec3 {
        point_position(&np.flat[..self.ncams()], self.cals, &self.cpar.mm)
            .map_or([f64::NAN; 3], |(p, _)| p)
    }

    /// `(dl/lmax + acc/dacc + angle/dangle) / quali`, liboptv's link cost (double; stored
    /// as f32 by [`super::frame::PathInfo::register`]).
    #[inline]
    fn cost(&self, dl: f64, acc: f64, angle: f64, quali: f64) -> f64 {
        (dl / self.volume.lmax + acc / self.tpar.dacc + angle / self.tpar.dangle) / quali
    }
}

fn dist(a: Vec3, b: Vec3) -> f64 {
    norm(sub(a, b))
}

/// Reads frame `f` (or an absent frame) into `buf[3]`: liboptv's `fb_read_frame_at_end`.
fn read_at_end(tr: &Tracker, ring: &mut Ring, frames: &[FrameData], f: i32, links: bool) {
    let first = frames[0].frame;
    let compat = !tr.options.fix_empty_frames;
    let slot = ring.buf_mut(TR_BUFSPACE - 1);
    match usize::try_from(f - first).ok().and_then(|i| frames.get(i)) {
        Some(d) => slot.load(d, links, compat),
        // liboptv: the file does not exist -> read fails like an empty rt_is.
        None => slot.load(&FrameData::default(), links, compat),
    }
}

fn write_from_start(ring: &Ring, frames: &mut [FrameData], f: i32) {
    let first = frames[0].frame;
    if let Some(d) = usize::try_from(f - first)
        .ok()
        .and_then(|i| frames.get_mut(i))
    {
        *d = ring.buf(0).store(f);
    }
}

fn check_frames(tr: &Tracker, frames: &[FrameData]) -> Result<()> {
    if frames.is_empty() {
        return Err(Error::invalid("tracking frames", "at least one frame is needed"));
    }
    if tr.cpar.num_cams > MAX_CAMS || tr.cals.len() < tr.cpar.num_cams {
        return Err(Error::invalid("tracking input", format!(
            "tracking supports 1..={MAX_CAMS} cameras with one calibration each \
             (got {} cameras, {} calibrations)",
            tr.cpar.num_cams,
            tr.cals.len()
        )));
    }
    for (i, f) in frames.iter().enumerate() {
        if f.frame != frames[0].frame + i as i32 {
            return Err(Error::invalid("tracking input", format!(
                "frames must be consecutive: expected frame {}, found {}",
                frames[0].frame + i as i32,
                f.frame
            )));
        }
        if f.targets.len() < tr.cpar.num_cams && !(f.unreadable || f.particles.is_empty()) {
            return Err(Error::invalid("tracking input", format!(
                "frame {}: targets of {} cameras, expected {}",
                f.frame,
                f.targets.len(),
                tr.cpar.num_cams
            )));
        }
        for p in &f.particles {
            for cam in 0..tr.cpar.num_cams {
                let ix = p.corres[cam];
                if ix < -1 || (ix >= 0 && ix as usize >= f.targets[cam].len()) {
                    return Err(Error::invalid("tracking input", format!(
                        "frame {}: a particle refers to target {ix} of camera {}, which has \
                         {} targets",
                        f.frame,
                        cam + 1,
                        f.targets[cam].len()
                    )));
                }
            }
        }
        for (cam, ts) in f.targets.iter().enumerate() {
            for t in ts {
                if t.tnr < -1 || (!f.unreadable && t.tnr >= f.particles.len() as i32) {
                    return Err(Error::invalid("tracking input", format!(
                        "frame {}, camera {}: target {} refers to particle {} of {}",
                        f.frame,
                        cam + 1,
                        t.pnr,
                        t.tnr,
                        f.particles.len()
                    )));
                }
            }
        }
    }
    Ok(())
}

/// Forward tracking over `frames` (consecutive, `first..=last`), optv's
/// `Tracker.full_forward()`: every frame is rewritten in place with its links (`prev`,
/// `next`), the particles the tracker created (prio 2) and the updated target `tnr`s.
pub fn track_forward(tr: &Tracker, frames: &mut [FrameData]) -> Result<TrackSummary> {
    check_frames(tr, frames)?;
    let first = frames[0].frame;
    let last = first + frames.len() as i32 - 1;
    let mut ring = Ring::new(TR_BUFSPACE, tr.cpar.num_cams);
    for step in first..first + TR_BUFSPACE as i32 - 1 {
        read_at_end(tr, &mut ring, frames, step, false);
        ring.next();
    }
    ring.prev();
    let mut summary = TrackSummary {
        steps: Vec::new(),
        npart: 0,
        nlinks: 0,
        range: last - first,
    };
    for step in first..last {
        let st = forward_step(tr, &mut ring, step);
        summary.npart += st.curr as i64;
        summary.nlinks += st.links as i64;
        summary.steps.push(st);
        ring.next();
        write_from_start(&ring, frames, step);
        if step < last - 2 {
            read_at_end(tr, &mut ring, frames, step + 3, false);
        } else if tr.options.fix_stale_lookahead {
            let s = ring.buf_mut(TR_BUFSPACE - 1);
            s.num_parts = 0;
            s.targets.iter_mut().for_each(Vec::clear);
        }
    }
    ring.next();
    write_from_start(&ring, frames, last);
    Ok(summary)
}

/// Takes the 4 slots out of the ring (for split borrows); [`put_back`] restores them.
fn take4(ring: &mut Ring) -> [Slot; 4] {
    std::array::from_fn(|k| {
        let i = ring.idx(k);
        std::mem::replace(&mut ring.slots[i], Slot::placeholder())
    })
}

fn put_back(ring: &mut Ring, slots: [Slot; 4]) {
    for (k, s) in slots.into_iter().enumerate() {
        let i = ring.idx(k);
        ring.slots[i] = s;
    }
}

/// One `trackcorr_c_loop(step)`: links `buf[1]` to `buf[2]`.
fn forward_step(tr: &Tracker, ring: &mut Ring, step: i32) -> StepStats {
    let [b0, mut b1, mut b2, mut b3] = take4(ring);
    let tpar = tr.tpar;
    let nc = tr.ncams();
    let mut num_added = 0;
    let orig_parts = b1.len();
    for h in 0..orig_parts {
        let (x1, prev, corres) = {
            let p = &mut b1.parts[h];
            p.decis.clear();
            p.linkdecis.clear();
            (p.x, p.prev, p.corres)
        };
        let has_prev = prev >= 0;
        let mut links: Vec<(f64, i32)> = Vec::new();
        let x0 = if has_prev { b0.x(prev) } else { [f64::NAN; 3] };
        let x2 = if has_prev {
            search_volume_center_moving(x0, x1)
        } else {
            x1
        };
        let proj2 = tr.project(x2);
        let mut v1 = proj2;
        if !has_prev {
            for cam in 0..nc {
                let ix = corres[cam];
                if ix != -1 {
                    if let Some(t) = b1.targets[cam].get(ix as usize) {
                        v1[cam] = [t.x, t.y];
                    }
                }
            }
        }
        let w = tr.sorted_candidates(x2, &proj2, &v1, &b2);
        if w.n == 0 {
            continue;
        }
        for wm in w.as_slice() {
            let x3 = b2.x(wm.ftnr);
            let x5 = if has_prev {
                [
                    0.5 * (5.0 * x3[0] - 4.0 * x1[0] + x0[0]),
                    0.5 * (5.0 * x3[1] - 4.0 * x1[1] + x0[1]),
                    0.5 * (5.0 * x3[2] - 4.0 * x1[2] + x0[2]),
                ]
            } else {
                search_volume_center_moving(x1, x3)
            };
            let proj5 = tr.project(x5);
            let wn = tr.sorted_candidates(x5, &proj5, &proj5, &b3);
            for wk in wn.as_slice() {
                let x4 = b3.x(wk.ftnr);
                if pos3d_in_bounds(sub(x4, x3), tpar) {
                    let (angle1, acc1) = angle_acc(x3, x4, x5);
                    let (angle0, acc0) = if has_prev {
                        angle_acc(x1, x2, x3)
                    } else {
                        (angle1, acc1)
                    };
                    let acc = (acc0 + acc1) / 2.0;
                    let angle = (angle0 + angle1) / 2.0;
                    let quali = wk.freq + wm.freq;
                    if motion_ok(angle, acc, tpar) {
                        let dl = (dist(x1, x3) + dist(x4, x3)) / 2.0;
                        links.push((tr.cost(dl, acc, angle, quali as f64), wm.ftnr));
                    }
                }
            }
            let np = tr.assess_new_position(x5, &b3);
            if np.quali >= 2 {
                let x4 = tr.triangulate(&np);
                let in_volume = tr.volume.contains(x4, tr.volume.y);
                if in_volume && pos3d_in_bounds(sub(x3, x4), tpar) {
                    let (angle, acc) = angle_acc(x3, x4, x5);
                    if motion_ok(angle, acc, tpar) {
                        let dl = (dist(x1, x3) + dist(x4, x3)) / 2.0;
                        let q = (np.quali as i32 + wm.freq) as f64;
                        links.push((tr.cost(dl, acc, angle, q), wm.ftnr));
                        if tpar.add {
                            b3.add_particle(x4, &np.philf, nc);
                            num_added += 1;
                        }
                    }
                }
            }
            if links.is_empty() && has_prev && pos3d_in_bounds(sub(x3, x1), tpar) {
                let (angle, acc) = angle_acc(x1, x2, x3);
                if motion_ok(angle, acc, tpar) {
                    let dl = (dist(x1, x3) + dist(x0, x1)) / 2.0;
                    links.push((tr.cost(dl, acc, angle, wm.freq as f64), wm.ftnr));
                }
            }
        }
        if tpar.add && links.is_empty() && has_prev {
            let np = tr.assess_new_position(x2, &b2);
            if np.quali >= 2 {
                let x3 = tr.triangulate(&np);
                let in_volume = tr.volume.contains(x3, tr.volume.y);
                if in_volume && pos3d_in_bounds(sub(x2, x3), tpar) {
                    let (angle, acc) = angle_acc(x1, x2, x3);
                    if motion_ok(angle, acc, tpar) {
                        let dl = (dist(x1, x3) + dist(x0, x1)) / 2.0;
                        links.push((tr.cost(dl, acc, angle, np.quali as f64), b2.num_parts));
                        b2.add_particle(x3, &np.philf, nc);
                        num_added += 1;
                    }
                }
            }
        }
        let p = &mut b1.parts[h];
        for (rr, c) in links {
            p.register(rr, c);
        }
    }

    // Decision: sort each particle's candidates, then resolve conflicts greedily in order.
    let n1 = b1.len();
    for p in b1.parts[..n1].iter_mut() {
        if p.inlist() > 0 {
            sort_links(&mut p.decis, &mut p.linkdecis);
            p.finaldecis = p.decis[0];
            p.next = p.linkdecis[0];
        }
    }
    let mut count1 = 0;
    for h in 0..n1 {
        if b1.parts[h].inlist() > 0 {
            let nx = b1.parts[h].next;
            let ref_prev = b2.part(nx).prev;
            if ref_prev == PREV_NONE {
                if let Some(r) = b2.part_mut(nx) {
                    r.prev = h as i32;
                }
            } else if b1.part(ref_prev).finaldecis > b1.parts[h].finaldecis {
                if let Some(o) = b1.part_mut(ref_prev) {
                    o.next = NEXT_NONE;
                }
                if let Some(r) = b2.part_mut(nx) {
                    r.prev = h as i32;
                }
            } else {
                b1.parts[h].next = NEXT_NONE;
            }
        }
        if b1.parts[h].next != NEXT_NONE {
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

/// Backward tracking over forward results (`frames` = `first..=last` as
/// [`track_forward`] left them), optv's `Tracker.full_backward()` / liboptv's
/// `trackback_c`. Returns the summary and the frames rewritten (liboptv writes
/// `first..last-1`, never `last`).
pub fn track_backward(
    tr: &Tracker,
    frames: &mut [FrameData],
) -> Result<(TrackSummary, std::ops::RangeInclusive<i32>)> {
    check_frames(tr, frames)?;
    let first = frames[0].frame;
    let last = first + frames.len() as i32 - 1;
    let mut ring = Ring::new(TR_BUFSPACE, tr.cpar.num_cams);
    for step in (last - TR_BUFSPACE as i32 + 1..=last).rev() {
        read_at_end(tr, &mut ring, frames, step, true);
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
        write_from_start(&ring, frames, step);
        if step > first + 2 {
            read_at_end(tr, &mut ring, frames, step - 3, true);
        }
        step -= 1;
    }
    ring.next();
    write_from_start(&ring, frames, step);
    Ok((summary, step.max(first)..=last - 1))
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
    for h in 0..b1.len() {
        let (x1, next) = {
            let p = &b1.parts[h];
            if p.next < 0 || p.prev != PREV_NONE {
                continue;
            }
            (p.x, p.next)
        };
        b1.parts[h].decis.clear();
        b1.parts[h].linkdecis.clear();
        let x0 = b0.x(next);
        let x2 = search_volume_center_moving(x0, x1);
        let proj2 = tr.project(x2);
        let w = tr.sorted_candidates(x2, &proj2, &proj2, &b2);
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
        if tpar.add && links.is_empty() {
            let np = tr.assess_new_position(x2, &b2);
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
            sort_links(&mut p.decis, &mut p.linkdecis);
        }
    }
    let mut count1 = 0;
    let mut num_added = 0;
    for h in 0..n1 {
        if b1.parts[h].inlist() > 0 {
            let l0 = b1.parts[h].linkdecis[0];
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
    p.finaldecis = p.decis[0];
    p.prev = l0;
    if let Some(r) = b2.part_mut(l0) {
        r.next = h as i32;
    }
}
