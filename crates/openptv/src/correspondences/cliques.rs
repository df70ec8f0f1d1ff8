//! Clique search and greedy selection (liboptv's `four_camera_matching`,
//! `three_camera_matching`, `consistent_pair_matching` and `take_best_candidates`).
//!
//! Enumeration order, which decides the order of equal scores after liboptv's non-stable
//! sort, is liboptv's: for cliques of size `k`, base camera `c0` ascending, then its targets
//! (x-sorted index) ascending, then recursively the next camera ascending and that camera's
//! candidates in the base target's pair list in list order, each checked for consistency with
//! the members already chosen (the candidate must appear in the pair list of every earlier
//! non-base member). For `k = 4` of 4 cameras this is liboptv's `(j, k, l)` loop order, for
//! `k = 3` its `(i1, i, i2, j, i3, k)` order. Pairs: camera pair, then target.

use rayon::prelude::*;

use super::sort::sort_desc_by_corr;
use super::PairList;

/// Candidate or accepted cliques of one stage, flat: `p[k * n .. (k + 1) * n]` per clique
/// (index into that camera's flat coordinates, -1 for none).
#[derive(Debug, Clone, Default)]
struct Tuples {
    p: Vec<i32>,
    corr: Vec<f64>,
    /// Per clique: the sum of its pair distances (for the score's error bound).
    sd: Vec<f64>,
    /// A `corrmin` decision was within the score's error bound.
    doubt: bool,
}

impl Tuples {
    fn clear(&mut self) {
        self.p.clear();
        self.corr.clear();
        self.sd.clear();
        self.doubt = false;
    }

    /// Appends `t`'s cliques (and its doubt) to these. When these are empty the buffers are
    /// swapped instead of copied (`t` is left with the old, cleared ones): the same result.
    fn append(&mut self, t: &mut Tuples) {
        self.doubt |= t.doubt;
        if self.p.is_empty() && self.corr.is_empty() && self.sd.is_empty() {
            std::mem::swap(&mut self.p, &mut t.p);
            std::mem::swap(&mut self.corr, &mut t.corr);
            std::mem::swap(&mut self.sd, &mut t.sd);
            t.clear();
        } else {
            self.p.extend_from_slice(&t.p);
            self.corr.extend_from_slice(&t.corr);
            self.sd.extend_from_slice(&t.sd);
        }
    }
}

/// Reusable buffers of a [`Selection`] (kept between frames by the caller).
#[derive(Debug, Default)]
pub(crate) struct Buffers {
    /// The candidate cliques of the current stage.
    cand: Tuples,
    /// Per parallel chunk of base targets: its cliques and its mask-search state.
    parts: Vec<(Tuples, MaskState)>,
    /// [`Selection::take_best`]'s order and sort scratch.
    order: Vec<u32>,
    sort: super::sort::SortScratch,
    is_exact: Vec<bool>,
    doubtful: Vec<usize>,
    /// [`Selection::take_rounds`]'s cliques still alive, the round's chunk, sort scratch.
    alive: Vec<(u64, u32)>,
    chunk: Vec<(u64, u32)>,
    tmp: Vec<(u64, u32)>,
    counts: Vec<u32>,
}

/// Bound on the difference between a clique score `corr = sc / sd` (`npairs` pair terms,
/// each distance within `dist_err` mm of the exact one, the correlations exact) and the
/// exact score; infinite when `sd` is not well above the distances' error. Both sums of
/// `npairs` non-negative terms round by at most `npairs eps sd` each, the division by
/// `eps`; `|sc / sd - sc / sd'| <= |corr| E / (sd - E)` for `|sd - sd'| <= E`.
#[inline]
fn score_bound(corr: f64, sd: f64, npairs: usize, dist_err: f64) -> f64 {
    let e = npairs as f64 * (dist_err + 4.0 * f64::EPSILON * sd);
    if sd.partial_cmp(&(2.0 * e)) != Some(std::cmp::Ordering::Greater) {
        return f64::INFINITY;
    }
    1.01 * corr.abs() * (e / (sd - e) + 4.0 * f64::EPSILON)
}

/// Whether the `corrmin` test of a score with error bound `dist_err` on its distances is
/// certain (a NaN score passes in both; an infinite one has an infinite bound).
///
/// Most scores are far from `corrmin` (on test_cavity by orders of magnitude): those are
/// settled without [`score_bound`]'s division. With `e` as there, `sd > 4 e` gives
/// `e / (sd - e) < 1 / 3` (rounded: `< 0.34`), so the bound is below
/// `1.01 |corr| (0.34 + 4 eps) < 0.5 |corr|`, and `|corr - corrmin| > 0.5 |corr|` then
/// passes the full test as well: the outcome is always the full test's.
#[inline]
fn corrmin_certain(corr: f64, sd: f64, npairs: usize, dist_err: f64, corrmin: f64) -> bool {
    if dist_err == 0.0 || corr.is_nan() {
        return true;
    }
    let diff = (corr - corrmin).abs();
    let e = npairs as f64 * (dist_err + 4.0 * f64::EPSILON * sd);
    (sd > 4.0 * e && diff > 0.5 * corr.abs()) || diff > score_bound(corr, sd, npairs, dist_err)
}

