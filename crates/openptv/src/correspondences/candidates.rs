//! The epipolar candidate search (liboptv's `find_candidate`, epi.c), in two equal forms:
//!
//! * [`find_candidate`]: liboptv's linear scan of the x-sorted flat coordinates from a
//!   binary-searched start to the end of the segment's x-range (cost grows with the number of
//!   targets per query);
//! * [`CandidateGrid`]: the same candidates in the same order from a uniform grid over the
//!   sensor, visiting only the cells the epipolar band crosses (cost per query independent of
//!   the number of targets outside the band).
//!
//! Both apply exactly liboptv's tests, in its order and with its strictness: the segment's
//! bounding box widened by `eps0`, the distance to the line (`< eps0`), the four quality ratios
//! (`qn >= cn`, `qnx >= cnx`, `qny >= cny`, `qsumg > csumg`, written as liboptv's rejections so
//! that NaN ratios pass as they do there) and the truncation at the `max` first passing
//! candidates in x-sorted order (`MAXCAND = 200` in liboptv). They also reproduce liboptv's
//! start index (the approximate binary search minus 12), so a candidate that liboptv's scan
//! would skip is skipped here too.

use crate::camera::Calibration;
use crate::params::{ControlParams, VolumeParams};
use crate::target::Target;
use crate::transforms::correct_brown_affine;

use super::FlatCoord;

/// One candidate of an epipolar search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Index into the searched camera's x-sorted flat coordinates (not a target number;
    /// `u32`, as the grid's items, so that a candidate takes 16 bytes).
    pub index: u32,
    /// Distance from the epipolar line, flat mm.
    pub dist: f64,
    /// liboptv's correlation score: `(4 qsumg + 2 qn + qnx + qny) * (sumg1 + sumg2)`.
    pub corr: f64,
}

/// The sensor's extent in flat mm (liboptv: image corners minus the principal point, passed
/// through `correct_brown_affin`), used to reject epipolar segments off the sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorBounds {
    /// Minimum flat x, mm.
    pub xmin: f64,
    /// Maximum flat x, mm.
    pub xmax: f64,
    /// Minimum flat y, mm.
    pub ymin: f64,
    /// Maximum flat y, mm.
    pub ymax: f64,
}

impl SensorBounds {
    /// The bounds of camera `cal` with the image size and pixel pitch of `cpar`.
    pub fn new(cpar: &ControlParams, cal: &Calibration) -> SensorBounds {
        let (imx, imy) = (cpar.imx as f64, cpar.imy as f64);
        let xmin = -cpar.pix_x * imx / 2.0 - cal.int.xh;
        let xmax = cpar.pix_x * imx / 2.0 - cal.int.xh;
        let ymin = -cpar.pix_y * imy / 2.0 - cal.int.yh;
        let ymax = cpar.pix_y * imy / 2.0 - cal.int.yh;
        let (xmin, ymin) = correct_brown_affine(xmin, ymin, &cal.added);
        let (xmax, ymax) = correct_brown_affine(xmax, ymax, &cal.added);
        SensorBounds {
            xmin,
            xmax,
            ymin,
            ymax,
        }
    }
}

/// An epipolar segment prepared as liboptv does: line `y = m x + b` from the original end
/// points, then the coordinates ordered so that `xa <= xb` and `ya <= yb`.
#[derive(Debug, Clone, Copy)]
struct Band {
    m: f64,
    b: f64,
    xa: f64,
    xb: f64,
    ya: f64,
    yb: f64,
    tol: f64,
    /// `sqrt(m * m + 1)` (liboptv recomputes it per target; same value).
    norm: f64,
}

impl Band {
    /// `None` when the segment lies off the sensor (liboptv returns -1).
    fn new(seg: ((f64, f64), (f64, f64)), tol: f64, bounds: &SensorBounds) -> Option<Band> {
        let ((mut xa, mut ya), (mut xb, mut yb)) = seg;
        if xa == xb {
            xb += 1e-10;
        }
        let m = (yb - ya) / (xb - xa);
        let b = ya - m * xa;
        if xa > xb {
            std::mem::swap(&mut xa, &mut xb);
        }
        if ya > yb {
            std::mem::swap(&mut ya, &mut yb);
        }
        if !(xb > bounds.xmin && xa < bounds.xmax && yb > bounds.ymin && ya < bounds.ymax) {
            return None;
        }
        Some(Band {
            m,
            b,
            xa,
            xb,
            ya,
            yb,
            tol,
            norm: (m * m + 1.0).sqrt(),
        })
    }

    /// liboptv's geometric tests on one coordinate; the distance when it passes.
    #[inline]
    fn distance(&self, c: &FlatCoord) -> Option<f64> {
        self.distance_xy(c.x, c.y)
    }

    #[inline]
    fn distance_xy(&self, x: f64, y: f64) -> Option<f64> {
        let tol = self.tol;
        if !(y > self.ya - tol && y < self.yb + tol) {
            return None;
        }
        if !(x > self.xa - tol && x < self.xb + tol) {
            return None;
        }
        let d = ((y - self.m * x - self.b) / self.norm).abs();
        if d < tol {
            Some(d)
        } else {
            None
        }
    }
}

