//! The building blocks of liboptv's tracker (`track.c`): search volume in image space,
//! nearest-target searches, candidate ranking by camera count, the motion criteria.
//!
//! Every function reproduces liboptv's arithmetic and comparison order (strict versus
//! non-strict tests, the bubble sorts, the f32 fitness) because the link decisions depend on
//! them bit for bit.

use crate::camera::Calibration;
use crate::params::{ControlParams, TrackParams};
use crate::projection::point_to_pixel;
use crate::target::Target;
use crate::vec3::{dot, norm, sub, Vec3};

/// liboptv's `MAX_CANDS`: nearest-neighbour candidates kept per camera.
pub const MAX_CANDS: usize = 4;
/// liboptv's `PT_UNUSED`: an empty candidate slot.
pub const PT_UNUSED: i32 = -999;
/// liboptv's `TR_UNUSED`: an unused `foundpix` / a target not used by a particle.
pub const TR_UNUSED: i32 = -1;
/// liboptv's `ADD_PART`: half-width (pixels) of the window searched for unused targets when
/// a particle is created.
pub const ADD_PART: f64 = 3.0;
/// liboptv's `TR_MAX_CAMS`.
pub const MAX_CAMS: usize = 4;

/// liboptv's `foundpix`: a particle of the searched frame seen by some cameras.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FoundPix {
    /// Particle index in the searched frame, or [`TR_UNUSED`].
    pub ftnr: i32,
    /// Number of cameras in which the particle's target lies in the search window.
    pub freq: i32,
    /// Per camera: 1 when the particle was found there.
    pub whichcam: [i32; MAX_CAMS],
}

impl Default for FoundPix {
    fn default() -> Self {
        FoundPix {
            ftnr: TR_UNUSED,
            freq: 0,
            whichcam: [0; MAX_CAMS],
        }
    }
}

/// A search rectangle in one camera: distances (pixels) from the centre to the left, right,
/// upper and lower border, liboptv's `searchquader` output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quader {
    /// Distance to the left border (`xl`), pixels.
    pub left: f64,
    /// Distance to the right border (`xr`), pixels.
    pub right: f64,
    /// Distance to the upper border (`yu`, smaller y), pixels.
    pub up: f64,
    /// Distance to the lower border (`yd`, larger y), pixels.
    pub down: f64,
}

/// liboptv's `pos3d_in_bounds`: every component strictly inside the velocity bounds.
pub fn pos3d_in_bounds(d: Vec3, tpar: &TrackParams) -> bool {
    tpar.dvxmin < d[0]
        && d[0] < tpar.dvxmax
        && tpar.dvymin < d[1]
        && d[1] < tpar.dvymax
        && tpar.dvzmin < d[2]
        && d[2] < tpar.dvzmax
}

/// liboptv's `search_volume_center_moving`: `2 curr - prev` (world mm).
pub fn search_volume_center_moving(prev: Vec3, curr: Vec3) -> Vec3 {
    [
        curr[0] * 2.0 - prev[0],
        curr[1] * 2.0 - prev[1],
        curr[2] * 2.0 - prev[2],
    ]
}

/// liboptv's `predict` (2D): `2 b - a`.
pub fn predict(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [2.0 * b[0] - a[0], 2.0 * b[1] - a[1]]
}

/// liboptv's `angle_acc`: the angle (gon) between `pred - start` and `cand - start`, and the
/// acceleration `|pred - cand|` (mm/frame^2). No clamping of the `acos` argument (a value
/// rounding above 1 gives NaN, which fails every criterion, as in liboptv).
pub fn angle_acc(start: Vec3, pred: Vec3, cand: Vec3) -> (f64, f64) {
    let v0 = sub(pred, start);
    let v1 = sub(cand, start);
    let acc = norm(sub(v0, v1));
    let angle = if v0[0] == -v1[0] && v0[1] == -v1[1] && v0[2] == -v1[2] {
        200.0
    } else if v0 == v1 {
        0.0
    } else {
        (200.0 / std::f64::consts::PI) * (dot(v0, v1) / norm(v0) / norm(v1)).acos()
    };
    (angle, acc)
}

/// The tracker's acceptance test: `(acc < dacc && angle < dangle) || acc < dacc/10`.
#[inline]
pub fn motion_ok(angle: f64, acc: f64, tpar: &TrackParams) -> bool {
    (acc < tpar.dacc && angle < tpar.dangle) || acc < tpar.dacc / 10.0
}

/// The 8 corners of the velocity box around `point` (world mm), in liboptv's order (corner
/// `k` takes the max bound in dimension `d` when bit `d` of `k` is set).
pub fn quader_corners(point: Vec3, tpar: &TrackParams) -> [Vec3; 8] {
    let mins = [tpar.dvxmin, tpar.dvymin, tpar.dvzmin];
    let maxes = [tpar.dvxmax, tpar.dvymax, tpar.dvzmax];
    let mut quader = [[0.0; 3]; 8];
    for (pt, q) in quader.iter_mut().enumerate() {
        for dim in 0..3 {
            q[dim] = point[dim]
                + if pt & (1 << dim) != 0 {
                    maxes[dim]
                } else {
                    mins[dim]
                };
        }
    }
    quader
}

/// `searchquader`'s rectangle from projected corners (pixels): min/max, clamped to the
/// image, as distances from `centre` (pixels). With a subset of the 8 corners the result
/// is a rectangle inside the full one (min over fewer values is larger, max smaller, and
/// the arithmetic is monotone), which [`candsearch_in_pix_inner`] uses.
pub fn quader_from_corners(
    corners: impl IntoIterator<Item = (f64, f64)>,
    centre: [f64; 2],
    cpar: &ControlParams,
) -> Quader {
    let imx = cpar.imx as f64;
    let imy = cpar.imy as f64;
    let (mut xr, mut xl, mut yd, mut yu) = (0.0, imx, 0.0, imy);
    for (cx, cy) in corners {
        if cx < xl {
            xl = cx;
        }
        if cy < yu {
            yu = cy;
        }
        if cx > xr {
            xr = cx;
        }
        if cy > yd {
            yd = cy;
        }
    }
    if xl < 0.0 {
        xl = 0.0;
    }
    if yu < 0.0 {
        yu = 0.0;
    }
    if xr > imx {
        xr = imx;
    }
    if yd > imy {
        yd = imy;
    }
    Quader {
        right: xr - centre[0],
        left: centre[0] - xl,
        down: yd - centre[1],
        up: centre[1] - yu,
    }
}

/// liboptv's `searchquader`: per camera, the image-space rectangle covering the projections
/// of the 8 corners of the velocity box around `point` (world mm), clamped to the image,
/// as distances from the projected centre (pixels; negative when the centre projects
/// outside the image). `centre[cam]` must be `point_to_pixel(point)` (passed in because the
/// tracker has always just computed it; liboptv recomputes the same value).
pub fn searchquader(
    point: Vec3,
    tpar: &TrackParams,
    cpar: &ControlParams,
    cals: &[Calibration],
    centre: &[[f64; 2]],
    out: &mut [Quader],
) {
    let quader = quader_corners(point, tpar);
    for (cam, cal) in cals.iter().enumerate().take(cpar.num_cams.min(out.len())) {
        out[cam] = quader_from_corners(
            quader.iter().map(|q| point_to_pixel(*q, cal, cpar)),
            centre[cam],
            cpar,
        );
    }
}

/// The clamped search window `[xmin, xmax] x [ymin, ymax]` (pixels) of a centre and a
/// [`Quader`], as liboptv's `candsearch_in_pix` computes it.
#[inline]
pub fn window(cx: f64, cy: f64, q: &Quader, cpar: &ControlParams) -> [f64; 4] {
    let mut xmin = cx - q.left;
    let mut xmax = cx + q.right;
    let mut ymin = cy - q.up;
    let mut ymax = cy + q.down;
    if xmin < 0.0 {
        xmin = 0.0;
    }
    if xmax > cpar.imx as f64 {
        xmax = cpar.imx as f64;
    }
    if ymin < 0.0 {
        ymin = 0.0;
    }
    if ymax > cpar.imy as f64 {
        ymax = cpar.imy as f64;
    }
    [xmin, xmax, ymin, ymax]
}

/// liboptv's binary search for the scan start in y-sorted targets (then `- 12`, clamped).
#[inline]
fn scan_start(next: &[Target], ymin: f64) -> usize {
    let n = next.len() as i64;
    let mut j0 = n / 2;
    let mut dj = n / 4;
    while dj > 1 {
        // j0 stays inside 0..n for n >= 1 (liboptv's invariant); guard anyway.
        let y = next.get(j0.clamp(0, (n - 1).max(0)) as usize).map(|t| t.y);
        if y.is_some_and(|y| y < ymin) {
            j0 += dj;
        } else {
            j0 -= dj;
        }
        dj /= 2;
    }
    (j0 - 12).max(0) as usize
}

/// Up to this many targets (exclusive), liboptv's scan start ([`scan_start`]) on y-sorted
/// targets is at most the partition point `#{j : y_j < ymin}`: the final `j0` of its
/// binary search is within 12 of the partition point (the halving steps end at 2 or 3),
/// so the `- 12` keeps every target with `y >= ymin` in the scan, and a search skips no
/// target of its window (`y > ymin`). From 8190 targets on the step truncations can leave
/// `j0` farther off (2 targets skipped at worst up to 70000). Checked for every target
/// count below the limit and every partition point by `scan_start_never_skips_below_limit`.
/// Below it the guarded searches need not compute the scan start nor guard it.
pub const SCAN_START_HARMLESS_BELOW: usize = 8190;