/// The form of [`corrmin_certain`] before its shortcut (the reference in tests).
#[cfg(test)]
fn corrmin_certain_reference(
    corr: f64,
    sd: f64,
    npairs: usize,
    dist_err: f64,
    corrmin: f64,
) -> bool {
    dist_err == 0.0
        || corr.is_nan()
        || (corr - corrmin).abs() > score_bound(corr, sd, npairs, dist_err)
}

/// An accepted clique.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Accepted {
    pub p: Vec<i32>,
    pub corr: f64,
}

/// The exact distance of a pair-list entry: `(c1, i, c2, j)` -> mm (NaN if unknown).
pub(crate) type ExactDist<'a> = &'a (dyn Fn(usize, usize, usize, usize) -> f64 + Sync);

/// State of the selection over the stages of one frame.
#[derive(Debug)]
pub(crate) struct Selection {
    n: usize,
    num_targets: Vec<usize>,
    /// Per camera and flat index: the target is used by an accepted clique; one more
    /// entry per camera (index `num_targets[cam]`, always `false`) for "no member", so that
    /// `take_best`'s clash test reads without branching.
    used: Vec<Vec<bool>>,
    max_cliques: Option<usize>,
    /// Bound (mm) on every pair distance's difference from the exact one (0: exact lists).
    pub dist_err: f64,
    /// A score decision (`corrmin`, or the order of two scores) was within its bound: the
    /// result may differ from the exact lists' and must be redone from them.
    pub doubt: bool,
    /// Scores recomputed from exact distances to settle their order.
    pub exact_scores: usize,
    /// Use [`MaskSearch`] where it applies (default); `false`: always [`Search`] (tests).
    pub use_masks: bool,
    /// Use [`Selection::take_rounds`] where it applies (default); `false`: always the full
    /// sort (tests).
    pub use_rounds: bool,
    /// Stages decided by [`Selection::take_rounds`], and stages it left to the full sort
    /// after starting (a tie or an uncertain order).
    pub rounds_stages: usize,
    pub rounds_undecided: usize,
    pub accepted: Vec<Accepted>,
    /// Accepted cliques per stage, largest size first (sizes `n` down to 2).
    pub counts: Vec<usize>,
    pub truncated_stages: usize,
    bufs: Buffers,
}

#[inline]
fn pair_index(n: usize, a: usize, b: usize) -> usize {
    a * (2 * n - a - 1) / 2 + (b - a - 1)
}

impl Selection {
    #[cfg(test)]
    pub fn new(n: usize, num_targets: &[usize], max_cliques: Option<usize>) -> Selection {
        Self::with_buffers(n, num_targets, max_cliques, Buffers::default())
    }

    /// [`Selection::new`] reusing `bufs` (from [`Selection::into_buffers`]).
    pub fn with_buffers(
        n: usize,
        num_targets: &[usize],
        max_cliques: Option<usize>,
        bufs: Buffers,
    ) -> Selection {
        Selection {
            bufs,
            n,
            num_targets: num_targets.to_vec(),
            used: num_targets.iter().map(|&k| vec![false; k + 1]).collect(),
            max_cliques,
            dist_err: 0.0,
            doubt: false,
            exact_scores: 0,
            use_masks: true,
            use_rounds: true,
            rounds_stages: 0,
            rounds_undecided: 0,
            accepted: Vec::new(),
            counts: vec![0; n.saturating_sub(1)],
            truncated_stages: 0,
        }
    }

    /// The buffers, for the next [`Selection::with_buffers`].
    pub fn into_buffers(self) -> Buffers {
        self.bufs
    }

    /// All stages: `n`-cliques (when `n >= 3`), then unless `all_cam` the smaller cliques
    /// down to 3 and the unambiguous pairs; for `n == 2` only the pairs (unless `all_cam`).
    #[cfg(test)]
    pub fn run(&mut self, lists: &[PairList], corrmin: f64, all_cam: bool) {
        self.run_with(lists, corrmin, all_cam, None);
    }

    /// [`Selection::run`]; with inexact distances, `exact(c1, i, c2, j)` gives the exact
    /// distance of the pair-list entry `j` of target `i` of camera `c1` in camera `c2`
    /// (NaN if it cannot), used to settle doubtful score orders (see `take_best`).
    pub fn run_with(
        &mut self,
        lists: &[PairList],
        corrmin: f64,
        all_cam: bool,
        exact: Option<ExactDist>,
    ) {
        let n = self.n;
        for k in (3..=n).rev() {
            if (k == n || !all_cam) && !self.doubt {
                self.cliques_of_size(lists, k, corrmin);
                self.counts[n - k] = self.take_best(k, lists, exact);
            }
        }
        if n >= 2 && !all_cam && !self.doubt {
            self.pairs(lists, corrmin);
            self.counts[n - 2] = self.take_best(2, lists, exact);
        }
    }