/// The distance (flat mm) of `(x, y)` from the band of segment `seg` as liboptv's search
/// computes it, `None` where the search would reject the point (or the segment is off the
/// sensor).
pub(crate) fn exact_distance(
    seg: ((f64, f64), (f64, f64)),
    tol: f64,
    bounds: &SensorBounds,
    x: f64,
    y: f64,
) -> Option<f64> {
    Band::new(seg, tol, bounds)?.distance_xy(x, y)
}

/// `a > b` (false when either is NaN), the form of every guarded test.
#[inline]
fn gt(a: f64, b: f64) -> bool {
    a > b
}

/// Largest margin (flat mm) the guarded search accepts on its tests: far below
/// [`CELL_SLACK_MM`], so the cells visited around the fast band hold every coordinate that
/// passes the exact band's tests.
const GUARD_MAX_MM: f64 = 1e-8;

/// A band from fast end points (within `delta` mm per coordinate of the exact ones), with
/// the margins that make its decisions certain: `g` for comparisons of coordinates with the
/// band's (widened) bounding box and the sensor bounds, `ed` for the distance to the line.
#[derive(Debug, Clone, Copy)]
struct GuardedBand {
    band: Band,
    g: f64,
    ed: f64,
    /// `|y - m x - b|` above this: certainly `d - tol > ed` (rejected without the division).
    rej: f64,
}

impl GuardedBand {
    /// `Err(())`: a decision the margins cannot settle (use the exact end points);
    /// `Ok(None)`: off the sensor (certainly, as liboptv's -1).
    ///
    /// Margins: the exact and fast end points differ by at most `r = sqrt 2 delta`
    /// (Euclidean); thresholds `xa - tol` etc. by `delta` plus their roundings, covered by
    /// `g = 2 delta + 1e-12` (coordinates below 1000 mm, 4 ulp of which are 4.5e-13). The
    /// signed distance of `P` to the line `AB` moves by at most `r (|P - A| + |P - B|) /
    /// |AB|` to first order when `A` and `B` move by `r`; within the widened bounding box
    /// `|P - A| + |P - B| <= 2 (L + 2 sqrt 2 tol) + 2 r`, with `L - 2 r` bounding the exact
    /// length from below and 1 % for the second order (`r < 1e-3 L` required); both
    /// evaluations of liboptv's `|y - m x - b| / sqrt(m^2 + 1)` are within `384 eps (|P| +
    /// |A| + |B|)` of the true distance of their end points (the `m` and `b` roundings,
    /// with `|b| / sqrt(m^2 + 1) <= |ya| + |xa|`), so `ed` adds `768 eps (mag + tol)`.
    fn new(
        seg: ((f64, f64), (f64, f64)),
        delta: f64,
        tol: f64,
        bounds: &SensorBounds,
    ) -> Result<Option<GuardedBand>, ()> {
        let ((xa, ya), (xb, yb)) = seg;
        let mag = xa.abs().max(ya.abs()).max(xb.abs()).max(yb.abs());
        if !(mag < 1e3 && delta >= 0.0 && tol.is_finite()) {
            return Err(());
        }
        let g = 2.0 * delta + 1e-12;
        // liboptv's `xa == xb` adjustment must be taken (or not) by both.
        if (xa - xb).abs() <= g {
            return Err(());
        }
        let (xlo, xhi) = (xa.min(xb), xa.max(xb));
        let (ylo, yhi) = (ya.min(yb), ya.max(yb));
        for (v, t) in [
            (xhi, bounds.xmin),
            (xlo, bounds.xmax),
            (yhi, bounds.ymin),
            (ylo, bounds.ymax),
        ] {
            if !gt((v - t).abs(), g) {
                return Err(());
            }
        }
        let Some(band) = Band::new(seg, tol, bounds) else {
            return Ok(None);
        };
        let len = ((xb - xa) * (xb - xa) + (yb - ya) * (yb - ya)).sqrt();
        let r = std::f64::consts::SQRT_2 * delta * (1.0 + 1e-15);
        if !gt(1e-3 * len, r) {
            return Err(());
        }
        let reach = 2.0 * (len + 2.0 * std::f64::consts::SQRT_2 * tol) + 2.0 * r;
        let ed = 1.01 * r * reach / (len - 2.0 * r) + 768.0 * f64::EPSILON * (mag + tol);
        if !(g <= GUARD_MAX_MM && ed <= GUARD_MAX_MM) {
            return Err(());
        }
        // |num| > rej >= (tol + ed) norm (1 + 1e-9) (1 - 4 eps) gives fl(|num| / norm) - tol
        // > ed + (tol + ed) 1e-9 / 2, so the rounded difference still exceeds ed.
        let rej = (tol + ed) * band.norm * (1.0 + 1e-9);
        Ok(Some(GuardedBand { band, g, ed, rej }))
    }