/// Whether [`scan_start`] cannot skip a window target of `next` (y-sorted):
/// [`SCAN_START_HARMLESS_BELOW`].
#[inline]
fn scan_start_harmless(next: &[Target]) -> bool {
    next.len() < SCAN_START_HARMLESS_BELOW
}

/// Whether a centre (pixels) lies in the image (`0 <= c <= im`, liboptv's test).
#[inline]
pub fn centre_in_image(cx: f64, cy: f64, cpar: &ControlParams) -> bool {
    cx >= 0.0 && cx <= cpar.imx as f64 && cy >= 0.0 && cy <= cpar.imy as f64
}

/// Cell size (pixels) of [`UsedTargets`]' grid.
const GRID_CELL_PX: f64 = 32.0;

/// The index of the `size`-pixel cell holding coordinate `v` (pixels) along an axis of `n`
/// cells: NaN and negative values go to cell 0 (`as` saturates), large ones to the last.
/// (`floor` is not needed: `as` truncates, which is `floor` for the non-negative values
/// left by `max(0.0)`; without SSE4.1 `floor` is a libm call.)
#[inline]
fn cell_index(v: f64, size: f64, n: usize) -> usize {
    ((v / size).max(0.0) as usize).min(n - 1)
}

/// Columns and rows of a grid of `size`-pixel cells over an `imx` x `imy` pixel image
/// (at least one each).
fn grid_dims(imx: usize, imy: usize, size: f64) -> (usize, usize) {
    let n = |len: usize| (len as f64 / size).ceil().max(1.0) as usize;
    (n(imx), n(imy))
}

/// The targets of one camera that belong to a particle (`tnr != -1`), bucketed in a grid of
/// [`GRID_CELL_PX`] cells (each cell's target indices ascending), for
/// [`candsearch_in_pix_used`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UsedTargets {
    gw: usize,
    gh: usize,
    /// Cell `c` holds `entries[start[c]..start[c + 1]]` (one contiguous array: the
    /// searches read few cache lines); empty for the default (no grid).
    start: Vec<u32>,
    entries: Vec<Entry>,
}

/// A used target in a [`UsedTargets`] cell: its index and copies of its position (pixels)
/// and particle (`tnr`: the searches' callers need it, and the target itself is a cache
/// miss away).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    j: u32,
    tnr: i32,
    x: f64,
    y: f64,
}

impl UsedTargets {
    /// The used targets of `next` (pixel coordinates; image `imx` x `imy` pixels).
    pub fn new(next: &[Target], imx: usize, imy: usize) -> Self {
        let (gw, gh) = grid_dims(imx, imy, GRID_CELL_PX);
        let mut u = UsedTargets {
            gw,
            gh,
            start: vec![0; gw * gh + 1],
            entries: Vec::new(),
        };
        let cells: Vec<usize> = next
            .iter()
            .map(|t| {
                if t.tnr != TR_UNUSED {
                    u.cell_of(t.x, t.y)
                } else {
                    usize::MAX
                }
            })
            .collect();
        for &c in cells.iter().filter(|&&c| c != usize::MAX) {
            u.start[c + 1] += 1;
        }
        for c in 0..gw * gh {
            u.start[c + 1] += u.start[c];
        }
        let mut fill: Vec<u32> = u.start[..gw * gh].to_vec();
        let dummy = Entry {
            j: 0,
            tnr: TR_UNUSED,
            x: 0.0,
            y: 0.0,
        };
        u.entries = vec![dummy; u.start[gw * gh] as usize];
        // Ascending target index within every cell.
        for (j, (t, &c)) in next.iter().zip(&cells).enumerate() {
            if c != usize::MAX {
                u.entries[fill[c] as usize] = Entry {
                    j: j as u32,
                    tnr: t.tnr,
                    x: t.x,
                    y: t.y,
                };
                fill[c] += 1;
            }
        }
        u
    }

    /// The entries of cell `c`.
    #[inline]
    fn cell(&self, c: usize) -> &[Entry] {
        &self.entries[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Whether there is no grid (the default value).
    #[inline]
    fn is_empty(&self) -> bool {
        self.start.is_empty()
    }

    #[inline]
    fn col(&self, x: f64) -> usize {
        cell_index(x, GRID_CELL_PX, self.gw)
    }

    #[inline]
    fn row(&self, y: f64) -> usize {
        cell_index(y, GRID_CELL_PX, self.gh)
    }

    #[inline]
    fn cell_of(&self, x: f64, y: f64) -> usize {
        self.row(y) * self.gw + self.col(x)
    }

    /// Calls `visit(col, row)` for the cells at Chebyshev distance `r` from cell
    /// `(ci, cj)` inside the cell range `c0..=c1` x `r0..=r1`: the ring's top and bottom
    /// rows left to right, then its left and right columns top to bottom.
    fn visit_ring(
        &self,
        (ci, cj): (usize, usize),
        r: usize,
        (c0, c1): (usize, usize),
        (r0, r1): (usize, usize),
        visit: &mut impl FnMut(usize, usize),
    ) {
        let cols = ci.saturating_sub(r).max(c0)..=(ci + r).min(c1);
        let inner_rows = (cj + 1).saturating_sub(r).max(r0)..=(cj + r).saturating_sub(1).min(r1);
        let ring_rows = [(cj >= r).then(|| cj - r), (r > 0).then_some(cj + r)];
        for row in ring_rows.into_iter().flatten() {
            if row >= r0 && row <= r1 {
                for col in cols.clone() {
                    visit(col, row);
                }
            }
        }
        if r > 0 {
            let ring_cols = [(ci >= r).then(|| ci - r), Some(ci + r)];
            for col in ring_cols.into_iter().flatten() {
                if col >= c0 && col <= c1 {
                    for row in inner_rows.clone() {
                        visit(col, row);
                    }
                }
            }
        }
    }

    /// [`Self::visit_ring`]'s cells as contiguous runs of entries: row by row (top to
    /// bottom), one run for the ring's top or bottom row, else its left and right cell;
    /// `visit` is called once per run (one call site, so that it inlines). The same cells
    /// as [`Self::visit_ring`] in another order (for searches whose result does not depend
    /// on the order).
    #[inline(always)]
    fn visit_ring_runs<'a>(
        &'a self,
        (ci, cj): (usize, usize),
        r: usize,
        (c0, c1): (usize, usize),
        (r0, r1): (usize, usize),
        mut visit: impl FnMut(&'a [Entry]),
    ) {
        let row_lo = cj.saturating_sub(r).max(r0);
        let row_hi = (cj + r).min(r1);
        let (lo_c, hi_c) = (ci.saturating_sub(r).max(c0), (ci + r).min(c1));
        for row in row_lo..=row_hi {
            let base = row * self.gw;
            let edge_row = row + r == cj || row == cj + r;
            let mut runs = [(0usize, 0usize); 2];
            let mut n = 0;
            if edge_row {
                if lo_c <= hi_c {
                    runs[0] = (base + lo_c, base + hi_c);
                    n = 1;
                }
            } else {
                if ci >= r && ci - r >= c0 && ci - r <= c1 {
                    runs[n] = (base + ci - r, base + ci - r);
                    n += 1;
                }
                if ci + r >= c0 && ci + r <= c1 {
                    runs[n] = (base + ci + r, base + ci + r);
                    n += 1;
                }
            }
            for &(a, b) in &runs[..n] {
                visit(&self.entries[self.start[a] as usize..self.start[b + 1] as usize]);
            }
        }
    }

    /// Target `j` (at `(x, y)`) became used by particle `tnr` (or, already used, now
    /// belongs to `tnr`).
    pub fn insert(&mut self, j: usize, x: f64, y: f64, tnr: i32) {
        if self.is_empty() {
            return;
        }
        let c = self.cell_of(x, y);
        let k = self.cell(c).partition_point(|e| (e.j as usize) < j);
        let at = self.start[c] as usize + k;
        if self.cell(c).get(k).map(|e| e.j) == Some(j as u32) {
            self.entries[at].tnr = tnr;
        } else {
            let e = Entry {
                j: j as u32,
                tnr,
                x,
                y,
            };
            self.entries.insert(at, e);
            for s in &mut self.start[c + 1..] {
                *s += 1;
            }
        }
    }
}

/// Cell size (pixels) of [`UnusedCells`].
const UNUSED_CELL_PX: f64 = 4.0;

/// Which [`UNUSED_CELL_PX`] cells of one camera's image hold a target that is not used by
/// a particle (`tnr == -1`), as one bit per cell: a **superset** once targets become used
/// (the tracker only ever turns unused targets into used ones; [`UnusedCells::mark`] keeps
/// it a superset otherwise). Targets outside the image go to the nearest border cell. A
/// rectangle whose cells are all clear holds no unused target, so
/// [`candsearch_in_pix_rest`]'s answer there is [`PT_UNUSED`] without a scan.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UnusedCells {
    gw: usize,
    gh: usize,
    bits: Vec<u64>,
    /// Per cell row `r > 0`: the number of targets with `y < r * UNUSED_CELL_PX` when the
    /// targets are y-sorted (0 for row 0) (the scan start of [`candsearch_in_pix_rest_guarded`]);
    /// empty for the default (no grid).
    row_start: Vec<u32>,
}

impl UnusedCells {
    /// The unused targets of `next` (image `imx` x `imy` pixels).
    pub fn new(next: &[Target], imx: usize, imy: usize) -> Self {
        let (gw, gh) = grid_dims(imx, imy, UNUSED_CELL_PX);
        let mut u = UnusedCells {
            gw,
            gh,
            bits: vec![0; (gw * gh).div_ceil(64)],
            row_start: Vec::with_capacity(gh),
        };
        for t in next.iter().filter(|t| t.tnr == TR_UNUSED) {
            u.mark(t.x, t.y);
        }
        let mut j = 0;
        for r in 0..gh {
            // Row 0 starts at 0 (every target; a scan from below 0).
            let y0 = if r == 0 {
                f64::NEG_INFINITY
            } else {
                r as f64 * UNUSED_CELL_PX
            };
            while j < next.len() && next[j].y < y0 {
                j += 1;
            }
            u.row_start.push(j as u32);
        }
        u
    }