    /// The exact score of clique `p` (pair terms in lexicographic camera order, as
    /// [`Search::emit`]), the distances from `exact`.
    fn exact_score(&self, p: &[i32], lists: &[PairList], exact: ExactDist) -> f64 {
        let n = self.n;
        let (mut sc, mut sd) = (0.0, 0.0);
        let mut first = true;
        for a in 0..n {
            for b in a + 1..n {
                if p[a] < 0 || p[b] < 0 {
                    continue;
                }
                let (i, j) = (p[a] as usize, p[b] as usize);
                let list = &lists[pair_index(n, a, b)];
                let Some(pos) = list.find(i, j) else {
                    return f64::NAN;
                };
                let c = list.of(i)[pos].corr;
                let d = exact(a, i, b, j);
                if first {
                    (sc, sd) = (c, d);
                    first = false;
                } else {
                    sc += c;
                    sd += d;
                }
            }
        }
        sc / sd
    }

    /// Cuts the candidate cliques at the clique limit.
    fn limit(&mut self) {
        let t = &mut self.bufs.cand;
        if let Some(max) = self.max_cliques {
            if t.corr.len() >= max {
                self.truncated_stages += 1;
                t.corr.truncate(max);
                t.sd.truncate(max);
                t.p.truncate(max * self.n);
            }
        }
    }