    /// [`Band::distance_xy`] with every comparison checked against its margin: `Err(())`
    /// when one cannot be settled, else the exact band's outcome (the distance being the
    /// fast band's, within `ed` of the exact one).
    #[inline]
    fn distance_xy(&self, x: f64, y: f64) -> Result<Option<f64>, ()> {
        let (b, g) = (&self.band, self.g);
        let tol = b.tol;
        // Most visited coordinates are certainly too far from the line: then the exact
        // tests reject them too, whichever fails first.
        let num = y - b.m * x - b.b;
        if gt(num.abs(), self.rej) {
            return Ok(None);
        }
        let d = (num / b.norm).abs();
        if gt(d - tol, self.ed) {
            return Ok(None);
        }
        // Each test as liboptv's, in its order; a NaN coordinate fails both alike.
        for (v, lo, hi) in [(y, b.ya - tol, b.yb + tol), (x, b.xa - tol, b.xb + tol)] {
            if !((v - lo).abs() > g || v.is_nan()) {
                return Err(());
            }
            if !gt(v, lo) {
                return Ok(None);
            }
            if !gt((v - hi).abs(), g) {
                return Err(());
            }
            if !gt(hi, v) {
                return Ok(None);
            }
        }
        if !gt((d - tol).abs(), self.ed) {
            return Err(());
        }
        Ok((d < tol).then_some(d))
    }
}

/// liboptv's quality ratio of two integer properties (`0/0` is NaN, as in C); the
/// reference of [`score_props`]'s form.
#[cfg(test)]
fn ratio(a: i32, b: i32) -> f64 {
    if a < b {
        a as f64 / b as f64
    } else {
        b as f64 / a as f64
    }
}

/// A target's blob statistics `[n, nx, ny, sumg]`.
type Props = [i32; 4];

#[inline]
fn props(t: &Target) -> Props {
    [t.n, t.nx, t.ny, t.sumg]
}

/// liboptv's quality tests and correlation score of target `t` against reference `r`.
#[inline]
fn score(r: &Target, t: &Target, vpar: &VolumeParams) -> Option<f64> {
    score_props(&props(r), &props(t), vpar)
}

///
/// The four [`ratio`]s as `min / max` (the same operands: `a < b` gives `a / b`, else `b
/// / a`), written over arrays so that the divisions are done two at a time (`divpd`;
/// correctly rounded like `divsd`, so bit-equal).
#[inline(always)]
fn score_props(r: &Props, t: &Props, vpar: &VolumeParams) -> Option<f64> {
    let num: [f64; 4] = std::array::from_fn(|k| r[k].min(t[k]) as f64);
    let den: [f64; 4] = std::array::from_fn(|k| r[k].max(t[k]) as f64);
    let [qn, qnx, qny, qsumg]: [f64; 4] = std::array::from_fn(|k| num[k] / den[k]);
    let (rsumg, tsumg) = (r[3], t[3]);
    if qn < vpar.cn || qnx < vpar.cnx || qny < vpar.cny || qsumg <= vpar.csumg {
        return None;
    }
    // C adds the two ints (wrapping on overflow) before converting.
    let sum = rsumg.wrapping_add(tsumg) as f64;
    Some((4.0 * qsumg + 2.0 * qn + qnx + qny) * sum)
}

/// Sorts the geometric candidates `(index, distance)` by index (each index occurs once: a
/// coordinate is in one cell of a layout, each cell visited once, so any sort gives the
/// same order). The visits come in runs of ascending indices (the cells of a strip, the
/// strips mostly in x order), so an insertion sort is cheap; after `4 len + 16` moves it
/// hands over to `sort_unstable` (the steep bands walked against the x order).
fn sort_by_index(v: &mut [(u32, f64)]) {
    let mut budget = 4 * v.len() + 16;
    for i in 1..v.len() {
        let e = v[i];
        let mut j = i;
        while j > 0 && v[j - 1].0 > e.0 {
            if budget == 0 {
                v[j] = e;
                v.sort_unstable_by_key(|e| e.0);
                return;
            }
            budget -= 1;
            v[j] = v[j - 1];
            j -= 1;
        }
        v[j] = e;
    }
}

/// liboptv's start index of the scan: an approximate binary search for `xa - tol`, minus 12.
fn scan_start(crd: &[FlatCoord], x_from: f64) -> usize {
    let num = crd.len() as isize;
    let mut j0 = num / 2;
    let mut dj = num / 4;
    while dj > 1 {
        if crd[j0 as usize].x < x_from {
            j0 += dj;
        } else {
            j0 -= dj;
        }
        dj /= 2;
    }
    (j0 - 12).max(0) as usize
}