    /// A start for a scan of y-sorted targets (those of [`Self::new`]) for `y > v`
    /// (pixels): every target before it has `y < v` (0 without a grid).
    #[inline]
    fn scan_from(&self, v: f64) -> usize {
        if self.row_start.is_empty() {
            return 0;
        }
        // Row `row(v)` starts at or below `v` for v >= 0 (and at 0 otherwise).
        self.row_start[self.row(v)] as usize
    }

    #[inline]
    fn col(&self, x: f64) -> usize {
        cell_index(x, UNUSED_CELL_PX, self.gw)
    }

    #[inline]
    fn row(&self, y: f64) -> usize {
        cell_index(y, UNUSED_CELL_PX, self.gh)
    }

    /// Marks the cell of an unused target at `(x, y)` (pixels).
    pub fn mark(&mut self, x: f64, y: f64) {
        if self.bits.is_empty() {
            return;
        }
        let c = self.row(y) * self.gw + self.col(x);
        self.bits[c / 64] |= 1 << (c % 64);
    }

    /// Whether an unused target may lie in `[x0, x1] x [y0, y1]` (pixels): `false` only
    /// when none does. Always `true` without a grid (the default value) and for a NaN
    /// bound.
    #[inline]
    pub fn maybe_any(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> bool {
        if self.bits.is_empty() || !(x0 <= x1 && y0 <= y1) {
            return true;
        }
        let (c0, c1) = (self.col(x0), self.col(x1));
        for row in self.row(y0)..=self.row(y1) {
            for c in row * self.gw + c0..=row * self.gw + c1 {
                if self.bits[c / 64] & (1 << (c % 64)) != 0 {
                    return true;
                }
            }
        }
        false
    }
}

/// Distance (pixels) from the centre `(cx, cy)` to the sides of the visited square of
/// cells `lo_c..=hi_c` x `lo_r..=hi_r` that lie inside the window's cells `c0..=c1` x
/// `r0..=r1` (a side beyond them bounds nothing): every unvisited target of the window is
/// at least this far.
fn ring_reach(
    (cx, cy): (f64, f64),
    (lo_c, hi_c, lo_r, hi_r): (usize, usize, usize, usize),
    (c0, c1): (usize, usize),
    (r0, r1): (usize, usize),
) -> f64 {
    let cell = GRID_CELL_PX;
    let mut reach = f64::INFINITY;
    if lo_c > c0 {
        reach = reach.min(cx - lo_c as f64 * cell);
    }
    if hi_c < c1 {
        reach = reach.min((hi_c + 1) as f64 * cell - cx);
    }
    if lo_r > r0 {
        reach = reach.min(cy - lo_r as f64 * cell);
    }
    if hi_r < r1 {
        reach = reach.min((hi_r + 1) as f64 * cell - cy);
    }
    reach
}

/// [`candsearch_in_pix`] for **y-sorted** `next`, with the used targets `used` of `next`:
/// visits grid cells in rings around the centre until every unvisited target is farther
/// than the 4th kept one, then runs liboptv's insertion chain over the visited candidates
/// in index order. Targets farther than the final 4th one never change the chain, and
/// with sorted targets liboptv's `break` only skips targets outside the window, so the
/// result equals liboptv's scan.
pub fn candsearch_in_pix_used(
    next: &[Target],
    used: &UsedTargets,
    cx: f64,
    cy: f64,
    q: &Quader,
    cpar: &ControlParams,
) -> ([i32; MAX_CANDS], usize) {
    if !centre_in_image(cx, cy, cpar) || used.is_empty() {
        return candsearch_in_pix(next, cx, cy, q, cpar);
    }
    let [xmin, xmax, ymin, ymax] = window(cx, cy, q, cpar);
    let s = scan_start(next, ymin) as u32;
    let (c0, c1) = (used.col(xmin), used.col(xmax));
    let (r0, r1) = (used.row(ymin), used.row(ymax));
    let (ci, cj) = (used.col(cx), used.row(cy));
    let mut cand: Vec<(u32, f64)> = Vec::with_capacity(32);
    let mut r = 0usize;
    let p = loop {
        // Cells at Chebyshev distance r from (ci, cj), within the window's cell range.
        let (lo_c, hi_c) = (ci.saturating_sub(r), ci + r);
        let (lo_r, hi_r) = (cj.saturating_sub(r), cj + r);
        let mut visit = |col: usize, row: usize| {
            for e in used.cell(row * used.gw + col) {
                let (j, t) = (e.j, e);
                if j < s {
                    continue;
                }
                if t.x > xmin && t.x < xmax && t.y > ymin && t.y < ymax {
                    let dd = ((cx - t.x) * (cx - t.x) + (cy - t.y) * (cy - t.y)).sqrt();
                    cand.push((j, dd));
                }
            }
        };
        used.visit_ring((ci, cj), r, (c0, c1), (r0, r1), &mut visit);
        let covered = lo_c <= c0 && hi_c >= c1 && lo_r <= r0 && hi_r >= r1;
        // Chain over what was found so far, in index order.
        cand.sort_unstable_by_key(|c| c.0);
        let mut p = [PT_UNUSED; MAX_CANDS];
        let mut d = [1e20f64; MAX_CANDS];
        for &(j, dd) in &cand {
            chain(&mut p, &mut d, j as i32, dd);
        }
        if covered {
            break p;
        }
        if p[3] != PT_UNUSED {
            // Distance from the centre to the sides of the visited square (a side beyond
            // the window's cells bounds nothing).
            let reach = ring_reach((cx, cy), (lo_c, hi_c, lo_r, hi_r), (c0, c1), (r0, r1));
            if d[3] + INNER_MARGIN_PX < reach {
                break p;
            }
        }
        r += 1;
    };
    let n = p.iter().filter(|&&x| x != PT_UNUSED).count();
    (p, n)
}

/// liboptv's insertion chain of the 4 nearest (a distance equal to a kept one is dropped).
#[inline]
fn chain(p: &mut [i32; MAX_CANDS], d: &mut [f64; MAX_CANDS], j: i32, dd: f64) {
    if dd < d[0] {
        *p = [j, p[0], p[1], p[2]];
        *d = [dd, d[0], d[1], d[2]];
    } else if d[0] < dd && dd < d[1] {
        *p = [p[0], j, p[1], p[2]];
        *d = [d[0], dd, d[1], d[2]];
    } else if d[1] < dd && dd < d[2] {
        p[3] = p[2];
        p[2] = j;
        d[3] = d[2];
        d[2] = dd;
    } else if d[2] < dd && dd < d[3] {
        p[3] = j;
        d[3] = dd;
    }
}

/// liboptv's `candsearch_in_pix`: the (up to) 4 targets nearest to `(cx, cy)` (pixels)
/// strictly inside the window among targets **used by a particle** (`tnr != -1`); `next`
/// must be y-sorted. Slots are indices into `next` or [`PT_UNUSED`]; returns the count.
/// A target at exactly the same distance as a kept one is dropped (liboptv's chain).
pub fn candsearch_in_pix(
    next: &[Target],
    cx: f64,
    cy: f64,
    q: &Quader,
    cpar: &ControlParams,
) -> ([i32; MAX_CANDS], usize) {
    let mut p = [PT_UNUSED; MAX_CANDS];
    if !centre_in_image(cx, cy, cpar) {
        return (p, 0);
    }
    let [xmin, xmax, ymin, ymax] = window(cx, cy, q, cpar);
    let mut d = [1e20f64; MAX_CANDS];
    for (j, t) in next.iter().enumerate().skip(scan_start(next, ymin)) {
        if t.tnr == TR_UNUSED {
            continue;
        }
        if t.y > ymax {
            break;
        }
        if t.x > xmin && t.x < xmax && t.y > ymin && t.y < ymax {
            let dd = ((cx - t.x) * (cx - t.x) + (cy - t.y) * (cy - t.y)).sqrt();
            chain(&mut p, &mut d, j as i32, dd);
        }
    }
    let n = p.iter().filter(|&&x| x != PT_UNUSED).count();
    (p, n)
}

/// Margin (pixels) for floating-point rounding in [`candsearch_in_pix_inner`]'s distance
/// tests.
const INNER_MARGIN_PX: f64 = 1e-6;

/// [`candsearch_in_pix`] on a rectangle `q_in` **inside** the true search rectangle
/// (y-sorted `next`). Returns the result only when it provably equals the search on the
/// true rectangle: 4 candidates were found and every target the true search could add
/// (outside `q_in`, or before the scan start) is farther from the centre than the 4th one,
/// so liboptv's insertion chain ends the same. `None`: search the true rectangle.
pub fn candsearch_in_pix_inner(
    next: &[Target],
    used: &UsedTargets,
    cx: f64,
    cy: f64,
    q_in: &Quader,
    cpar: &ControlParams,
) -> Option<[i32; MAX_CANDS]> {
    if !centre_in_image(cx, cy, cpar) {
        return Some([PT_UNUSED; MAX_CANDS]);
    }
    let (p, n) = candsearch_in_pix_used(next, used, cx, cy, q_in, cpar);
    if n < MAX_CANDS {
        return None;
    }
    let [xmin, xmax, ymin, ymax] = window(cx, cy, q_in, cpar);
    let t4 = &next[p[3] as usize];
    let d4 = ((cx - t4.x) * (cx - t4.x) + (cy - t4.y) * (cy - t4.y)).sqrt() + INNER_MARGIN_PX;
    let edge = (cx - xmin).min(xmax - cx).min(cy - ymin).min(ymax - cy);
    if d4 >= edge {
        return None;
    }
    if !scan_start_harmless(next) {
        let s = scan_start(next, ymin);
        if s > 0 && next[s - 1].y >= cy - d4 {
            return None;
        }
    }
    Some(p)
}

/// Error allowances (pixels) of a search whose centre and window come from
/// [`crate::projection::point_to_pixel_fast`] instead of the exact projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Guard {
    /// Bound on the centre's error, per coordinate.
    pub centre: f64,
    /// Bound on each window edge's error.
    pub edge: f64,
    /// Bound on each target distance's error.
    pub dist: f64,
}

impl Guard {
    /// The allowances for a window centre with error `e_c`, a quader centre (the projected
    /// point) with error `e_p` and corners with error `e_q` (pixels, per coordinate).
    /// `edge = c - (p - corner)`: `e_c + e_p + e_q` plus 1e-9 px for the roundings (each
    /// below 1e-12 px for coordinates under 1e4 px); `dist = sqrt(2) e_c` plus the same.
    pub fn new(e_c: f64, e_p: f64, e_q: f64) -> Guard {
        Guard {
            centre: e_c,
            edge: e_c + e_p + e_q + 1e-9,
            dist: 1.5 * e_c + 1e-9,
        }
    }
}

/// Where a target lies relative to an approximate window: surely inside, surely outside,
/// or within the edge allowance of a border (undecided).
#[derive(PartialEq)]
enum Side {
    In,
    Out,
    Band,
}

#[inline]
fn side(x: f64, y: f64, w: &[f64; 4], m: f64) -> Side {
    let [xmin, xmax, ymin, ymax] = *w;
    if x < xmin - m || x > xmax + m || y < ymin - m || y > ymax + m {
        Side::Out
    } else if x > xmin + m && x < xmax - m && y > ymin + m && y < ymax - m {
        Side::In
    } else {
        Side::Band
    }
}

/// The centre test of a search under a centre error `m`: `Some(inside)` when the exact
/// centre is on the same side of every image border, `None` when undecided.
#[inline]
fn centre_test(cx: f64, cy: f64, m: f64, cpar: &ControlParams) -> Option<bool> {
    let (imx, imy) = (cpar.imx as f64, cpar.imy as f64);
    let near = |v: f64, b: f64| (v - b).abs() <= m;
    if near(cx, 0.0) || near(cx, imx) || near(cy, 0.0) || near(cy, imy) {
        return None;
    }
    Some(centre_in_image(cx, cy, cpar))
}

/// Whether liboptv's scan start ([`scan_start`], comparisons `y < ymin`) is the same for
/// every `ymin` within `m` of the given one: no target y lies in `[ymin - m, ymin + m]`
/// (y-sorted `next`).
#[inline]
fn scan_start_certain(next: &[Target], ymin: f64, m: f64) -> bool {
    let lo = next.partition_point(|t| t.y < ymin - m);
    next.get(lo).is_none_or(|t| t.y > ymin + m)
}

/// The 5 nearest candidates seen so far (squared distance `dx^2 + dy^2` as liboptv
/// rounds it before its `sqrt`, index), ascending.
struct Top5 {
    d: [f64; 5],
    j: [u32; 5],
    tnr: [i32; 5],
    n: usize,
}

impl Top5 {
    fn new() -> Self {
        Top5 {
            d: [f64::INFINITY; 5],
            j: [0; 5],
            tnr: [TR_UNUSED; 5],
            n: 0,
        }
    }