    /// Candidate cliques of exactly `k >= 3` cameras with score `> corrmin` (NaN passes),
    /// using only targets not yet used, into `bufs.cand`.
    fn cliques_of_size(&mut self, lists: &[PairList], k: usize, corrmin: f64) {
        /// Base targets between checks of the clique limit: liboptv stops enumerating when
        /// its scratch array is full, so we stop after the first block that reaches the
        /// limit instead of enumerating everything and truncating.
        const BLOCK: usize = 2048;
        /// Base targets per parallel task (one reused search state each).
        const CHUNK: usize = 64;
        let n = self.n;
        let mut all = std::mem::take(&mut self.bufs.cand);
        all.clear();
        let mut parts = std::mem::take(&mut self.bufs.parts);
        'cams: for c0 in 0..=(n - k) {
            let num = self.num_targets[c0];
            for b0 in (0..num).step_by(BLOCK) {
                let b1 = (b0 + BLOCK).min(num);
                let nchunks = (b1 - b0).div_ceil(CHUNK);
                if parts.len() < nchunks {
                    parts.resize_with(nchunks, Default::default);
                }
                parts[..nchunks]
                    .par_iter_mut()
                    .enumerate()
                    .for_each(|(ch, (out, state))| {
                        out.clear();
                        let mut m = MaskSearch::new(
                            n,
                            k,
                            c0,
                            lists,
                            &self.used,
                            &self.num_targets,
                            std::mem::take(state),
                        );
                        m.dist_err = self.dist_err;
                        let mut s = Search {
                            n,
                            k,
                            lists,
                            used: &self.used,
                            corrmin,
                            dist_err: self.dist_err,
                            cams: Vec::new(),
                            pts: Vec::new(),
                            terms: Vec::new(),
                            out,
                        };
                        let first = b0 + ch * CHUNK;
                        for i in first..(first + CHUNK).min(b1) {
                            if self.used[c0][i] {
                                continue;
                            }
                            if !(self.use_masks && m.run(i, corrmin, s.out)) {
                                if s.terms.is_empty() {
                                    s.terms = vec![(0.0, 0.0); k * k];
                                }
                                s.cams.clear();
                                s.pts.clear();
                                s.cams.push(c0);
                                s.pts.push(i);
                                s.extend(c0);
                            }
                        }
                        *state = m.into_state();
                    });
                for (t, _) in &mut parts[..nchunks] {
                    all.append(t);
                }
                if let Some(max) = self.max_cliques {
                    if all.corr.len() >= max {
                        break 'cams;
                    }
                }
            }
        }
        self.bufs.parts = parts;
        self.bufs.cand = all;
        self.limit();
    }

    /// Unambiguous pairs: a target whose pair list holds exactly one candidate, both unused,
    /// score `corr / dist > corrmin` (NaN passes).
    fn pairs(&mut self, lists: &[PairList], corrmin: f64) {
        let n = self.n;
        let mut t = std::mem::take(&mut self.bufs.cand);
        t.clear();
        for c1 in 0..n {
            for c2 in c1 + 1..n {
                let list = &lists[pair_index(n, c1, c2)];
                for i in 0..self.num_targets[c1] {
                    if self.used[c1][i] {
                        continue;
                    }
                    let [c] = list.of(i) else { continue };
                    if self.used[c2][c.index as usize] {
                        continue;
                    }
                    let corr = c.corr / c.dist;
                    t.doubt |= !corrmin_certain(corr, c.dist, 1, self.dist_err, corrmin);
                    if corr <= corrmin {
                        continue;
                    }
                    let base = t.p.len();
                    t.p.resize(base + n, -1);
                    t.p[base + c1] = i as i32;
                    t.p[base + c2] = c.index as i32;
                    t.corr.push(corr);
                    t.sd.push(c.dist);
                }
            }
        }
        self.bufs.cand = t;
        self.limit();
    }

    /// liboptv's greedy step for one clique `p` (flat indices per camera, -1: none) of score
    /// `corr`: taken (its targets marked used) unless a member is already used; whether taken.
    #[inline]
    fn take_unless_clash(&mut self, p: &[i32], corr: f64) -> bool {
        if clashes(&self.used, p) {
            return false;
        }
        for (cam, &q) in p.iter().enumerate() {
            if q >= 0 {
                self.used[cam][q as usize] = true;
            }
        }
        self.accepted.push(Accepted {
            p: p.to_vec(),
            corr,
        });
        true
    }

    /// liboptv's `take_best_candidates`: sort by descending score (its quicksort), take each
    /// clique none of whose targets is used yet, and mark its targets. Returns the count.
    ///
    /// With inexact distances (`dist_err > 0`) the order must be certain: no NaN score and
    /// consecutive scores farther apart than their bounds (then the exact scores are
    /// distinct and in the same order, and the exact sort gives the same permutation);
    /// otherwise (or after a doubtful `corrmin` test) `doubt` is set.
    ///
    /// Doubtful neighbours are settled once with `exact`: their scores are replaced by the
    /// exact ones (bound 0) and the order is sorted and checked again.
    fn take_best(&mut self, k: usize, lists: &[PairList], exact: Option<ExactDist>) -> usize {
        if let Some(taken) = self.take_rounds(k, lists, exact) {
            return taken;
        }
        let n = self.n;
        let mut t = std::mem::take(&mut self.bufs.cand);
        let mut order = std::mem::take(&mut self.bufs.order);
        order.clear();
        order.extend(0..t.corr.len() as u32);
        sort_desc_by_corr(&mut order, &t.corr, &mut self.bufs.sort);
        self.doubt |= t.doubt;
        if self.dist_err > 0.0 && !self.doubt {
            let npairs = k * (k - 1) / 2;
            let mut is_exact = std::mem::take(&mut self.bufs.is_exact);
            is_exact.clear();
            is_exact.resize(t.corr.len(), false);
            let mut doubtful = std::mem::take(&mut self.bufs.doubtful);
            for pass in 0..2 {
                let bound = |i: usize| {
                    if is_exact[i] {
                        0.0
                    } else {
                        score_bound(t.corr[i], t.sd[i], npairs, self.dist_err)
                    }
                };
                doubtful.clear();
                let mut prev: Option<(usize, f64, f64)> = None;
                for &i in &order {
                    let i = i as usize;
                    let (c, e) = (t.corr[i], bound(i));
                    if c.is_nan() {
                        doubtful.push(i);
                    }
                    if let Some((pi, pc, pe)) = prev {
                        if (pc - c).partial_cmp(&(pe + e)) != Some(std::cmp::Ordering::Greater) {
                            doubtful.push(pi);
                            doubtful.push(i);
                        }
                    }
                    prev = Some((i, c, e));
                }
                if doubtful.is_empty() {
                    break;
                }
                let (Some(exact), 0) = (exact, pass) else {
                    self.doubt = true;
                    break;
                };
                self.exact_scores += doubtful.len();
                for &i in &doubtful {
                    if !is_exact[i] {
                        t.corr[i] = self.exact_score(&t.p[i * n..(i + 1) * n], lists, exact);
                        is_exact[i] = true;
                    }
                }
                for (o, i) in order.iter_mut().zip(0u32..) {
                    *o = i;
                }
                sort_desc_by_corr(&mut order, &t.corr, &mut self.bufs.sort);
            }
            self.bufs.is_exact = is_exact;
            self.bufs.doubtful = doubtful;
        }
        let mut taken = 0;
        for &k in &order {
            let p = &t.p[k as usize * n..(k as usize + 1) * n];
            taken += self.take_unless_clash(p, t.corr[k as usize]) as usize;
        }
        self.bufs.cand = t;
        self.bufs.order = order;
        taken
    }

    /// [`Selection::take_best`] without sorting the cliques that cannot be taken: `Some`
    /// with the same accepted cliques, in the same order, or `None` (nothing changed) when
    /// it cannot tell (then the full sort decides).
    ///
    /// In rounds: the [`ROUND`] (or an eighth of the alive, if more) best alive cliques are
    /// selected (`select_nth_unstable`), sorted and taken greedily; then every alive clique
    /// that clashes with a taken one is dropped unsorted. A dropped clique `B` clashes with
    /// a taken `A` of strictly higher score, so `A` precedes `B` in any descending order
    /// and `B` is rejected wherever liboptv's sort puts it; the cliques not dropped are
    /// taken or rejected in their sorted order, as in the full greedy pass. This holds for
    /// liboptv's tie order too provided no two considered (not dropped) cliques tie: so
    /// every consecutive pair of a round's sorted chunk and the chunk's last against the
    /// best of the rest must be strictly ordered (else `None`; -0.0 and +0.0 tie).
    ///
    /// With inexact distances (`dist_err > 0`) these orders must also be certain, as in
    /// `take_best`: consecutive chunk scores farther apart than the sum of their
    /// [`score_bound`]s, and the chunk's last `c` against the best rest score `r`: `c - r >
    /// e_c + r rel`, where `rel` is twice `score_bound(1, sd_min)` (`sd_min` the smallest
    /// distance sum of the stage): the bound is proportional to the score and decreases
    /// with `sd` (`e / (sd - e)` with `e = a + b sd` has derivative `-a / (..)^2`), the
    /// factor 2 covering the roundings; every score being positive (else `None`), each
    /// rest score `s <= r` has bound `<= r rel`. Then the exact scores order the considered
    /// cliques and each (taken, dropped) pair alike, so the exact greedy pass takes the same
    /// cliques. A round's doubtful scores are replaced once by the exact ones (as in
    /// `take_best`; bound 0) and the round sorted and checked again; any doubt left (or a
    /// NaN, a tie, a score `<= 0`) gives `None` and `take_best`'s full check, which may then
    /// start from some exact scores (each within the bound it assumes, so its reasoning
    /// holds). The cliques of a stage are usually ordered with certainty: on test_cavity
    /// every stage of 5 frames (22-27 k quadruplets, 7 k triplets) is decided in 2-3
    /// rounds, each frame taking ~500 quadruplets and ~450 triplets.
    fn take_rounds(
        &mut self,
        k: usize,
        lists: &[PairList],
        exact: Option<ExactDist>,
    ) -> Option<usize> {
        let len = self.bufs.cand.corr.len();
        if !self.use_rounds || len < ROUNDS_MIN || self.doubt || self.bufs.cand.doubt {
            return None;
        }
        let n = self.n;
        let npairs = k * (k - 1) / 2;
        let dist_err = self.dist_err;
        let mut t = std::mem::take(&mut self.bufs.cand);
        let mut positive = true;
        let mut sd_min = f64::INFINITY;
        for (&c, &s) in t.corr.iter().zip(&t.sd) {
            positive &= c > 0.0;
            sd_min = sd_min.min(s);
        }
        let rel = if dist_err > 0.0 {
            2.0 * score_bound(1.0, sd_min, npairs, dist_err)
        } else {
            0.0
        };
        if !positive || !rel.is_finite() {
            self.bufs.cand = t;
            return None;
        }
        let bound = |t: &Tuples, is_exact: &[bool], i: usize| {
            if dist_err > 0.0 && !is_exact[i] {
                score_bound(t.corr[i], t.sd[i], npairs, dist_err)
            } else {
                0.0
            }
        };
        let mut is_exact = std::mem::take(&mut self.bufs.is_exact);
        is_exact.clear();
        is_exact.resize(len, false);
        let mut doubtful = std::mem::take(&mut self.bufs.doubtful);
        let mut alive = std::mem::take(&mut self.bufs.alive);
        let mut chunk = std::mem::take(&mut self.bufs.chunk);
        alive.clear();
        alive.extend(
            t.corr
                .iter()
                .zip(0u32..)
                .map(|(&c, i)| (super::sort::desc_key(c), i)),
        );
        let stage_start = self.accepted.len();
        let mut certain = true;
        'rounds: while !alive.is_empty() {
            let kk = ROUND.max(alive.len() / 8).min(alive.len());
            if kk < alive.len() {
                alive.select_nth_unstable_by_key(kk, |e| e.0);
            }
            chunk.clear();
            chunk.extend_from_slice(&alive[..kk]);
            super::sort::bucket_sort(&mut chunk, &mut self.bufs.tmp, &mut self.bufs.counts);
            let rest_best = alive.get(kk).map(|e| t.corr[e.1 as usize]);
            let mut settled = false;
            loop {
                doubtful.clear();
                let mut prev: Option<(usize, f64, f64)> = None;
                for &(_, i) in chunk.iter() {
                    let i = i as usize;
                    let (c, e) = (t.corr[i], bound(&t, &is_exact, i));
                    if let Some((pi, pc, pe)) = prev {
                        if (pc - c).partial_cmp(&(pe + e)) != Some(std::cmp::Ordering::Greater) {
                            doubtful.push(pi);
                            doubtful.push(i);
                        }
                    }
                    prev = Some((i, c, e));
                }
                if let (Some((pi, pc, pe)), Some(r)) = (prev, rest_best) {
                    if (pc - r).partial_cmp(&(pe + r * rel)) != Some(std::cmp::Ordering::Greater) {
                        doubtful.push(pi);
                    }
                }
                if doubtful.is_empty() {
                    break;
                }
                // As `take_best`: the doubtful scores replaced once by the exact ones.
                let (Some(exact), false) = (exact, settled) else {
                    certain = false;
                    break 'rounds;
                };
                settled = true;
                for &i in &doubtful {
                    if !is_exact[i] {
                        t.corr[i] = self.exact_score(&t.p[i * n..(i + 1) * n], lists, exact);
                        is_exact[i] = true;
                        self.exact_scores += 1;
                    }
                }
                for e in chunk.iter_mut() {
                    e.0 = super::sort::desc_key(t.corr[e.1 as usize]);
                }
                super::sort::bucket_sort(&mut chunk, &mut self.bufs.tmp, &mut self.bufs.counts);
            }
            for &(_, i) in chunk.iter() {
                let p = &t.p[i as usize * n..(i as usize + 1) * n];
                self.take_unless_clash(p, t.corr[i as usize]);
            }
            let mut w = 0;
            for r in kk..alive.len() {
                let e = alive[r];
                let i = e.1 as usize;
                alive[w] = e;
                w += !clashes(&self.used, &t.p[i * n..(i + 1) * n]) as usize;
            }
            alive.truncate(w);
        }
        let result = if certain {
            self.rounds_stages += 1;
            Some(self.accepted.len() - stage_start)
        } else {
            self.rounds_undecided += 1;
            for a in self.accepted.drain(stage_start..) {
                for (cam, &q) in a.p.iter().enumerate() {
                    if q >= 0 {
                        self.used[cam][q as usize] = false;
                    }
                }
            }
            None
        };
        self.bufs.alive = alive;
        self.bufs.chunk = chunk;
        self.bufs.is_exact = is_exact;
        self.bufs.doubtful = doubtful;
        self.bufs.cand = t;
        result
    }
}