/// [`scan_start`] with every comparison at least `g` from its threshold (`Err(())`
/// otherwise), so that a threshold within `g / 2` gives the same start.
///
/// Written without data-dependent branches (the step's sign and the certainty flag are
/// selects; the walk goes on after an uncertain comparison and its result is then
/// discarded): the comparisons of a binary search are unpredictable, and each mispredicted
/// branch cost more than the whole step. Every path of the walk, whatever the outcomes,
/// stays within `0..num` (the steps `num/4, num/8, ..` sum to less than `num/2`), as in
/// [`scan_start`].
fn scan_start_guarded(crd: &[FlatCoord], x_from: f64, g: f64) -> Result<usize, ()> {
    let num = crd.len() as isize;
    let mut j0 = num / 2;
    let mut dj = num / 4;
    let mut certain = true;
    while dj > 1 {
        let x = crd[j0 as usize].x;
        certain &= (x - x_from).abs() > g || x.is_nan();
        j0 += if x < x_from { dj } else { -dj };
        dj /= 2;
    }
    if certain {
        Ok((j0 - 12).max(0) as usize)
    } else {
        Err(())
    }
}

/// Outcome of one search: the candidates were appended to the output vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchOutcome {
    /// The segment lies off the sensor (liboptv's -1); nothing appended.
    OffSensor,
    /// All candidates were appended.
    Complete,
    /// The limit was reached: only the first `max` candidates were appended.
    Truncated,
}

/// liboptv's `find_candidate`: the targets of camera 2 near the epipolar segment `seg`
/// (flat mm, `((x, y) at Zmin, (x, y) at Zmax)`), appended to `out` in x-sorted order.
///
/// `crd` are camera 2's flat coordinates **sorted by x** (as [`super::flat_coords`] makes
/// them), whose `pnr` index `targets`; `reference` is the camera-1 target. At most `max`
/// candidates (`Some(MAXCAND)` in liboptv); `None` for no limit.
#[allow(clippy::too_many_arguments)]
pub fn find_candidate(
    crd: &[FlatCoord],
    targets: &[Target],
    seg: ((f64, f64), (f64, f64)),
    reference: &Target,
    vpar: &VolumeParams,
    bounds: &SensorBounds,
    max: Option<usize>,
    out: &mut Vec<Candidate>,
) -> SearchOutcome {
    let Some(band) = Band::new(seg, vpar.eps0, bounds) else {
        return SearchOutcome::OffSensor;
    };
    let max = max.unwrap_or(usize::MAX);
    let mut count = 0;
    for (j, c) in crd
        .iter()
        .enumerate()
        .skip(scan_start(crd, band.xa - band.tol))
    {
        if c.x > band.xb + band.tol {
            break;
        }
        let Some(dist) = band.distance(c) else {
            continue;
        };
        let Some(corr) = score(reference, &targets[c.pnr], vpar) else {
            continue;
        };
        if count >= max {
            return SearchOutcome::Truncated;
        }
        out.push(Candidate {
            index: j as u32,
            dist,
            corr,
        });
        count += 1;
    }
    SearchOutcome::Complete
}

/// Extra margin (flat mm) added around the band when choosing grid cells, far above the
/// rounding error of liboptv's distance test; the exact test then decides.
const CELL_SLACK_MM: f64 = 1e-7;

/// A uniform grid over one camera's x-sorted flat coordinates, giving [`find_candidate`]'s
/// result while visiting only the cells crossed by the epipolar band.
///
/// Two layouts of the same coordinates, each in strips [`STRIP`] times as wide as the base
/// cell size `h` and cut across into cells [`FINE`] times finer: columns (`x` strips cut in
/// `y`) for the bands with slope `|m| <= 1`, rows (`y` strips cut in `x`) for the steeper
/// ones. A band is walked strip by strip, and in each strip the cells it covers are one
/// contiguous range: wide strips mean few ranges per search, fine cells few coordinates
/// outside the band.
#[derive(Debug, Clone, Default)]
pub struct CandidateGrid {
    x0: f64,
    y0: f64,
    /// Strip width (mm) and its inverse.
    sw: f64,
    inv_sw: f64,
    /// Cell size across a strip (mm) and its inverse. Cells are found by multiplication
    /// with the inverses: any monotone cell function gives the same visits, since the
    /// band's cell ranges are computed with the same function and the band is widened by
    /// [`CELL_SLACK_MM`], far above the roundings.
    cw: f64,
    inv_cw: f64,
    /// Strips and cells per strip: `(x strips, y cells)` of the columns, `(y strips, x
    /// cells)` of the rows.
    col_dims: (usize, usize),
    row_dims: (usize, usize),
    /// `items[start[c]..start[c+1]]` = (index, x, y) of the coordinates in row cell `c = ry
    /// nfx + fx` (row strip `ry`, fine x cell `fx`), indices ascending.
    start: Vec<u32>,
    items: Vec<(u32, f64, f64)>,
    /// The same for the column cells `c = cx nfy + fy`.
    cstart: Vec<u32>,
    citems: Vec<(u32, f64, f64)>,
    /// Blob statistics of the target behind each coordinate, in coordinate order.
    props: Vec<Props>,
    /// Build scratch: cell of each coordinate.
    fill: Vec<u32>,
    /// Build scratch: next free slot per cell.
    next: Vec<u32>,
}