    #[inline]
    fn push(&mut self, dd: f64, j: u32, tnr: i32) {
        if self.n == 5 && dd >= self.d[4] {
            return;
        }
        let mut k = self.n.min(4);
        while k > 0 && self.d[k - 1] > dd {
            self.d[k] = self.d[k - 1];
            self.j[k] = self.j[k - 1];
            self.tnr[k] = self.tnr[k - 1];
            k -= 1;
        }
        self.d[k] = dd;
        self.j[k] = j;
        self.tnr[k] = tnr;
        self.n = (self.n + 1).min(5);
    }

    /// Whether the first `min(n, 5)` distances are separated by more than `2 m`: then the
    /// exact distances (within `m`) have the same strict order, and liboptv's chain (which
    /// drops exact ties) keeps the 4 nearest in that order.
    fn separated(&self, m: f64) -> bool {
        (1..self.n).all(|k| self.d[k].sqrt() - self.d[k - 1].sqrt() > 2.0 * m)
    }

    fn result(&self) -> Nearest {
        let mut out = Nearest::NONE;
        for k in 0..self.n.min(MAX_CANDS) {
            out.ix[k] = self.j[k] as i32;
            out.tnr[k] = self.tnr[k];
        }
        if self.n >= MAX_CANDS {
            out.d2_4 = self.d[MAX_CANDS - 1];
        }
        out
    }
}

/// A guarded search's result: the target indices (liboptv's `p`, [`PT_UNUSED`] for an
/// empty slot), their particles (`tnr`, [`TR_UNUSED`] for an empty slot) and the squared
/// distance (pixels^2, `dx^2 + dy^2` as liboptv rounds it) of the 4th from the search
/// centre, infinite with fewer than 4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Target indices.
    pub ix: [i32; MAX_CANDS],
    /// The targets' `tnr`.
    pub tnr: [i32; MAX_CANDS],
    /// Squared distance of the 4th target (pixels^2).
    pub d2_4: f64,
}

impl Nearest {
    /// No target found.
    pub const NONE: Nearest = Nearest {
        ix: [PT_UNUSED; MAX_CANDS],
        tnr: [TR_UNUSED; MAX_CANDS],
        d2_4: f64::INFINITY,
    };
}