/// Candidate cliques of a stage below which [`Selection::take_best`] sorts them all.
const ROUNDS_MIN: usize = 2048;
/// Cliques sorted per round of [`Selection::take_rounds`] (at least).
const ROUND: usize = 1024;

/// Whether a member of clique `p` (flat indices per camera, -1: none) is used. Without
/// branches (which member clashes first is unpredictable): a member `q < 0` reads the
/// camera's always-false last entry (`q as u32` is above every index, clamped to it).
#[inline]
fn clashes(used: &[Vec<bool>], p: &[i32]) -> bool {
    let mut clash = false;
    for (used, &q) in used.iter().zip(p) {
        clash |= used[(q as u32 as usize).min(used.len() - 1)];
    }
    clash
}

/// Depth-first clique enumeration from one base target.
struct Search<'a> {
    n: usize,
    k: usize,
    lists: &'a [PairList],
    used: &'a [Vec<bool>],
    corrmin: f64,
    /// [`Selection::dist_err`].
    dist_err: f64,
    /// Cameras and flat indices of the members chosen so far (base first).
    cams: Vec<usize>,
    pts: Vec<usize>,
    /// `terms[a * k + b]` = (corr, dist) of the pair of members `a < b`.
    terms: Vec<(f64, f64)>,
    out: &'a mut Tuples,
}