/// Strip width / base cell size.
const STRIP: f64 = 2.0;
/// Base cell size / cell size across a strip.
const FINE: f64 = 2.0;

/// `floor((v - v0) * inv)`, clamped to `0..n` (`as usize` truncates towards zero and
/// saturates negatives and NaN at 0: the floor here). Monotone in `v`.
#[inline]
fn cell_of(v: f64, v0: f64, inv: f64, n: usize) -> usize {
    (((v - v0) * inv) as usize).min(n - 1)
}

/// Counting sort of the coordinates into cells: `cells[j]` is coordinate `j`'s cell
/// (`u32::MAX`: none), giving `items[start[c]..start[c + 1]]` = (index, x, y) of cell `c`'s
/// coordinates, indices ascending. `next` is scratch.
fn bucket(
    cells: &[u32],
    ncells: usize,
    crd: &[FlatCoord],
    start: &mut Vec<u32>,
    items: &mut Vec<(u32, f64, f64)>,
    next: &mut Vec<u32>,
) {
    start.clear();
    start.resize(ncells + 1, 0);
    for &c in cells.iter().filter(|&&c| c != u32::MAX) {
        start[c as usize + 1] += 1;
    }
    for k in 0..ncells {
        start[k + 1] += start[k];
    }
    next.clear();
    next.extend_from_slice(&start[..ncells]);
    items.clear();
    items.resize(start[ncells] as usize, (0, 0.0, 0.0));
    for (j, &c) in cells.iter().enumerate() {
        if c != u32::MAX {
            let slot = &mut next[c as usize];
            items[*slot as usize] = (j as u32, crd[j].x, crd[j].y);
            *slot += 1;
        }
    }
}

impl CandidateGrid {
    /// Builds the grid for `crd` (x-sorted; `pnr` indexing `targets`), sized for band
    /// half-width `tol` (flat mm).
    pub fn new(crd: &[FlatCoord], targets: &[Target], tol: f64) -> CandidateGrid {
        let mut g = CandidateGrid::default();
        g.rebuild(crd, targets, tol);
        g
    }

    /// [`CandidateGrid::new`] in place, reusing the grid's buffers.
    pub fn rebuild(&mut self, crd: &[FlatCoord], targets: &[Target], tol: f64) {
        let finite = || crd.iter().filter(|c| c.x.is_finite() && c.y.is_finite());
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for c in finite() {
            xmin = xmin.min(c.x);
            xmax = xmax.max(c.x);
            ymin = ymin.min(c.y);
            ymax = ymax.max(c.y);
        }
        let n = finite().count();
        self.start.clear();
        self.items.clear();
        self.cstart.clear();
        self.citems.clear();
        self.props.clear();
        if n == 0 {
            (self.x0, self.y0) = (0.0, 0.0);
            (self.sw, self.inv_sw, self.cw, self.inv_cw) = (1.0, 1.0, 1.0, 1.0);
            (self.col_dims, self.row_dims) = ((1, 1), (1, 1));
            self.start.extend([0, 0]);
            self.cstart.extend([0, 0]);
            return;
        }
        let (w, hgt) = (xmax - xmin, ymax - ymin);
        // Base cells about as wide as the band and holding about one target each.
        let mut h = (2.0 * tol)
            .max((w * hgt / n as f64).sqrt())
            .max(w.max(hgt) / 4096.0)
            .max(1e-6);
        let dims = |h: f64| {
            let (sw, cw) = (h * STRIP, h / FINE);
            (
                ((w / sw) as usize + 1, (hgt / cw) as usize + 1),
                ((hgt / sw) as usize + 1, (w / cw) as usize + 1),
            )
        };
        let cells = |(a, b): (usize, usize)| a * b;
        while cells(dims(h).0).max(cells(dims(h).1)) > 4 * n + 64 {
            h *= 2.0;
        }
        let (col, row) = dims(h);
        (self.x0, self.y0, self.col_dims, self.row_dims) = (xmin, ymin, col, row);
        (self.sw, self.cw) = (h * STRIP, h / FINE);
        (self.inv_sw, self.inv_cw) = (1.0 / self.sw, 1.0 / self.cw);
        self.props
            .extend(crd.iter().map(|c| props(&targets[c.pnr])));
        let mut fill = std::mem::take(&mut self.fill);
        let mut next = std::mem::take(&mut self.next);
        let finite = |c: &FlatCoord| c.x.is_finite() && c.y.is_finite();
        // Rows: y strips cut in x.
        fill.clear();
        fill.extend(crd.iter().map(|c| {
            if finite(c) {
                (self.row_strip(c.y) * row.1 + self.row_cell(c.x)) as u32
            } else {
                u32::MAX
            }
        }));
        bucket(
            &fill,
            cells(row),
            crd,
            &mut self.start,
            &mut self.items,
            &mut next,
        );
        // Columns: x strips cut in y.
        fill.clear();
        fill.extend(crd.iter().map(|c| {
            if finite(c) {
                (self.col_strip(c.x) * col.1 + self.col_cell(c.y)) as u32
            } else {
                u32::MAX
            }
        }));
        bucket(
            &fill,
            cells(col),
            crd,
            &mut self.cstart,
            &mut self.citems,
            &mut next,
        );
        self.fill = fill;
        self.next = next;
    }