/// [`candsearch_in_pix`] (y-sorted `next`, used targets `used`) on a centre `(cx, cy)` and
/// quader `q` computed from fast projections, with their error allowances `g`. Returns
/// liboptv's result on the **exact** centre and window whenever that is decidable from
/// the approximate ones, else `None` (then search with exact projections):
///
/// - the centre is not within `g.centre` of an image border;
/// - `inner == false` (`q` approximates the full search quader): no used target within
///   `g.edge` of a border of the window is visited, the scan start (liboptv's binary
///   search on `ymin`) is the same for every `ymin` within `g.edge` (no target y in that
///   range), and the 5 nearest window targets' distances are more than `2 g.dist` apart
///   (unvisited targets are farther than the 4th by that much);
/// - `inner == true` (`q` approximates a quader inside the full one, as in
///   [`candsearch_in_pix_inner`]): 4 targets lie inside the window shrunk by `g.edge`, their
///   distances (and the 5th's) are separated, and every target outside the shrunk window or
///   before the highest possible scan start is farther than the 4th by `2 g.dist`.
///
/// Under these conditions the exact search sees the same 4 nearest targets in the same
/// strict order, and liboptv's insertion chain returns exactly them.
///
/// Returns the found targets with their particles and the 4th one's distance ([`Nearest`]),
/// from the grid's copies (no access to the targets themselves).
#[allow(clippy::too_many_arguments)]
pub fn candsearch_in_pix_guarded(
    next: &[Target],
    used: &UsedTargets,
    cx: f64,
    cy: f64,
    q: &Quader,
    cpar: &ControlParams,
    g: &Guard,
    inner: bool,
) -> Option<Nearest> {
    if !centre_test(cx, cy, g.centre, cpar)? {
        return Some(Nearest::NONE);
    }
    if used.is_empty() {
        return None;
    }
    let w = window(cx, cy, q, cpar);
    let [xmin, xmax, ymin, ymax] = w;
    let m = g.edge;
    // The exact search's scan start: irrelevant below SCAN_START_HARMLESS_BELOW targets
    // (it skips no window target), else it must not depend on the window's error.
    let harmless = scan_start_harmless(next);
    let s = if inner || harmless {
        0
    } else {
        if !scan_start_certain(next, ymin, m) {
            return None;
        }
        scan_start(next, ymin) as u32
    };
    let (c0, c1) = (used.col(xmin - m), used.col(xmax + m));
    let (r0, r1) = (used.row(ymin - m), used.row(ymax + m));
    let (ci, cj) = (used.col(cx), used.row(cy));
    let mut top = Top5::new();
    let mut band = false;
    let md = g.dist;
    let mut r = 0usize;
    loop {
        let (lo_c, hi_c) = (ci.saturating_sub(r), ci + r);
        let (lo_r, hi_r) = (cj.saturating_sub(r), cj + r);
        // The ring's cells in any order: the 5 nearest (ties refuse), `band` and the
        // stopping test do not depend on it (only which far band target refuses first).
        used.visit_ring_runs((ci, cj), r, (c0, c1), (r0, r1), |run| {
            for e in run {
                if e.j < s {
                    continue;
                }
                let d2 = (cx - e.x) * (cx - e.x) + (cy - e.y) * (cy - e.y);
                if top.n == 5 && d2 >= top.d[4] {
                    // Farther than the 5th nearest so far: cannot be among the 4 nearest
                    // nor change the separation test, inside the window or not.
                    continue;
                }
                match side(e.x, e.y, &w, m) {
                    Side::In => top.push(d2, e.j, e.tnr),
                    Side::Band => band = true,
                    Side::Out => {}
                }
            }
        });
        if band && !inner {
            return None;
        }
        let covered = lo_c <= c0 && hi_c >= c1 && lo_r <= r0 && hi_r >= r1;
        if covered {
            break;
        }
        if top.n >= MAX_CANDS {
            let reach = ring_reach((cx, cy), (lo_c, hi_c, lo_r, hi_r), (c0, c1), (r0, r1));
            if top.d[3].sqrt() + 2.0 * md + INNER_MARGIN_PX < reach {
                break;
            }
        }
        r += 1;
    }
    if !top.separated(md) {
        return None;
    }
    if inner {
        if top.n < MAX_CANDS {
            return None;
        }
        // Everything outside the shrunk window, or skipped by the exact search's scan
        // start (at most the start for ymin + m, the binary search being monotone), must
        // be farther than the 4th.
        let far = top.d[3].sqrt() + 2.0 * md + INNER_MARGIN_PX;
        let edge = (cx - (xmin + m))
            .min((xmax - m) - cx)
            .min(cy - (ymin + m))
            .min((ymax - m) - cy);
        if far >= edge {
            return None;
        }
        if !harmless {
            let s_hi = scan_start(next, ymin + m);
            if s_hi > 0 && next[s_hi - 1].y >= cy - far {
                return None;
            }
        }
    }
    Some(top.result())
}

/// [`candsearch_in_pix_rest`] on a centre from a fast projection (y-sorted `next`, error
/// allowances `g`): liboptv's result on the exact centre, or `None` when a decision is
/// within the allowances (the centre near an image border, an unused target near a window
/// border or the scan start, the two nearest distances within `2 g.dist`).
pub fn candsearch_in_pix_rest_guarded(
    next: &[Target],
    unused: &UnusedCells,
    cx: f64,
    cy: f64,
    q: &Quader,
    cpar: &ControlParams,
    g: &Guard,
) -> Option<i32> {
    if !centre_test(cx, cy, g.centre, cpar)? {
        return Some(PT_UNUSED);
    }
    let w = window(cx, cy, q, cpar);
    let [xmin, xmax, ymin, ymax] = w;
    let m = g.edge;
    if !unused.maybe_any(xmin - m, xmax + m, ymin - m, ymax + m) {
        // No unused target in the exact window (inside this one) at all: whatever the
        // scan start, liboptv finds none.
        return Some(PT_UNUSED);
    }
    let s = if scan_start_harmless(next) {
        // liboptv's start skips no target of the exact window (`y > ymin` there, so
        // `y > ymin - m` here): start at the first target that can be in it.
        let mut s = unused.scan_from(ymin - m).min(next.len());
        while s < next.len() && next[s].y <= ymin - m {
            s += 1;
        }
        s
    } else {
        if !scan_start_certain(next, ymin, m) {
            return None;
        }
        scan_start(next, ymin)
    };
    let (mut d0, mut d1) = (f64::INFINITY, f64::INFINITY);
    let mut best = PT_UNUSED;
    for (j, t) in next.iter().enumerate().skip(s) {
        if t.y > ymax + m {
            break;
        }
        if t.tnr != TR_UNUSED {
            continue;
        }
        match side(t.x, t.y, &w, m) {
            Side::In => {
                let dd = ((cx - t.x) * (cx - t.x) + (cy - t.y) * (cy - t.y)).sqrt();
                if dd < d0 {
                    d1 = d0;
                    d0 = dd;
                    best = j as i32;
                } else if dd < d1 {
                    d1 = dd;
                }
            }
            Side::Band => return None,
            Side::Out => {}
        }
    }
    if d1 - d0 <= 2.0 * g.dist {
        return None;
    }
    Some(best)
}

/// liboptv's `candsearch_in_pix_rest`: the single nearest **unused** target (`tnr == -1`)
/// strictly inside the window around `(cx, cy)` (pixels), or [`PT_UNUSED`].
pub fn candsearch_in_pix_rest(
    next: &[Target],
    cx: f64,
    cy: f64,
    q: &Quader,
    cpar: &ControlParams,
) -> i32 {
    if !centre_in_image(cx, cy, cpar) {
        return PT_UNUSED;
    }
    let [xmin, xmax, ymin, ymax] = window(cx, cy, q, cpar);
    let mut dmin = 1e20;
    let mut best = PT_UNUSED;
    for (j, t) in next.iter().enumerate().skip(scan_start(next, ymin)) {
        if t.tnr != TR_UNUSED {
            continue;
        }
        if t.y > ymax {
            break;
        }
        if t.x > xmin && t.x < xmax && t.y > ymin && t.y < ymax {
            let dd = ((cx - t.x) * (cx - t.x) + (cy - t.y) * (cy - t.y)).sqrt();
            if dd < dmin {
                dmin = dd;
                best = j as i32;
            }
        }
    }
    best
}

/// liboptv's `sort_candidates_by_freq` on `num_cams * 4` entries (in place); returns the
/// number of distinct particles kept (entries with `freq != 0`, sorted first).
///
/// Same result as liboptv's O(n^2) loops and bubble sorts (pinned against
/// [`sort_candidates_by_freq_reference`] by a randomized test): the camera mask of each
/// distinct `ftnr` is computed once, the bubble sorts (stable, descending by `freq`) are
/// insertion sorts, and the duplicate removal visits only the entries it can clear.
pub fn sort_candidates_by_freq(item: &mut [FoundPix], num_cams: usize) -> usize {
    let n = num_cams * MAX_CANDS;
    let item = &mut item[..n];
    // 1. whichcam[j] = 1 where the entry's ftnr occurs among camera j's slots.
    let mut vals = [0i32; MAX_CAMS * MAX_CANDS];
    let mut masks = [0u8; MAX_CAMS * MAX_CANDS];
    let mut which = [0u8; MAX_CAMS * MAX_CANDS];
    let mut nv = 0;
    for (k, it) in item.iter().enumerate() {
        let cam_bit = 1u8 << (k / MAX_CANDS);
        let i = match vals[..nv].iter().position(|&v| v == it.ftnr) {
            Some(i) => i,
            None => {
                vals[nv] = it.ftnr;
                nv += 1;
                nv - 1
            }
        };
        masks[i] |= cam_bit;
        which[k] = i as u8;
    }
    for (k, it) in item.iter_mut().enumerate() {
        let mask = masks[which[k] as usize];
        for j in 0..num_cams {
            if mask & (1 << j) != 0 {
                it.whichcam[j] = 1;
            }
        }
        // 2. freq: cameras with whichcam == 1.
        if it.ftnr != TR_UNUSED {
            it.freq += (0..num_cams).filter(|&j| it.whichcam[j] == 1).count() as i32;
        }
    }
    // Sorting works on a permutation (u8 indices) and the entries move once at the end.
    let mut freq = [0i32; MAX_CAMS * MAX_CANDS];
    let mut ftnr = [0i32; MAX_CAMS * MAX_CANDS];
    for (k, it) in item.iter().enumerate() {
        freq[k] = it.freq;
        ftnr[k] = it.ftnr;
    }
    let mut order = [0u8; MAX_CAMS * MAX_CANDS];
    for (k, o) in order.iter_mut().enumerate().take(n) {
        *o = k as u8;
    }
    stable_sort_desc(&mut order[..n], &freq);
    // 3. liboptv's `for i, for j > i: if ftnr_i == ftnr_j || freq_j < 2 -> clear j` (in
    // sorted order). The `freq_j < 2` part clears at i = 0 (freq never rises); later, entry
    // j is cleared when an earlier entry i >= 1 holds the same ftnr at that time (a cleared
    // entry holds -1).
    let mut cleared = [false; MAX_CAMS * MAX_CANDS];
    if n >= 2 {
        let f0 = ftnr[order[0] as usize];
        for j in 1..n {
            let o = order[j] as usize;
            if ftnr[o] == f0 || freq[o] < 2 {
                cleared[o] = true;
            }
        }
        for j in 2..n {
            let oj = order[j] as usize;
            if cleared[oj] {
                continue;
            }
            let fj = ftnr[oj];
            let dup = order[1..j].iter().any(|&oi| {
                let oi = oi as usize;
                let cur = if cleared[oi] { TR_UNUSED } else { ftnr[oi] };
                cur == fj
            });
            if dup {
                cleared[oj] = true;
            }
        }
        for k in 0..n {
            if cleared[k] {
                freq[k] = 0;
                ftnr[k] = TR_UNUSED;
            }
        }
        stable_sort_desc(&mut order[..n], &freq);
    }
    let orig: [FoundPix; MAX_CAMS * MAX_CANDS] =
        std::array::from_fn(|k| item.get(k).copied().unwrap_or_default());
    for (dst, &o) in item.iter_mut().zip(order.iter()) {
        let o = o as usize;
        *dst = FoundPix {
            ftnr: ftnr[o],
            freq: freq[o],
            whichcam: orig[o].whichcam,
        };
    }
    freq[..n].iter().filter(|&&f| f != 0).count()
}