impl Search<'_> {
    fn extend(&mut self, last_cam: usize) {
        let depth = self.cams.len();
        let (n, k) = (self.n, self.k);
        let (c0, i) = (self.cams[0], self.pts[0]);
        for c in last_cam + 1..=n - (k - depth) {
            let base_list = &self.lists[pair_index(n, c0, c)];
            'cand: for cand in base_list.of(i) {
                let p = cand.index as usize;
                if self.used[c][p] {
                    continue;
                }
                self.terms[depth] = (cand.corr, cand.dist);
                for a in 1..depth {
                    let list = &self.lists[pair_index(n, self.cams[a], c)];
                    let Some(pos) = list.find(self.pts[a], p) else {
                        continue 'cand;
                    };
                    let e = &list.of(self.pts[a])[pos];
                    self.terms[a * k + depth] = (e.corr, e.dist);
                }
                self.cams.push(c);
                self.pts.push(p);
                if depth + 1 == k {
                    self.emit();
                } else {
                    self.extend(c);
                }
                self.cams.pop();
                self.pts.pop();
            }
        }
    }

    /// Scores the complete clique (pair terms summed in lexicographic order) and keeps it.
    fn emit(&mut self) {
        let k = self.k;
        let (sc, sd) = sum_terms(
            (0..k).flat_map(|a| (a + 1..k).map(move |b| (a, b))),
            |a, b| self.terms[a * k + b],
        );
        let corr = sc / sd;
        let npairs = k * (k - 1) / 2;
        self.out.doubt |= !corrmin_certain(corr, sd, npairs, self.dist_err, self.corrmin);
        if corr <= self.corrmin {
            return;
        }
        self.out.sd.push(sd);
        let base = self.out.p.len();
        self.out.p.resize(base + self.n, -1);
        for (&c, &p) in self.cams.iter().zip(&self.pts) {
            self.out.p[base + c] = p as i32;
        }
        self.out.corr.push(corr);
    }
}

/// Largest base-list length handled by [`MaskSearch`] (one bit per candidate).
const MASK_BITS: usize = 64;
/// Entries per row of [`MaskSearch::terms`]: slot 0 takes the writes of the candidates
/// not in the base list (never read), slot `j + 1` base-list position `j`.
const TERM_STRIDE: usize = MASK_BITS + 1;