    /// Column strip of `x`.
    #[inline]
    fn col_strip(&self, x: f64) -> usize {
        cell_of(x, self.x0, self.inv_sw, self.col_dims.0)
    }

    /// Cell of `y` within a column strip.
    #[inline]
    fn col_cell(&self, y: f64) -> usize {
        cell_of(y, self.y0, self.inv_cw, self.col_dims.1)
    }

    /// Row strip of `y`.
    #[inline]
    fn row_strip(&self, y: f64) -> usize {
        cell_of(y, self.y0, self.inv_sw, self.row_dims.0)
    }

    /// Cell of `x` within a row strip.
    #[inline]
    fn row_cell(&self, x: f64) -> usize {
        cell_of(x, self.x0, self.inv_cw, self.row_dims.1)
    }

    /// Appends to `idx` (index, distance) of the coordinates passing liboptv's geometric
    /// tests, from the cells that the band around `band`'s line, clipped to its widened
    /// bounding box, touches.
    fn collect(&self, band: &Band, idx: &mut Vec<(u32, f64)>) {
        self.visit(band, |j, x, y| {
            if let Some(d) = band.distance_xy(x, y) {
                idx.push((j, d));
            }
        });
    }

    /// Calls `f(index, x, y)` for every coordinate in the cells that the band around
    /// `band`'s line, clipped to its widened bounding box, touches (with
    /// [`CELL_SLACK_MM`] to spare).
    fn visit(&self, band: &Band, mut f: impl FnMut(u32, f64, f64)) {
        self.visit_ranges(band, |items| {
            for &(j, x, y) in items {
                f(j, x, y);
            }
        });
    }

    /// [`CandidateGrid::visit`] by cell ranges: `f(items)` for each contiguous range of
    /// `(index, x, y)` the band touches, in the same order (strip by strip, in ascending
    /// x where the strips allow).
    fn visit_ranges(&self, band: &Band, mut f: impl FnMut(&[(u32, f64, f64)])) {
        let s = CELL_SLACK_MM;
        let (tol, m, b) = (band.tol, band.m, band.b);
        let (bx0, bx1) = (band.xa - tol - s, band.xb + tol + s);
        let (by0, by1) = (band.ya - tol - s, band.yb + tol + s);
        // The grid's extent (every coordinate lies below these, by far more than the
        // roundings: the strip and cell counts are `floor(extent / size) + 1`).
        let gx1 =
            self.x0 + (self.col_dims.0 as f64 * self.sw).min(self.row_dims.1 as f64 * self.cw);
        let gy1 =
            self.y0 + (self.row_dims.0 as f64 * self.sw).min(self.col_dims.1 as f64 * self.cw);
        if bx1 < self.x0 || by1 < self.y0 || bx0 > gx1 || by0 > gy1 {
            return;
        }
        let half = tol * (m * m + 1.0).sqrt();
        if m.abs() <= 1.0 {
            // Walk the column strips; in each, the cells the band covers (vertical
            // half-width `half`), contiguous in the column layout.
            let nfy = self.col_dims.1;
            let w = half + s + s * m.abs();
            for cx in self.col_strip(bx0)..=self.col_strip(bx1) {
                let xl = (self.x0 + cx as f64 * self.sw - s).max(bx0);
                let xr = (self.x0 + (cx + 1) as f64 * self.sw + s).min(bx1);
                let (y1, y2) = (m * xl + b, m * xr + b);
                let lo = (y1.min(y2) - w).max(by0);
                let hi = (y1.max(y2) + w).min(by1);
                if lo > hi || hi < self.y0 || lo > gy1 {
                    continue;
                }
                let (c0, c1) = (cx * nfy + self.col_cell(lo), cx * nfy + self.col_cell(hi));
                let range = self.cstart[c0] as usize..self.cstart[c1 + 1] as usize;
                f(&self.citems[range]);
            }
        } else {
            // Steep line: walk the row strips; x = (y - b) / m, horizontal half-width
            // half / |m|.
            let nfx = self.row_dims.1;
            let w = half / m.abs() + 2.0 * s;
            // With `m < 0` x falls as y rises: the strips from the top then, so that the
            // coordinates come mostly in ascending x (index) order, cheap to sort (the
            // visiting order is no part of any result: the searches sort what they keep).
            let (s0, s1) = (self.row_strip(by0), self.row_strip(by1));
            for t in 0..(s1 + 1).saturating_sub(s0) {
                let cy = if m < 0.0 { s1 - t } else { s0 + t };
                let yl = (self.y0 + cy as f64 * self.sw - s).max(by0);
                let yr = (self.y0 + (cy + 1) as f64 * self.sw + s).min(by1);
                let (x1, x2) = ((yl - b) / m, (yr - b) / m);
                let lo = (x1.min(x2) - w).max(bx0);
                let hi = (x1.max(x2) + w).min(bx1);
                if lo > hi || hi < self.x0 || lo > gx1 {
                    continue;
                }
                let (c0, c1) = (cy * nfx + self.row_cell(lo), cy * nfx + self.row_cell(hi));
                let range = self.start[c0] as usize..self.start[c1 + 1] as usize;
                f(&self.items[range]);
            }
        }
    }