/// [`sort_candidates_by_freq`] for the entries as the tracker builds them, without
/// building them: `tnr[cam][k]` is the particle of camera `cam`'s `k`-th nearest target
/// ([`TR_UNUSED`] for an empty slot; liboptv's entry `cam * 4 + k` with `freq = 0` and
/// `whichcam` set for its own camera only). Returns the kept entries (the first `n` of
/// liboptv's sorted list, `whichcam` included) and `n`.
///
/// liboptv's result for such entries: every distinct particle gets `freq` = the number of
/// cameras (of the first `num_cams`) where it occurs; the first bubble sort orders the
/// entries by `freq` descending, ties in entry order, so a particle's first entry comes
/// before its duplicates; the clearing loop keeps the first entry of the list whatever its
/// `freq` (it is never a `j`), clears every later entry with `freq < 2` or the same
/// particle as an earlier kept one (a cleared entry holds `TR_UNUSED`, which no kept
/// `j > 0` holds, their `freq` being >= 2), and the second sort moves the cleared
/// (`freq = 0`) entries behind the kept ones in order. So the kept list is the distinct
/// particles by (`freq` descending, first entry ascending), the first one always and the
/// others when seen in 2 cameras or more. Pinned against
/// [`sort_candidates_by_freq_reference`] by a randomized test.
pub fn rank_candidates(
    tnr: &[[i32; MAX_CANDS]; MAX_CAMS],
    num_cams: usize,
) -> ([FoundPix; MAX_CAMS * MAX_CANDS], usize) {
    let nc = num_cams.min(MAX_CAMS);
    // Distinct particles in order of their first entry, with the cameras they occur in.
    let mut vals = [0i32; MAX_CAMS * MAX_CANDS];
    let mut masks = [0u8; MAX_CAMS * MAX_CANDS];
    let mut nv = 0;
    for (cam, slots) in tnr.iter().enumerate().take(nc) {
        for &v in slots {
            if v == TR_UNUSED {
                continue;
            }
            match vals[..nv].iter().position(|&x| x == v) {
                Some(i) => masks[i] |= 1 << cam,
                None => {
                    vals[nv] = v;
                    masks[nv] = 1 << cam;
                    nv += 1;
                }
            }
        }
    }
    let mut out = [FoundPix::default(); MAX_CAMS * MAX_CANDS];
    if nv == 0 {
        return (out, 0);
    }
    let freq = |i: usize| masks[i].count_ones() as i32;
    let entry = |i: usize| FoundPix {
        ftnr: vals[i],
        freq: freq(i),
        whichcam: std::array::from_fn(|j| i32::from(masks[i] & (1 << j) != 0)),
    };
    let top_f = (0..nv).map(freq).max().unwrap_or(0);
    let top = (0..nv).position(|i| freq(i) == top_f).unwrap_or(0);
    out[0] = entry(top);
    let mut n = 1;
    for f in (2..=top_f).rev() {
        for i in (0..nv).filter(|&i| i != top && freq(i) == f) {
            out[n] = entry(i);
            n += 1;
        }
    }
    (out, n)
}

/// Stable sort of a permutation descending by `key` (the permutation of liboptv's bubble
/// sort with strict `<`).
fn stable_sort_desc(order: &mut [u8], key: &[i32]) {
    for i in 1..order.len() {
        let x = order[i];
        let kx = key[x as usize];
        let mut k = i;
        while k > 0 && key[order[k - 1] as usize] < kx {
            order[k] = order[k - 1];
            k -= 1;
        }
        order[k] = x;
    }
}

/// liboptv's `sort_candidates_by_freq` transcribed loop for loop: the reference of
/// [`sort_candidates_by_freq`].
pub fn sort_candidates_by_freq_reference(item: &mut [FoundPix], num_cams: usize) -> usize {
    let n = num_cams * MAX_CANDS;
    let item = &mut item[..n];
    for i in 0..n {
        for j in 0..num_cams {
            for m in 0..MAX_CANDS {
                if item[i].ftnr == item[4 * j + m].ftnr {
                    item[i].whichcam[j] = 1;
                }
            }
        }
    }
    for it in item.iter_mut() {
        for j in 0..num_cams {
            if it.whichcam[j] == 1 && it.ftnr != TR_UNUSED {
                it.freq += 1;
            }
        }
    }
    bubble_by_freq(item);
    for i in 0..n {
        for j in i + 1..n {
            if item[i].ftnr == item[j].ftnr || item[j].freq < 2 {
                item[j].freq = 0;
                item[j].ftnr = TR_UNUSED;
            }
        }
    }
    bubble_by_freq(item);
    item.iter().filter(|it| it.freq != 0).count()
}

fn bubble_by_freq(item: &mut [FoundPix]) {
    let n = item.len();
    for i in 1..n {
        for j in (i..n).rev() {
            if item[j - 1].freq < item[j].freq {
                item.swap(j - 1, j);
            }
        }
    }
}