/// The same enumeration as [`Search`] from one base target, with the consistency tests
/// hoisted: for every later camera the candidates of the base's pair list still allowed
/// (unused, and in the pair list of every member chosen so far) are a bit mask over the
/// base list's positions, narrowed once per chosen member. Iterating the set bits in
/// ascending order visits them in base-list order, so the cliques, their pair terms and
/// their order are [`Search`]'s. Handles base lists of at most [`MASK_BITS`] candidates
/// ([`MaskSearch::run`] returns `false` otherwise and [`Search`] is used).
struct MaskSearch<'a> {
    n: usize,
    k: usize,
    c0: usize,
    lists: &'a [PairList],
    used: &'a [Vec<bool>],
    /// Per camera and flat index: position + 1 in the current base list (0: not in it).
    pos: Vec<Vec<u8>>,
    /// Per camera: the current base list (candidates of `(c0, c)` of the base target).
    base: Vec<&'a [super::Candidate]>,
    /// `masks[d * n + c]`: allowed base-list positions of camera `c` after `d` members.
    masks: Vec<u64>,
    /// `terms[(d * n + c) * TERM_STRIDE + j + 1]`: where the (corr, dist) of the pair
    /// (member `d`, camera `c`'s base candidate `j`) is: its position in the `cands` of the
    /// pair list of (member `d`'s camera, `c`); valid where the bit is set in `masks[(d +
    /// 1) * n + c]`. (Positions, not the terms: the narrowing then reads only the lists'
    /// `idx`, not their 24-byte candidates, most of which are not in the base list.)
    terms: Vec<u32>,
    /// Camera and base-list position of each member chosen after the base.
    chosen: Vec<(usize, usize)>,
    /// The base target (flat index in camera `c0`).
    base_target: usize,
    /// [`Selection::dist_err`].
    dist_err: f64,
}

/// The owned buffers of a [`MaskSearch`], reused between searches.
#[derive(Debug, Default)]
pub(crate) struct MaskState {
    pos: Vec<Vec<u8>>,
    masks: Vec<u64>,
    terms: Vec<u32>,
    chosen: Vec<(usize, usize)>,
}

impl<'a> MaskSearch<'a> {
    /// A search over `lists` with the buffers of `state` (see [`MaskSearch::into_state`]).
    fn new(
        n: usize,
        k: usize,
        c0: usize,
        lists: &'a [PairList],
        used: &'a [Vec<bool>],
        num_targets: &[usize],
        state: MaskState,
    ) -> MaskSearch<'a> {
        let MaskState {
            mut pos,
            mut masks,
            mut terms,
            mut chosen,
        } = state;
        pos.resize_with(n, Vec::new);
        for (c, p) in pos.iter_mut().enumerate() {
            // All zero: `run` resets the entries it sets.
            p.clear();
            if c > c0 {
                p.resize(num_targets[c], 0);
            }
        }
        masks.clear();
        masks.resize((k + 1) * n, 0);
        // Entries are read only where written first (see `terms`).
        terms.resize(k * n * TERM_STRIDE, 0);
        chosen.clear();
        MaskSearch {
            n,
            k,
            c0,
            lists,
            used,
            pos,
            base: vec![&[]; n],
            masks,
            terms,
            chosen,
            base_target: 0,
            dist_err: 0.0,
        }
    }

    /// The buffers, for the next [`MaskSearch::new`].
    fn into_state(self) -> MaskState {
        MaskState {
            pos: self.pos,
            masks: self.masks,
            terms: self.terms,
            chosen: self.chosen,
        }
    }

    /// Enumerates the cliques of base target `i` of camera `c0` into `out`; `false` (nothing
    /// done) when a base list is longer than [`MASK_BITS`].
    fn run(&mut self, i: usize, corrmin: f64, out: &mut Tuples) -> bool {
        let (n, c0) = (self.n, self.c0);
        for c in c0 + 1..n {
            let list = self.lists[pair_index(n, c0, c)].of(i);
            if list.len() > MASK_BITS {
                return false;
            }
            self.base[c] = list;
        }
        for c in c0 + 1..n {
            let mut m = 0u64;
            for (j, cand) in self.base[c].iter().enumerate() {
                self.pos[c][cand.index as usize] = j as u8 + 1;
                m |= ((!self.used[c][cand.index as usize]) as u64) << j;
            }
            self.masks[n + c] = m;
        }
        self.chosen.clear();
        self.base_target = i;
        self.extend(1, c0, corrmin, out);
        for c in c0 + 1..n {
            for cand in self.base[c] {
                self.pos[c][cand.index as usize] = 0;
            }
        }
        true
    }

    /// Chooses member `depth` (members `0..depth` are chosen, the last at `last_cam`).
    fn extend(&mut self, depth: usize, last_cam: usize, corrmin: f64, out: &mut Tuples) {
        let (n, k) = (self.n, self.k);
        for c in last_cam + 1..=n - (k - depth) {
            let mut bits = self.masks[depth * n + c];
            while bits != 0 {
                let j = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                self.chosen.push((c, j));
                if depth + 1 == k {
                    self.emit(corrmin, out);
                } else {
                    let p = self.base[c][j].index as usize;
                    // The cameras the next member can come from first: when none has a
                    // candidate left, the later cameras' masks are not needed.
                    let next_last = n - (k - depth - 1);
                    let mut any = false;
                    for c2 in c + 1..n {
                        if c2 > next_last && !any {
                            break;
                        }
                        let prev = self.masks[depth * n + c2];
                        let mut m = 0u64;
                        if prev != 0 {
                            let t = (depth * n + c2) * TERM_STRIDE;
                            // The indices are contiguous (`idx`); a candidate's terms are
                            // read only when it is in the base list. Without branches (in
                            // the base list or not is unpredictable): a candidate not in it
                            // (`q == 0`) writes the unread slot 0 and sets no bit.
                            let list = &self.lists[pair_index(n, c, c2)];
                            let (lo, hi) = (list.start[p], list.start[p + 1]);
                            let pos = self.pos[c2].as_slice();
                            let terms = &mut self.terms[t..t + TERM_STRIDE];
                            for (&j, e) in list.idx[lo..hi].iter().zip(lo as u32..) {
                                let q = pos[j as usize] as usize;
                                m |= ((q != 0) as u64) << (q.wrapping_sub(1) & (MASK_BITS - 1));
                                terms[q] = e;
                            }
                            m &= prev;
                        }
                        if c2 <= next_last {
                            any |= m != 0;
                        }
                        self.masks[(depth + 1) * n + c2] = m;
                    }
                    if any {
                        self.extend(depth + 1, c, corrmin, out);
                    }
                }
                self.chosen.pop();
            }
        }
    }

    /// [`Search::emit`]: the pair terms summed in lexicographic member order.
    fn emit(&self, corrmin: f64, out: &mut Tuples) {
        let (n, k) = (self.n, self.k);
        // [`sum_terms`] over the member pairs in lexicographic order, unrolled: the base's
        // pairs (their terms in the base lists) start the sums, then the later members'.
        let base = |b: usize| {
            let (cb, jb) = self.chosen[b - 1];
            let e = &self.base[cb][jb];
            (e.corr, e.dist)
        };
        let (mut sc, mut sd) = base(1);
        for b in 2..k {
            let (c, d) = base(b);
            sc += c;
            sd += d;
        }
        for a in 1..k {
            let ca = self.chosen[a - 1].0;
            for &(cb, jb) in &self.chosen[a..k - 1] {
                let at = self.terms[(a * n + cb) * TERM_STRIDE + jb + 1] as usize;
                let e = &self.lists[pair_index(n, ca, cb)].cands[at];
                sc += e.corr;
                sd += e.dist;
            }
        }
        let corr = sc / sd;
        out.doubt |= !corrmin_certain(corr, sd, k * (k - 1) / 2, self.dist_err, corrmin);
        if corr <= corrmin {
            return;
        }
        out.sd.push(sd);
        let base = out.p.len();
        out.p.resize(base + n, -1);
        out.p[base + self.c0] = self.base_target as i32;
        for &(c, j) in &self.chosen {
            out.p[base + c] = self.base[c][j].index as i32;
        }
        out.corr.push(corr);
    }
}