    /// Same contract and result as [`find_candidate`] (the grid must have been built from
    /// `crd` and its targets); `scratch` is a reusable buffer.
    #[allow(clippy::too_many_arguments)]
    pub fn find(
        &self,
        crd: &[FlatCoord],
        seg: ((f64, f64), (f64, f64)),
        reference: &Target,
        vpar: &VolumeParams,
        bounds: &SensorBounds,
        max: Option<usize>,
        out: &mut Vec<Candidate>,
        scratch: &mut Vec<(u32, f64)>,
    ) -> SearchOutcome {
        let Some(band) = Band::new(seg, vpar.eps0, bounds) else {
            return SearchOutcome::OffSensor;
        };
        let max = max.unwrap_or(usize::MAX);
        scratch.clear();
        self.collect(&band, scratch);
        if scratch.is_empty() {
            return SearchOutcome::Complete;
        }
        sort_by_index(scratch);
        let first = scan_start(crd, band.xa - band.tol) as u32;
        self.take(first, reference, vpar, max, out, scratch)
    }

    /// [`CandidateGrid::find`] for a segment whose end points are within `delta` mm (per
    /// coordinate) of the exact ones (`flat_image_coord_fast`): `Some((outcome, ed))` when
    /// every decision of the search is certain, with exactly the exact search's outcome and
    /// candidates (the same indices and scores; distances within `ed` mm of the exact
    /// ones); `None` (nothing appended) when one is not: then search with the exact end
    /// points. `near` is scratch.
    ///
    /// The visited coordinates are first filtered without branches by the guarded band's
    /// first test (`|y - m x - b| > rej`: certainly rejected, [`GuardedBand::distance_xy`]
    /// returns `Ok(None)` for them), kept in visiting order; only the survivors (about
    /// half on test_cavity, most of them candidates) go through the full guarded tests, so
    /// the outcome is the unfiltered loop's.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn find_guarded(
        &self,
        crd: &[FlatCoord],
        seg: ((f64, f64), (f64, f64)),
        delta: f64,
        reference: &Target,
        vpar: &VolumeParams,
        bounds: &SensorBounds,
        max: Option<usize>,
        out: &mut Vec<Candidate>,
        scratch: &mut Vec<(u32, f64)>,
        near: &mut Vec<(u32, f64, f64)>,
    ) -> Option<(SearchOutcome, f64)> {
        let gb = match GuardedBand::new(seg, delta, vpar.eps0, bounds) {
            Err(()) => return None,
            Ok(None) => return Some((SearchOutcome::OffSensor, 0.0)),
            Ok(Some(gb)) => gb,
        };
        let max = max.unwrap_or(usize::MAX);
        scratch.clear();
        let (m, b, rej) = (gb.band.m, gb.band.b, gb.rej);
        let mut len = 0;
        self.visit_ranges(&gb.band, |items| {
            if near.len() < len + items.len() {
                near.resize(len + items.len(), (0, 0.0, 0.0));
            }
            let dst = &mut near[len..len + items.len()];
            let mut k = 0;
            for &it in items {
                // `GuardedBand::distance_xy`'s first test, same arithmetic.
                let num = it.2 - m * it.1 - b;
                dst[k] = it;
                k += !gt(num.abs(), rej) as usize;
            }
            len += k;
        });
        for &(j, x, y) in &near[..len] {
            match gb.distance_xy(x, y) {
                Ok(Some(d)) => scratch.push((j, d)),
                Ok(None) => {}
                Err(()) => return None,
            }
        }
        if scratch.is_empty() {
            return Some((SearchOutcome::Complete, gb.ed));
        }
        sort_by_index(scratch);
        let first = scan_start_guarded(crd, gb.band.xa - gb.band.tol, gb.g).ok()? as u32;
        Some((self.take(first, reference, vpar, max, out, scratch), gb.ed))
    }

    /// The quality tests and the truncation on the geometric candidates `scratch`
    /// (ascending index), from index `first` on.
    fn take(
        &self,
        first: u32,
        reference: &Target,
        vpar: &VolumeParams,
        max: usize,
        out: &mut Vec<Candidate>,
        scratch: &[(u32, f64)],
    ) -> SearchOutcome {
        let mut count = 0;
        let r = props(reference);
        for &(j, dist) in scratch.iter().filter(|e| e.0 >= first) {
            let Some(corr) = score_props(&r, &self.props[j as usize], vpar) else {
                continue;
            };
            if count >= max {
                return SearchOutcome::Truncated;
            }
            out.push(Candidate {
                index: j,
                dist,
                corr,
            });
            count += 1;
        }
        SearchOutcome::Complete
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The early-return form of [`scan_start_guarded`] (the reference: the code before the
    /// branch-free rewrite).
    fn scan_start_guarded_reference(crd: &[FlatCoord], x_from: f64, g: f64) -> Result<usize, ()> {
        let num = crd.len() as isize;
        let mut j0 = num / 2;
        let mut dj = num / 4;
        while dj > 1 {
            let x = crd[j0 as usize].x;
            if !((x - x_from).abs() > g || x.is_nan()) {
                return Err(());
            }
            if x < x_from {
                j0 += dj;
            } else {
                j0 -= dj;
            }
            dj /= 2;
        }
        Ok((j0 - 12).max(0) as usize)
    }

    #[test]
    fn index_sort_equals_sort_unstable() {
        // Unique indices in runs (as the cell visits give them), reversed runs and random
        // orders, lengths 0 to 300: the same order as `sort_unstable_by_key`.
        let mut state = 0x1234_5678_9abc_def1u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut handed_over = 0;
        for len in (0..60).chain([100, 200, 300]) {
            for shape in 0..3 {
                let mut idx: Vec<u32> = (0..len as u32).map(|k| k * 3 + 1).collect();
                match shape {
                    0 => {
                        for run in idx.chunks_mut(7) {
                            run.rotate_left(next() as usize % run.len().max(1));
                        }
                    }
                    1 => idx.reverse(),
                    _ => {
                        for k in (1..idx.len()).rev() {
                            idx.swap(k, next() as usize % (k + 1));
                        }
                    }
                }
                let mut v: Vec<(u32, f64)> = idx.iter().map(|&j| (j, j as f64 * 0.5)).collect();
                let mut want = v.clone();
                want.sort_unstable_by_key(|e| e.0);
                sort_by_index(&mut v);
                assert_eq!(v, want, "len {len} shape {shape}");
                handed_over += (shape == 1 && len > 20) as usize;
            }
        }
        assert!(handed_over > 10);
    }

    #[test]
    fn score_in_min_max_form_equals_liboptv_ratios() {
        // Reference: liboptv's `a < b ? a / b : b / a` per property ([`ratio`]), on random
        // and equal, zero and negative properties (0/0 NaN: compared by bits).
        let mut state = 0x0bad_cafe_dead_beefu64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let vpar = crate::correspondences::tests::vpar(0.2);
        let mut pass = 0;
        for _ in 0..20000 {
            let mut pick = || match next() % 8 {
                0 => 0,
                1 => -((next() % 5) as i32),
                2 => 7,
                _ => (next() % 60) as i32,
            };
            let r: Props = [pick(), pick(), pick(), pick()];
            let t: Props = [pick(), pick(), pick(), pick()];
            let q: Vec<f64> = (0..4).map(|k| ratio(r[k], t[k])).collect();
            let want = if q[0] < vpar.cn || q[1] < vpar.cnx || q[2] < vpar.cny || q[3] <= vpar.csumg
            {
                None
            } else {
                let sum = r[3].wrapping_add(t[3]) as f64;
                Some((4.0 * q[3] + 2.0 * q[0] + q[1] + q[2]) * sum)
            };
            let got = score_props(&r, &t, &vpar);
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{r:?} {t:?}");
            pass += got.is_some() as usize;
        }
        assert!(pass > 1000);
    }

    #[test]
    fn branch_free_guarded_scan_start_equals_the_early_return_form() {
        // x-sorted coordinates on a coarse lattice (many exact ties with the thresholds),
        // some NaN, thresholds on and between the lattice points, margins 0 and 1e-3.
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let (mut ok, mut err) = (0, 0);
        for num in (0..200).chain([511, 512, 513, 1145, 1548, 4096, 20000]) {
            let mut xs: Vec<f64> = (0..num).map(|_| (next() % 64) as f64 * 0.25).collect();
            xs.sort_by(|a, b| a.total_cmp(b));
            let mut crd: Vec<FlatCoord> = xs
                .iter()
                .enumerate()
                .map(|(pnr, &x)| FlatCoord { pnr, x, y: 0.0 })
                .collect();
            if num > 10 && next() % 3 == 0 {
                let k = (next() % num as u64) as usize;
                crd[k].x = f64::NAN;
            }
            for _ in 0..40 {
                let x_from = (next() % 140) as f64 * 0.125 - 0.5;
                for g in [0.0, 1e-3] {
                    let want = scan_start_guarded_reference(&crd, x_from, g);
                    assert_eq!(
                        scan_start_guarded(&crd, x_from, g),
                        want,
                        "{num} {x_from} {g}"
                    );
                    if let Ok(v) = want {
                        assert_eq!(v, scan_start(&crd, x_from));
                        ok += 1;
                    } else {
                        err += 1;
                    }
                }
            }
        }
        // Both outcomes occur (the test is not vacuous).
        assert!(ok > 1000 && err > 1000, "{ok} {err}");
    }
}