/// liboptv's `sort(n, float a[], int b[])` on `(a, b)` pairs: repeated bubble passes,
/// ascending by `a` with strict `>`.
pub fn sort_links(links: &mut [(f32, i32)]) {
    let n = links.len();
    loop {
        let mut swapped = false;
        for i in 0..n.saturating_sub(1) {
            if links[i].0 > links[i + 1].0 {
                links.swap(i, i + 1);
                swapped = true;
            }
        }
        if !swapped {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Expected values: liboptv tests/check_track.c (spec liboptv.md §5.14, §6.1).
    const ANGLE_TOL_GON: f64 = 1e-6;

    #[test]
    fn cell_index_equals_the_floor_definition() {
        let floor_def =
            |v: f64, size: f64, n: usize| ((v / size).floor().max(0.0) as usize).min(n - 1);
        let mut vals = vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -1e300,
            1e300,
            -0.0,
            0.0,
            -31.9,
            -32.0,
            -0.5,
            0.5,
            31.999999,
            32.0,
            32.000001,
            64.0,
            1279.9,
            1280.0,
            4096.0,
        ];
        let mut x = 0.123f64;
        for _ in 0..2000 {
            x = (x * 9301.0 + 49297.0) % 233280.0;
            vals.push(x / 233280.0 * 3000.0 - 500.0);
        }
        for v in vals {
            for (size, n) in [(32.0, 40), (4.0, 320), (3.0, 1)] {
                assert_eq!(
                    cell_index(v, size, n),
                    floor_def(v, size, n),
                    "{v} {size} {n}"
                );
            }
        }
    }

    fn target(pnr: i32, x: f64, y: f64, tnr: i32) -> Target {
        Target {
            pnr,
            x,
            y,
            n: 1,
            nx: 1,
            ny: 1,
            sumg: 1,
            tnr,
        }
    }

    fn cpar(imx: usize, imy: usize) -> ControlParams {
        let mut c = crate::formats::par::parse_control_par(
            std::path::Path::new("ptv.par"),
            "1\nimg/c1\ncal/c1\n1\n0\n1\n1280\n1024\n0.01\n0.01\n0\n1\n1\n1\n1\n",
        )
        .unwrap();
        c.imx = imx;
        c.imy = imy;
        c
    }

    /// [`SCAN_START_HARMLESS_BELOW`]: for every target count below it and every partition
    /// point (targets at y = 0, 1, 2, ..., `ymin` between two of them), liboptv's scan start
    /// is at most the partition point; at the limit it is not (so the limit is the first).
    #[test]
    fn scan_start_never_skips_below_limit() {
        let lim = SCAN_START_HARMLESS_BELOW;
        let t: Vec<Target> = (0..=lim)
            .map(|j| target(j as i32, 0.0, j as f64, 0))
            .collect();
        for n in 0..lim {
            for pp in 0..=n {
                let s = scan_start(&t[..n], pp as f64 - 0.5);
                assert!(s <= pp, "n {n}, partition {pp}: scan start {s}");
            }
        }
        let n = lim;
        assert!(
            (0..=n).any(|pp| scan_start(&t[..n], pp as f64 - 0.5) > pp),
            "{n} targets: the scan start never skips"
        );
        assert!(scan_start_harmless(&t[..lim - 1]) && !scan_start_harmless(&t[..lim]));
    }

    #[test]
    fn angle_acc_matches_check_track() {
        let (a, acc) = angle_acc([0.0; 3], [1.0, 1.0, 1.0], [1.1, 1.0, 1.0]);
        assert!((a - 2.902234).abs() < ANGLE_TOL_GON, "{a}");
        assert!((acc - 0.1).abs() < 1e-12);
        assert_eq!(angle_acc([0.0; 3], [1.0; 3], [1.0; 3]), (0.0, 0.0));
        assert_eq!(angle_acc([0.0; 3], [1.0; 3], [-1.0; 3]).0, 200.0);
    }

    #[test]
    fn predict_and_centre() {
        assert_eq!(predict([1.1, 0.6], [2.0, -0.8]), [2.9, -2.2]);
        let c = search_volume_center_moving([1.1, 0.6, 0.1], [2.0, -0.8, 0.2]);
        assert!((c[0] - 2.9).abs() < 1e-12 && (c[1] + 2.2).abs() < 1e-12);
        assert!((c[2] - 0.3).abs() < 1e-12);
    }

    #[test]
    fn candsearch_counts_match_check_track() {
        // check_track.c test_candsearch_in_pix: 7 targets with tnr -999, y-sorted.
        let t: Vec<Target> = [
            (0, 0.0, -0.2),
            (6, 0.2, 0.2),
            (3, 0.2, 0.3),
            (4, 0.2, 1.0),
            (1, -0.7, 1.2),
            (7, 1.2, 1.3),
            (5, 10.4, 2.1),
        ]
        .iter()
        .map(|&(p, x, y)| target(p, x, y, -999))
        .collect();
        let c = cpar(1280, 1024);
        let q = Quader {
            left: 0.1,
            right: 0.1,
            up: 0.1,
            down: 0.1,
        };
        assert_eq!(candsearch_in_pix(&t, 0.2, 0.2, &q, &c).1, 2);
        let q = Quader {
            left: 10.2,
            right: 10.2,
            up: 10.2,
            down: 10.2,
        };
        assert_eq!(candsearch_in_pix(&t, 0.5, 0.3, &q, &c).1, 4);
    }

    #[test]
    fn candsearch_rest_finds_unused() {
        let t = vec![
            target(0, 10.0, 10.0, 0),
            target(1, 100.0, 100.0, -1),
            target(2, 101.0, 103.0, 1),
        ];
        let q = Quader {
            left: 3.0,
            right: 3.0,
            up: 3.0,
            down: 3.0,
        };
        let c = cpar(1280, 1024);
        assert_eq!(candsearch_in_pix_rest(&t, 98.9, 98.9, &q, &c), 1);
    }

    #[test]
    fn sort_candidates_matches_check_track() {
        let mut item = [FoundPix::default(); 8];
        item[0] = FoundPix {
            ftnr: 1,
            freq: 0,
            whichcam: [1, 0, 0, 0],
        };
        item[1] = FoundPix {
            ftnr: 2,
            freq: 0,
            whichcam: [1, 1, 0, 0],
        };
        let n = sort_candidates_by_freq(&mut item, 2);
        assert_eq!(item[0].ftnr, 2);
        assert_eq!(item[0].freq, 2);
        assert_eq!(item[1].freq, 0);
        assert_eq!(n, 1);
    }

    #[test]
    fn bubble_sort_of_fitness() {
        let mut l = [(1.0f32, 0), (2200.2, 1), (0.3, 2), (-0.8, 3), (100.0, 4)];
        sort_links(&mut l);
        assert_eq!(l[0].0, -0.8);
        assert_eq!(l.map(|x| x.1), [3, 2, 0, 4, 1]);
        // Equal fitness keeps the order of registration (strict `>`).
        let mut l = [(2.0f32, 0), (1.0, 1), (2.0, 2), (1.0, 3)];
        sort_links(&mut l);
        assert_eq!(l.map(|x| x.1), [1, 3, 0, 2]);
    }
}

#[cfg(test)]
mod equivalence {
    //! The accelerated searches against liboptv's plain scan on random scenes (generated
    //! ground truth: the plain scan is the reference).
    use super::*;

    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn used_and_inner_searches_equal_the_plain_scan() {
        let cpar = tests_cpar();
        let mut rng = Lcg(42);
        let mut inner_used = 0;
        for scene in 0..200 {
            let n = 50 + (rng.next() * 1500.0) as usize;
            let mut t: Vec<Target> = (0..n)
                .map(|i| Target {
                    pnr: i as i32,
                    // coarse grid coordinates make equal distances (ties) frequent
                    x: (rng.next() * 1280.0 * 4.0).round() / 4.0,
                    y: (rng.next() * 1024.0 * 4.0).round() / 4.0,
                    n: 1,
                    nx: 1,
                    ny: 1,
                    sumg: 1,
                    tnr: if rng.next() < 0.5 { -1 } else { i as i32 },
                })
                .collect();
            t.sort_by(|a, b| a.y.total_cmp(&b.y));
            let used = UsedTargets::new(&t, 1280, 1024);
            // Built incrementally (targets becoming used one by one, in random order): the
            // same grid.
            let mut t0 = t.clone();
            let mut late = Vec::new();
            for (j, x) in t0.iter_mut().enumerate() {
                if x.tnr != -1 && rng.next() < 0.5 {
                    x.tnr = -1;
                    late.push(j);
                }
            }
            let mut inc = UsedTargets::new(&t0, 1280, 1024);
            late.reverse();
            for &j in &late {
                inc.insert(j, t[j].x, t[j].y, t[j].tnr);
                inc.insert(j, t[j].x, t[j].y, t[j].tnr); // twice: no duplicate
            }
            assert_eq!(inc, used, "scene {scene}: incremental grid");
            for _ in 0..50 {
                let (cx, cy) = (rng.next() * 1400.0 - 60.0, rng.next() * 1100.0 - 40.0);
                let q = Quader {
                    left: rng.next() * 300.0,
                    right: rng.next() * 300.0,
                    up: rng.next() * 300.0,
                    down: rng.next() * 300.0,
                };
                let plain = candsearch_in_pix(&t, cx, cy, &q, &cpar);
                assert_eq!(candsearch_in_pix_used(&t, &used, cx, cy, &q, &cpar), plain);
                let f = rng.next();
                let q_in = Quader {
                    left: q.left * f,
                    right: q.right * f,
                    up: q.up * f,
                    down: q.down * f,
                };
                if let Some(p) = candsearch_in_pix_inner(&t, &used, cx, cy, &q_in, &cpar) {
                    assert_eq!(p, plain.0, "scene {scene}");
                    inner_used += 1;
                }
            }
        }
        assert!(
            inner_used > 100,
            "the inner search was conclusive {inner_used} times"
        );
    }

    /// A random scene: `n` y-sorted targets on a coarse grid (ties and targets on window
    /// edges are frequent), half of them used.
    fn scene(rng: &mut Lcg, n: usize, grid: f64) -> Vec<Target> {
        let mut t: Vec<Target> = (0..n)
            .map(|i| Target {
                pnr: i as i32,
                x: (rng.next() * 1280.0 * grid).round() / grid,
                y: (rng.next() * 1024.0 * grid).round() / grid,
                n: 1,
                nx: 1,
                ny: 1,
                sumg: 1,
                tnr: if rng.next() < 0.5 { -1 } else { i as i32 },
            })
            .collect();
        t.sort_by(|a, b| a.y.total_cmp(&b.y));
        t
    }

    /// The guarded searches on `scenes` random scenes of `n0 + [0, span)` targets (see
    /// the callers): `(decided, refused)` counts of the outer, inner and rest searches (and
    /// the rest searches decided by the cells where the scan refused).
    fn guarded_cases(seed: u64, scenes: usize, n0: usize, span: f64) -> ([usize; 4], [usize; 3]) {
        let cpar = tests_cpar();
        let mut rng = Lcg(seed);
        let (mut decided, mut refused) = ([0usize; 4], [0usize; 3]);
        for scene_no in 0..scenes {
            let grid = [1.0, 4.0, 64.0][scene_no % 3];
            let n = n0 + (rng.next() * span) as usize;
            let mut t = scene(&mut rng, n, grid);
            if scene_no % 4 >= 2 {
                // Few unused targets (as in the tracker): the rest search's empty-window
                // shortcut decides most searches.
                for (i, x) in t.iter_mut().enumerate() {
                    if rng.next() < 0.97 {
                        x.tnr = i as i32;
                    }
                }
            }
            let used = UsedTargets::new(&t, 1280, 1024);
            let unused = UnusedCells::new(&t, 1280, 1024);
            let e = [0.05, 1e-4, 1e-7][scene_no % 3];
            for _ in 0..40 {
                let p = [rng.next() * 1400.0 - 60.0, rng.next() * 1100.0 - 40.0];
                let corners: Vec<(f64, f64)> = (0..8)
                    .map(|_| {
                        (
                            p[0] + (rng.next() - 0.5) * 400.0,
                            p[1] + (rng.next() - 0.5) * 400.0,
                        )
                    })
                    .collect();
                let mut jit = || (rng.next() * 2.0 - 1.0) * e;
                let p_f = [p[0] + jit(), p[1] + jit()];
                let c_f: Vec<(f64, f64)> = corners
                    .iter()
                    .map(|&(x, y)| (x + jit(), y + jit()))
                    .collect();
                // exact: liboptv's search on the full quader
                let q = quader_from_corners(corners.iter().copied(), p, &cpar);
                let plain = candsearch_in_pix(&t, p[0], p[1], &q, &cpar).0;
                let g = Guard::new(e, e, e);
                let q_f = quader_from_corners(c_f.iter().copied(), p_f, &cpar);
                let near =
                    candsearch_in_pix_guarded(&t, &used, p_f[0], p_f[1], &q_f, &cpar, &g, false);
                if let Some(nr) = near {
                    // The grid's copies: the targets' particles, the 4th one's distance.
                    for (&ix, &tnr) in nr.ix.iter().zip(&nr.tnr) {
                        let want = usize::try_from(ix).map_or(TR_UNUSED, |i| t[i].tnr);
                        assert_eq!(tnr, want, "scene {scene_no} tnr");
                    }
                    let d2 = usize::try_from(nr.ix[3]).map_or(f64::INFINITY, |i| {
                        (p_f[0] - t[i].x) * (p_f[0] - t[i].x)
                            + (p_f[1] - t[i].y) * (p_f[1] - t[i].y)
                    });
                    assert_eq!(nr.d2_4.to_bits(), d2.to_bits(), "scene {scene_no} d4");
                }
                match near.map(|nr| nr.ix) {
                    Some(r) => {
                        assert_eq!(r, plain, "scene {scene_no} outer");
                        decided[0] += 1;
                    }
                    None => refused[0] += 1,
                }
                // inner: 2 of the corners
                let q_in = quader_from_corners([c_f[1], c_f[6]], p_f, &cpar);
                match candsearch_in_pix_guarded(&t, &used, p_f[0], p_f[1], &q_in, &cpar, &g, true)
                    .map(|r| r.ix)
                {
                    Some(r) => {
                        assert_eq!(r, plain, "scene {scene_no} inner");
                        decided[1] += 1;
                    }
                    None => refused[1] += 1,
                }
                // rest: ±3 px around the centre
                let q3 = Quader {
                    left: ADD_PART,
                    right: ADD_PART,
                    up: ADD_PART,
                    down: ADD_PART,
                };
                let plain = candsearch_in_pix_rest(&t, p[0], p[1], &q3, &cpar);
                let g = Guard::new(e, 0.0, 0.0);
                let none = UnusedCells::default();
                let without =
                    candsearch_in_pix_rest_guarded(&t, &none, p_f[0], p_f[1], &q3, &cpar, &g);
                match without {
                    Some(r) => {
                        assert_eq!(r, plain, "scene {scene_no} rest");
                        decided[2] += 1;
                    }
                    None => refused[2] += 1,
                }
                // With the unused-target cells: the same result, or a decision where the
                // scan refused (an empty window needs no scan start).
                match candsearch_in_pix_rest_guarded(&t, &unused, p_f[0], p_f[1], &q3, &cpar, &g) {
                    Some(r) => {
                        assert_eq!(r, plain, "scene {scene_no} rest (cells)");
                        if without.is_none() {
                            decided[3] += 1;
                        }
                    }
                    None => assert!(without.is_none(), "scene {scene_no}: cells refused"),
                }
                if plain != PT_UNUSED {
                    let tj = &t[plain as usize];
                    assert!(
                        unused.maybe_any(tj.x, tj.x, tj.y, tj.y),
                        "scene {scene_no} cell"
                    );
                }
            }
        }
        (decided, refused)
    }

    /// [`UsedTargets::visit_ring_runs`] visits exactly [`UsedTargets::visit_ring`]'s cells'
    /// entries (each once) for centres inside and outside the cell range.
    #[test]
    fn ring_runs_cover_the_ring_cells() {
        let mut rng = Lcg(5);
        let t = scene(&mut rng, 3000, 4.0);
        let used = UsedTargets::new(&t, 1280, 1024);
        let mut checked = 0;
        for _ in 0..300 {
            let mut pick = |n: usize| (rng.next() * n as f64) as usize;
            let (ci, cj) = (pick(used.gw), pick(used.gh));
            let (mut c0, mut c1) = (pick(used.gw), pick(used.gw));
            let (mut r0, mut r1) = (pick(used.gh), pick(used.gh));
            if c0 > c1 {
                std::mem::swap(&mut c0, &mut c1);
            }
            if r0 > r1 {
                std::mem::swap(&mut r0, &mut r1);
            }
            for r in 0..used.gw.max(used.gh) {
                let mut want = Vec::new();
                used.visit_ring((ci, cj), r, (c0, c1), (r0, r1), &mut |col, row| {
                    want.extend(used.cell(row * used.gw + col).iter().map(|e| e.j));
                });
                let mut got = Vec::new();
                used.visit_ring_runs((ci, cj), r, (c0, c1), (r0, r1), |run| {
                    got.extend(run.iter().map(|e| e.j));
                });
                want.sort_unstable();
                got.sort_unstable();
                assert_eq!(got, want, "centre ({ci}, {cj}), r {r}");
                checked += usize::from(!want.is_empty());
            }
        }
        assert!(checked > 1000, "{checked}");
    }

    #[test]
    fn guarded_searches_equal_the_exact_scan_or_refuse() {
        // The exact centre, corners and quader are perturbed by up to `e` (as a fast
        // projection would be); the guarded searches on the perturbed values must return
        // the plain scan's result on the exact ones, or None. Large `e` and coarse grids
        // make the refusals frequent enough to be exercised. Below
        // SCAN_START_HARMLESS_BELOW targets the scan start never refuses, so the rest
        // search refuses only on ties and window borders (rare).
        let (decided, refused) = guarded_cases(4242, 300, 20, 1500.0);
        for k in 0..3 {
            let min_refused = if k == 2 { 0 } else { 20 };
            assert!(
                decided[k] > 1000 && refused[k] > min_refused,
                "{k}: {decided:?} {refused:?}"
            );
        }
    }

    /// [`guarded_searches_equal_the_exact_scan_or_refuse`] with at least
    /// [`SCAN_START_HARMLESS_BELOW`] targets: the scan start is computed and guarded.
    #[test]
    fn guarded_searches_on_many_targets() {
        let (decided, refused) = guarded_cases(77, 24, SCAN_START_HARMLESS_BELOW, 2000.0);
        for k in 0..3 {
            assert!(
                decided[k] > 50 && refused[k] > 5,
                "{k}: {decided:?} {refused:?}"
            );
        }
        assert!(
            decided[3] > 5,
            "cells decided where the scan refused: {decided:?}"
        );
    }

    #[test]
    fn sort_candidates_equals_liboptv_loops() {
        let mut rng = Lcg(99);
        for case in 0..20000 {
            let num_cams = 1 + case % 4;
            let mut items = [FoundPix::default(); MAX_CAMS * MAX_CANDS];
            let generic = case % 2 == 1;
            let nvals = 1 + (rng.next() * 8.0) as i32;
            for (k, it) in items.iter_mut().enumerate().take(num_cams * MAX_CANDS) {
                let v = (rng.next() * (nvals + 1) as f64) as i32 - 1;
                it.ftnr = v;
                if generic {
                    // arbitrary start state: any freq, any whichcam bits
                    it.freq = (rng.next() * 4.0) as i32 - 1;
                    for w in it.whichcam.iter_mut() {
                        *w = (rng.next() * 3.0) as i32;
                    }
                } else if v != TR_UNUSED {
                    // as the tracker fills them
                    it.whichcam[k / MAX_CANDS] = 1;
                }
            }
            let mut a = items;
            let mut b = items;
            let na = sort_candidates_by_freq(&mut a, num_cams);
            let nb = sort_candidates_by_freq_reference(&mut b, num_cams);
            assert_eq!((na, a), (nb, b), "case {case}: {items:?}");
        }
    }

    /// [`rank_candidates`] equals liboptv's loops on entries built as the tracker builds
    /// them (each filled slot marks its own camera; `-1` particles included), with many
    /// duplicates within and across cameras.
    #[test]
    fn rank_candidates_equals_liboptv_loops() {
        let mut rng = Lcg(7);
        let mut kept_hist = [0usize; 6];
        for case in 0..40000 {
            let num_cams = 1 + case % 4;
            let nvals = 1 + (rng.next() * 10.0) as i32;
            let mut tnr = [[TR_UNUSED; MAX_CANDS]; MAX_CAMS];
            let mut items = [FoundPix::default(); MAX_CAMS * MAX_CANDS];
            for cam in 0..MAX_CAMS {
                for k in 0..MAX_CANDS {
                    if rng.next() < 0.15 {
                        continue; // PT_UNUSED slot: ftnr TR_UNUSED, no whichcam
                    }
                    let v = (rng.next() * (nvals + 1) as f64) as i32 - 1;
                    tnr[cam][k] = v;
                    let it = &mut items[cam * MAX_CANDS + k];
                    it.ftnr = v;
                    it.whichcam[cam] = 1;
                }
            }
            let mut want = items;
            let nw = sort_candidates_by_freq_reference(&mut want, num_cams);
            let (got, ng) = rank_candidates(&tnr, num_cams);
            assert_eq!((ng, &got[..ng]), (nw, &want[..nw]), "case {case}: {tnr:?}");
            kept_hist[ng.min(5)] += 1;
        }
        assert!(kept_hist.iter().all(|&c| c > 100), "{kept_hist:?}");
    }

    fn tests_cpar() -> ControlParams {
        let mut c = crate::formats::par::parse_control_par(
            std::path::Path::new("ptv.par"),
            "1\nimg/c1\ncal/c1\n1\n0\n1\n1280\n1024\n0.01\n0.01\n0\n1\n1\n1\n1\n",
        )
        .unwrap();
        c.imx = 1280;
        c.imy = 1024;
        c
    }
}