/// liboptv's sums of a clique's pair correlations and pair distances, over the member
/// pairs `(a, b)` in the given (lexicographic) order: the first pair's terms start the sums
/// (not `0.0 +`, which would turn a `-0.0` term into `+0.0`), the others are added left to
/// right, so both sums are bit-equal to the C loop's.
#[inline]
fn sum_terms(
    pairs: impl Iterator<Item = (usize, usize)>,
    term: impl Fn(usize, usize) -> (f64, f64),
) -> (f64, f64) {
    let mut sums: Option<(f64, f64)> = None;
    for (a, b) in pairs {
        let (c, d) = term(a, b);
        sums = Some(match sums {
            None => (c, d),
            Some((sc, sd)) => (sc + c, sd + d),
        });
    }
    sums.unwrap_or((0.0, 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corrmin_shortcut_equals_the_full_test() {
        // Scores and distance sums over many magnitudes, including the boundary cases
        // (corr near corrmin, sd near the error, zero, negative, infinite), for 1, 3 and 6
        // pairs and distance errors from 0 to large.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut vals = vec![0.0, -0.0, f64::INFINITY, f64::NEG_INFINITY, 1e-300, 33.0];
        for _ in 0..400 {
            let m = (next() % 2000) as f64 / 2000.0 + 0.5;
            let ex = (next() % 40) as i32 - 20;
            let v = m * 10f64.powi(ex);
            vals.push(if next() % 4 == 0 { -v } else { v });
        }
        let (mut shortcut, mut total) = (0usize, 0usize);
        for &corrmin in &[33.0, 0.0, -1.0, 1e3] {
            for &dist_err in &[0.0, 1e-12, 1e-9, 1e-3, 1.0] {
                for npairs in [1, 3, 6] {
                    for (a, &corr) in vals.iter().enumerate() {
                        for &sd in vals.iter().skip(a % 7).step_by(7) {
                            for corr in [corr, corrmin + corr * 1e-12, corrmin * (1.0 + 1e-9)] {
                                let want =
                                    corrmin_certain_reference(corr, sd, npairs, dist_err, corrmin);
                                assert_eq!(
                                    corrmin_certain(corr, sd, npairs, dist_err, corrmin),
                                    want,
                                    "{corr} {sd} {npairs} {dist_err} {corrmin}"
                                );
                                let e = npairs as f64 * (dist_err + 4.0 * f64::EPSILON * sd);
                                shortcut += (dist_err > 0.0
                                    && sd > 4.0 * e
                                    && (corr - corrmin).abs() > 0.5 * corr.abs())
                                    as usize;
                                total += 1;
                            }
                        }
                    }
                }
            }
        }
        // The shortcut decides a good part of the cases (the test is not vacuous).
        assert!(
            shortcut > total / 10 && shortcut < total,
            "{shortcut} {total}"
        );
    }
}
