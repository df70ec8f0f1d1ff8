//! Particle detection: liboptv's `targ_rec` (`segmentation.c`) and the y-sort that PyPTV
//! applies to its result (`TargetArray.sort_y()`).
//!
//! `targ_rec` thresholds the image, starts a blob at every local maximum (a pixel above
//! the camera's grey threshold and `>=` its 8 neighbours), grows it over 4-connected
//! neighbours (liboptv: in FIFO order left, right, up, down; here by row spans, which
//! gives the same pixels) while the discontinuity criterion holds
//! (this is what splits touching particles), then accepts the blob by its pixel count,
//! bounding box and grey sum. The centroid weights are `gv - threshold` and the pixel centre
//! is at `i + 0.5` (**pixel** coordinates: origin at the top-left image corner, y down).
//! liboptv's other detector, `peak_fit`, is not reachable from the Python bindings PyPTV
//! uses and is not provided.

use crate::error::{Error, Result};
use crate::image_processing::{GreyImage, Pixel};
use crate::params::TargetParams;
use crate::target::{Target, CORRES_NONE};

mod scan;

/// The search window of `targ_rec`, pixels, half-open `[xmin, xmax) × [ymin, ymax)`.
/// liboptv clamps it to `[1, width - 1) × [1, height - 1)`, so the outermost rows and columns
/// never belong to a target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SearchWindow {
    /// First column.
    pub xmin: i64,
    /// One past the last column.
    pub xmax: i64,
    /// First row.
    pub ymin: i64,
    /// One past the last row.
    pub ymax: i64,
}

impl SearchWindow {
    /// The whole image (the default of optv's `target_recognition`).
    pub fn full(width: usize, height: usize) -> Self {
        SearchWindow {
            xmin: 0,
            xmax: width as i64,
            ymin: 0,
            ymax: height as i64,
        }
    }
}

/// Options of [`targ_rec`] beyond liboptv's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TargRecOptions {
    /// liboptv quirk (spec §8.3 item 14): when nothing is found, `targ_rec` returns one
    /// fake target `{pnr 1, x 1, y 1, n 1, nx 1, ny 1, sumg 1, tnr -1}` so that callers
    /// never see 0 targets. `true` (the default) reproduces it; `false` returns an empty
    /// list instead.
    pub fake_target_when_empty: bool,
}

impl Default for TargRecOptions {
    fn default() -> Self {
        TargRecOptions {
            fake_target_when_empty: true,
        }
    }
}

/// liboptv's `targ_rec` over the whole image for camera `cam` (0-based; selects
/// `tpar.gvthres[cam]`). Targets come in scan order (row-major order of their peaks) with
/// `pnr` = index and `tnr` = [`CORRES_NONE`]; use [`sort_targets_y`] for PyPTV's order.
pub fn targ_rec<T: Pixel>(
    img: &GreyImage<T>,
    tpar: &TargetParams,
    cam: usize,
    opts: &TargRecOptions,
) -> Result<Vec<Target>> {
    targ_rec_window(
        img,
        tpar,
        cam,
        SearchWindow::full(img.width(), img.height()),
        opts,
    )
}

/// The fake target liboptv returns when it finds nothing.
pub fn fake_target() -> Target {
    Target {
        pnr: 1,
        x: 1.0,
        y: 1.0,
        n: 1,
        nx: 1,
        ny: 1,
        sumg: 1,
        tnr: CORRES_NONE,
    }
}

/// [`targ_rec`] in a sub-window (liboptv's `xmin, xmax, ymin, ymax` arguments).
///
/// Differences from the C code, none of which changes a result it defines: blobs grow by
/// row spans instead of a pixel FIFO (the same pixels, see `targ_rec_reusing`), without
/// a size limit (liboptv's queue holds 2048 pixels and overflows its stack beyond), and a
/// negative grey threshold is rejected (liboptv's u8 arithmetic wraps there).
pub fn targ_rec_window<T: Pixel>(
    img: &GreyImage<T>,
    tpar: &TargetParams,
    cam: usize,
    window: SearchWindow,
    opts: &TargRecOptions,
) -> Result<Vec<Target>> {
    targ_rec_reusing(img, tpar, cam, window, opts, &mut Vec::new())
}

/// [`targ_rec_window`] with a reusable buffer (the bitmap of taken pixels that stands in
/// for liboptv's working copy of the image; its contents on entry are ignored).
pub fn targ_rec_reusing<T: Pixel>(
    img: &GreyImage<T>,
    tpar: &TargetParams,
    cam: usize,
    window: SearchWindow,
    opts: &TargRecOptions,
    buf: &mut Vec<u64>,
) -> Result<Vec<Target>> {
    targ_rec_isa(img, tpar, cam, window, opts, buf, scan::Isa::detect())
}

/// [`targ_rec_reusing`] with the map kernel of `isa` (every `isa` gives the same result;
/// the tests run each one available).
fn targ_rec_isa<T: Pixel>(
    img: &GreyImage<T>,
    tpar: &TargetParams,
    cam: usize,
    window: SearchWindow,
    opts: &TargRecOptions,
    buf: &mut Vec<u64>,
    isa: scan::Isa,
) -> Result<Vec<Target>> {
    let thres = *tpar.gvthres.get(cam).ok_or_else(|| {
        Error::invalid(
            "camera index",
            format!(
                "camera {cam} has no grey threshold (targ_rec.par gives {})",
                tpar.gvthres.len()
            ),
        )
    })? as i64;
    if thres < 0 {
        return Err(Error::invalid(
            "grey threshold",
            format!("camera {cam}: {thres} (must be >= 0)"),
        ));
    }
    let disco = tpar.discont as i64;
    let imx = img.width() as i64;
    let imy = img.height() as i64;
    let SearchWindow {
        mut xmin,
        mut xmax,
        mut ymin,
        mut ymax,
    } = window;
    if xmin <= 0 {
        xmin = 1;
    }
    if ymin <= 0 {
        ymin = 1;
    }
    if xmax >= imx {
        xmax = imx - 1;
    }
    if ymax >= imy {
        ymax = imy - 1;
    }

    let orig = img.data();
    let orig_u8 = (img as &dyn std::any::Any)
        .downcast_ref::<GreyImage<u8>>()
        .map(|g| g.data());
    let w = imx as usize;
    // liboptv works on a copy of the image (`mask`) in which every pixel a blob takes is
    // set to 0; it reads the copy for the pixel under test and `orig` for the rest. Here
    // the copy is a bitmap of the taken pixels instead (`wpr` words per row, bit `x % 64`
    // of word `x / 64` for column `x`; 1/8 of an 8-bit image, so it stays in cache): the
    // copy's value at a pixel is `if taken { 0 } else { orig }` (it starts as `orig` and
    // is only written with 0 where a pixel is taken right then), and every read below is
    // that expression. With `thres >= 0` (checked above) a taken pixel, 0, never passes
    // `> thres`, and never fails `gv >= neighbour` for a `gv` above the threshold.
    let wpr = w.div_ceil(64);
    let n = wpr * imy as usize;
    // The bitmap (cleared) and the direction maps of `scan::join_maps` (filled a band of
    // rows ahead of the scan, and as far as a blob grows, so that the image rows the
    // growth reads are still in cache).
    if buf.len() < (1 + scan::MAPS) * n {
        buf.resize((1 + scan::MAPS) * n, 0);
    }
    buf[..n].fill(0);
    let (taken, maps) = buf.split_at_mut(n);
    let (jr, maps) = maps.split_at_mut(n);
    let (jl, maps) = maps.split_at_mut(n);
    let (ju, maps) = maps.split_at_mut(n);
    let (jd, maps) = maps.split_at_mut(n);
    let (above, maps) = maps.split_at_mut(n);
    let lmax = &mut maps[..n];
    macro_rules! is_taken {
        ($x:expr, $y:expr) => {{
            let (x, y): (usize, usize) = ($x as usize, $y as usize);
            (taken[y * wpr + (x >> 6)] >> (x & 63)) & 1 != 0
        }};
    }
    // Row `y` of a bitmap.
    macro_rules! row_of {
        ($m:expr, $y:expr) => {{
            let y: usize = $y as usize;
            &$m[y * wpr..(y + 1) * wpr]
        }};
    }
    macro_rules! row_of_mut {
        ($m:expr, $y:expr) => {{
            let y: usize = $y as usize;
            &mut $m[y * wpr..(y + 1) * wpr]
        }};
    }
    // Word `q` of row `y` of the bitmap dilated by one column: bit b set where column
    // 64 q + b - 1, + 0 or + 1 is taken.
    macro_rules! near_word {
        ($y:expr, $q:expr) => {{
            let (y, q): (usize, usize) = ($y, $q);
            let t = taken[y * wpr + q];
            let prev = if q > 0 { taken[y * wpr + q - 1] } else { 0 };
            let next = if q + 1 < wpr {
                taken[y * wpr + q + 1]
            } else {
                0
            };
            t | t << 1 | prev >> 63 | t >> 1 | next << 63
        }};
    }
    let mut targets = Vec::new();
    // Spans of the blob being grown whose up/down neighbours are still to be tested:
    // (first column, last column, row).
    let mut spans: Vec<(usize, usize, usize)> = Vec::new();

    // No grey value exceeds a threshold at or above the type's maximum.
    let thres_t = (thres < T::MAX as i64).then(|| T::from_i64_wrapping(thres));
    let (x0, x1) = (xmin.max(0) as usize, xmax.max(0) as usize);
    let win = scan::Window {
        xmin: x0,
        xmax: x1,
        ymin: ymin.max(0) as usize,
        ymax: ymax.max(0) as usize,
    };
    // Rows of the maps filled: `win.ymin..maps_done`.
    let mut maps_done = win.ymin;
    macro_rules! fill_maps {
        ($upto:expr, $thres:expr) => {{
            let upto: usize = $upto;
            if upto > maps_done {
                let maps = [
                    &mut *jr,
                    &mut *jl,
                    &mut *ju,
                    &mut *jd,
                    &mut *above,
                    &mut *lmax,
                ];
                let rows = maps_done..upto;
                scan::join_maps(isa, orig, orig_u8, w, win, rows, $thres, disco, wpr, maps);
                maps_done = upto.min(win.ymax).max(maps_done);
            }
        }};
    }
    /// Rows of the maps filled ahead of the scan.
    const BAND: usize = 16;
    for i in ymin.max(0)..ymax {
        let Some(thres_t) = thres_t else { break };
        if x0 >= x1 {
            break;
        }
        let iu = i as usize;
        let row = iu * w;
        // liboptv tests each pixel in scan order: a peak is a pixel of its copy above
        // the threshold and >= its 8 neighbours there, i.e. (see above) a free pixel
        // above the threshold in `orig` each of whose neighbours is at most it in `orig`
        // or taken. So a free pixel above the threshold that is a local maximum of
        // `orig` (`lmax`) is a peak, and one that is not is a peak only if a neighbour
        // is taken (a larger free one stays): just those get the exact test. The taken
        // bits are read again after each blob (which may take pixels of the word or next
        // to them), so every pixel is decided on the state liboptv's scan sees there.
        fill_maps!(iu + 1 + BAND, thres_t);
        for q in x0 >> 6..=(x1 - 1) >> 6 {
            let (a, lm) = (above[iu * wpr + q], lmax[iu * wpr + q]);
            if a == 0 {
                continue;
            }
            // Bits of the word not visited yet.
            let mut from = u64::MAX;
            loop {
                let near = near_word!(iu - 1, q) | near_word!(iu, q) | near_word!(iu + 1, q);
                let free = a & from & !taken[iu * wpr + q];
                let sure = free & lm;
                let todo = sure | (free & !lm & near);
                if todo == 0 {
                    break;
                }
                let b = todo.trailing_zeros();
                from = (u64::MAX << b) << 1;
                let xu = q * 64 + b as usize;
                let gv = orig[row + xu];
                if sure >> b & 1 == 0 {
                    let peak = [
                        (xu - 1, iu),
                        (xu + 1, iu),
                        (xu, iu - 1),
                        (xu, iu + 1),
                        (xu - 1, iu - 1),
                        (xu - 1, iu + 1),
                        (xu + 1, iu - 1),
                        (xu + 1, iu + 1),
                    ]
                    .iter()
                    .all(|&(x, y)| orig[y * w + x] <= gv || is_taken!(x, y));
                    if !peak {
                        continue;
                    }
                }
                // A peak: grow its blob. The blob is the set of pixels reachable from the
                // peak over liboptv's growth test. The test of a pair (p, k) depends only
                // on `orig` around p and k (the direction maps hold that part) and on
                // whether k is still free, so that set, and with it every integer sum
                // below, does not depend on the order of the visits: it is grown here by
                // spans (runs of one row, found a word at a time in the maps), instead of
                // liboptv's pixel-by-pixel FIFO. Every pixel taken has all four of its
                // tests made after it is taken (left/right by the span's run, up/down
                // when its span is popped; a neighbour taken meanwhile needs none), which
                // is what the FIFO guarantees too.
                // The blob's sums, added span by span: every taken pixel is in exactly
                // one span (the peak's, or the one whose run took it).
                let (mut sumg, mut numpix, mut xs, mut ys) = (0i64, 0i64, 0i64, 0i64);
                let (mut xa, mut xb, mut ya, mut yb) = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
                // Takes the run through the taken pixel (x, y) (its span: the pixels that
                // join left and right of it, one after the other), adds it to the sums and
                // queues it.
                macro_rules! take_span {
                    ($x:expr, $y:expr) => {{
                        let (x, y): (usize, usize) = ($x, $y);
                        fill_maps!(y + 1, thres_t);
                        let (l, r) = {
                            let tk = row_of!(taken, y);
                            (
                                scan::run_left(row_of!(jl, y), tk, x),
                                scan::run_right(row_of!(jr, y), tk, x),
                            )
                        };
                        scan::set_range(row_of_mut!(taken, y), l, r);
                        let (mut s, mut sx) = (0i64, 0i64);
                        let px = &orig[y * w + l..=y * w + r];
                        for (x, &g) in (l as i64..).zip(px) {
                            let g = g.to_i64() - thres;
                            s += g;
                            sx += x * g;
                        }
                        let (li, ri, yi) = (l as i64, r as i64, y as i64);
                        let n = ri - li + 1;
                        numpix += n;
                        sumg += s + n * thres;
                        xs += sx;
                        ys += yi * s;
                        xa = xa.min(li);
                        xb = xb.max(ri);
                        ya = ya.min(yi);
                        yb = yb.max(yi);
                        spans.push((l, r, y));
                        r
                    }};
                }
                spans.clear();
                row_of_mut!(taken, iu)[q] |= 1 << b;
                take_span!(xu, iu);
                while let Some((l, r, y)) = spans.pop() {
                    // The pixels above / below the span that join from it and are free
                    // (those of the span it grew from are taken).
                    for (ny, up) in [(y.wrapping_sub(1), true), (y + 1, false)] {
                        if !(win.ymin..win.ymax).contains(&ny) {
                            continue;
                        }
                        let mut x = l;
                        while let Some(c) = scan::next_free(
                            row_of!((if up { &*ju } else { &*jd }), y),
                            row_of!(taken, ny),
                            x,
                            r,
                        ) {
                            row_of_mut!(taken, ny)[c >> 6] |= 1 << (c & 63);
                            // Pixels up to the run's end are taken: nothing to test.
                            x = take_span!(c, ny) + 1;
                        }
                    }
                }
                // liboptv's border test (xa == xmin - 1, ...) can never be true: omitted.
                let nx = xb - xa + 1;
                let ny = yb - ya + 1;
                if numpix >= tpar.nnmin as i64
                    && numpix <= tpar.nnmax as i64
                    && nx >= tpar.nxmin as i64
                    && nx <= tpar.nxmax as i64
                    && ny >= tpar.nymin as i64
                    && ny <= tpar.nymax as i64
                    && sumg > tpar.sumg_min as i64
                {
                    let weight = (sumg - numpix * thres) as f64;
                    targets.push(Target {
                        pnr: targets.len() as i32,
                        x: xs as f64 / weight + 0.5,
                        y: ys as f64 / weight + 0.5,
                        n: numpix as i32,
                        nx: nx as i32,
                        ny: ny as i32,
                        sumg: sumg as i32,
                        tnr: CORRES_NONE,
                    });
                }
            }
        }
    }
    if targets.is_empty() && opts.fake_target_when_empty {
        targets.push(fake_target());
    }
    Ok(targets)
}

/// optv's `TargetArray.sort_y()`: liboptv's `quicksort_target_y` (a Hoare quicksort with
/// the middle element as pivot, **not stable**: equal y keep the order this produces),
/// then `pnr` renumbered to the new index.
pub fn sort_targets_y(targets: &mut [Target]) {
    crate::sort::hoare_sort(targets, |t| t.y, |a, b| a < b);
    for (k, t) in targets.iter_mut().enumerate() {
        t.pnr = k as i32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tpar(thres: i32, disco: i32, nmax: i32, sumg_min: i32) -> TargetParams {
        TargetParams {
            gvthres: vec![thres; 4],
            discont: disco,
            nnmin: 1,
            nnmax: nmax,
            nxmin: 1,
            nxmax: nmax,
            nymin: 1,
            nymax: nmax,
            sumg_min,
            cr_sz: 2,
        }
    }

    fn img5(pixels: &[(usize, usize, u8)]) -> GreyImage<u8> {
        let mut d = vec![0u8; 25];
        for &(x, y, v) in pixels {
            d[y * 5 + x] = v;
        }
        GreyImage::new(5, 5, d).unwrap()
    }

    /// liboptv check_segmentation.c / test_segmentation.py (spec §5.11): a 3×3 block of 255,
    /// thres 250, disco 5, size bounds 1..10, sumg_min 12 → 1 target, n 9, (nx, ny) (3, 3),
    /// position (2.5, 2.5), tnr -1.
    #[test]
    fn block_is_one_target() {
        let mut px = vec![];
        for y in 1..4 {
            for x in 1..4 {
                px.push((x, y, 255));
            }
        }
        let t = targ_rec(
            &img5(&px),
            &tpar(250, 5, 10, 12),
            0,
            &TargRecOptions::default(),
        )
        .unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!((t[0].n, t[0].nx, t[0].ny, t[0].tnr), (9, 3, 3, -1));
        assert_eq!((t[0].x, t[0].y), (2.5, 2.5));
        assert_eq!(t[0].sumg, 9 * 255);
    }

    /// Spec §5.11: single pixels 255 at (1,1) and 251 at (3,3), thres 100 → 2 targets of
    /// (1, 1, 1); thres 252 → 1 target; 255 in the corner (4,4) must not crash.
    #[test]
    fn single_pixels_and_corner() {
        let img = img5(&[(1, 1, 255), (3, 3, 251)]);
        let opts = TargRecOptions::default();
        let t = targ_rec(&img, &tpar(100, 5, 10, 12), 0, &opts).unwrap();
        assert_eq!(t.len(), 2);
        for tt in &t {
            assert_eq!((tt.n, tt.nx, tt.ny), (1, 1, 1));
        }
        let t = targ_rec(&img, &tpar(252, 5, 10, 12), 0, &opts).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!((t[0].x, t[0].y), (1.5, 1.5));
        let corner = img5(&[(4, 4, 255)]);
        let t = targ_rec(&corner, &tpar(100, 5, 10, 12), 0, &opts).unwrap();
        // Nothing is found in the clamped window: the fake target comes back.
        assert_eq!(t, vec![fake_target()]);
        let none = TargRecOptions {
            fake_target_when_empty: false,
        };
        assert!(targ_rec(&corner, &tpar(100, 5, 10, 12), 0, &none)
            .unwrap()
            .is_empty());
    }

    /// test_segmentation.py: block [[255,250,250],[251,253,251]] at rows 1-2, thres 250 →
    /// 1 target with (n, nx, ny) = (4, 3, 2).
    #[test]
    fn python_binding_block() {
        let img = img5(&[
            (1, 1, 255),
            (2, 1, 250),
            (3, 1, 250),
            (1, 2, 251),
            (2, 2, 253),
            (3, 2, 251),
        ]);
        let mut p = tpar(250, 5, 10, 12);
        p.nnmax = 10;
        let t = targ_rec(&img, &p, 0, &TargRecOptions::default()).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!((t[0].n, t[0].nx, t[0].ny), (4, 3, 2));
    }

    /// Two touching blobs with a dip between them deeper than `disco` stay separate; with a
    /// large `disco` they merge (the discontinuity criterion, spec §5.11).
    #[test]
    fn discontinuity_splits() {
        let row: [u8; 9] = [0, 200, 100, 40, 100, 200, 100, 0, 0];
        let mut d = vec![0u8; 9 * 3];
        d[9..18].copy_from_slice(&row);
        let img = GreyImage::new(9, 3, d).unwrap();
        let opts = TargRecOptions::default();
        let split = targ_rec(&img, &tpar(10, 5, 100, 0), 0, &opts).unwrap();
        assert_eq!(split.len(), 2);
        let merged = targ_rec(&img, &tpar(10, 300, 100, 0), 0, &opts).unwrap();
        assert_eq!(merged.len(), 1);
        assert_eq!(merged[0].n, 6);
        assert_eq!(merged[0].sumg, 200 + 100 + 40 + 100 + 200 + 100);
    }

    #[test]
    fn bad_camera_and_threshold() {
        let img = img5(&[]);
        let opts = TargRecOptions::default();
        assert!(targ_rec(&img, &tpar(10, 5, 10, 0), 7, &opts).is_err());
        assert!(targ_rec(&img, &tpar(-1, 5, 10, 0), 0, &opts).is_err());
    }

    /// `sort_y` of py_bind's `frame/cam1_reversed.0333_targets` equals
    /// `frame/cam1.0333_targets` (test_framebuf.py); here on the y column only.
    #[test]
    fn sort_y_orders_and_renumbers() {
        let ys = [5.0, 1.0, 4.0, 1.0, 3.0, 2.0, 9.0, 0.5];
        let mut t: Vec<Target> = ys
            .iter()
            .enumerate()
            .map(|(k, &y)| Target {
                pnr: k as i32,
                x: k as f64,
                y,
                n: 1,
                nx: 1,
                ny: 1,
                sumg: 1,
                tnr: -1,
            })
            .collect();
        sort_targets_y(&mut t);
        let sorted: Vec<f64> = t.iter().map(|t| t.y).collect();
        assert_eq!(sorted, vec![0.5, 1.0, 1.0, 2.0, 3.0, 4.0, 5.0, 9.0]);
        assert!(t.iter().enumerate().all(|(k, t)| t.pnr == k as i32));
    }

    /// The growth loop before its neighbours were unrolled (every neighbour checked against
    /// all four window bounds, as liboptv's C loop does), kept as the reference for the
    /// unrolled one: the blob of the peak at `(j, i)` as (numpix, sumg, xs, ys, bbox).
    #[allow(clippy::too_many_arguments)]
    fn grow_reference(
        orig: &[u8],
        mask: &mut [u8],
        w: usize,
        (xmin, xmax, ymin, ymax): (i64, i64, i64, i64),
        thres: i64,
        disco: i64,
        j: i64,
        i: i64,
    ) -> (i64, i64, i64, i64, (i64, i64, i64, i64)) {
        let gv = mask[i as usize * w + j as usize] as i64;
        mask[i as usize * w + j as usize] = 0;
        let (mut n, mut sumg, mut xs, mut ys) = (1, gv, j * (gv - thres), i * (gv - thres));
        let mut bb = (j, j, i, i);
        let mut queue = std::collections::VecDeque::from([(j, i)]);
        while let Some((wx, wy)) = queue.pop_front() {
            let lim = orig[wy as usize * w + wx as usize] as i64 + disco;
            for (xn, yn) in [(wx - 1, wy), (wx + 1, wy), (wx, wy - 1), (wx, wy + 1)] {
                if xn >= xmax || yn >= ymax || xn < xmin || yn < ymin {
                    continue;
                }
                let k = yn as usize * w + xn as usize;
                let g = mask[k] as i64;
                let o = |k: usize| orig[k] as i64;
                if g > thres
                    && g <= lim
                    && lim >= o(k - w)
                    && lim >= o(k + w)
                    && lim >= o(k - 1)
                    && lim >= o(k + 1)
                {
                    mask[k] = 0;
                    (n, sumg) = (n + 1, sumg + g);
                    (xs, ys) = (xs + xn * (g - thres), ys + yn * (g - thres));
                    bb = (bb.0.min(xn), bb.1.max(xn), bb.2.min(yn), bb.3.max(yn));
                    queue.push_back((xn, yn));
                }
            }
        }
        (n, sumg, xs, ys, bb)
    }

    /// Random blobby 8-bit images and random sub-windows (touching the image border or not),
    /// thresholds and discontinuities (negative, beyond the grey range): `targ_rec_window`
    /// finds exactly the blobs of the reference growth loop above, in the same order (size
    /// limits wide open so every blob is a target); the 16-bit path likewise on the same
    /// image scaled to 16 bits; every map kernel (AVX2 where the CPU has it, portable) alike.
    #[test]
    fn unrolled_growth_equals_reference_on_random_windows() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move |n: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % n
        };
        for case in 0..400 {
            let (w, h) = (8 + rnd(40) as usize, 8 + rnd(40) as usize);
            let mut d: Vec<u8> = (0..w * h).map(|_| rnd(12) as u8).collect();
            for _ in 0..rnd(30) {
                let (cx, cy, a) = (rnd(w as u64) as i64, rnd(h as u64) as i64, 20 + rnd(230));
                for (k, v) in d.iter_mut().enumerate() {
                    let (x, y) = ((k % w) as i64, (k / w) as i64);
                    let r2 = (x - cx).pow(2) + (y - cy).pow(2);
                    let add = (a as i64 - 25 * r2).max(0);
                    *v = (*v as i64 + add).min(255) as u8;
                }
            }
            let win = SearchWindow {
                xmin: rnd(6) as i64 - 2,
                xmax: w as i64 - rnd(6) as i64 + 2,
                ymin: rnd(6) as i64 - 2,
                ymax: h as i64 - rnd(6) as i64 + 2,
            };
            // Discontinuities of every regime: small, negative (nothing grows), beyond the
            // grey range either way; sometimes a threshold near the top of the range.
            let disco = match case % 5 {
                0 => rnd(40) as i64,
                1 => -(rnd(20) as i64),
                2 => 200 + rnd(400) as i64,
                3 => -(200 + rnd(400) as i64),
                _ => rnd(8) as i64,
            };
            let thres = if case % 7 == 0 {
                200 + rnd(55) as i64
            } else {
                10 + rnd(20) as i64
            };
            let mut tp = tpar(thres as i32, disco as i32, 100_000, 0);
            tp.sumg_min = -1;
            let img = GreyImage::new(w, h, d.clone()).unwrap();
            let opts = TargRecOptions {
                fake_target_when_empty: false,
            };
            let got = targ_rec_window(&img, &tp, 0, win, &opts).unwrap();
            // Every map kernel gives the same targets (the default one is checked
            // against the reference below).
            for isa in scan::Isa::all() {
                let other = targ_rec_isa(&img, &tp, 0, win, &opts, &mut Vec::new(), isa);
                assert_eq!(other.unwrap(), got, "case {case}, {isa:?}");
            }
            // Reference: liboptv's scan with the reference growth.
            let b = (
                win.xmin.max(1),
                win.xmax.min(w as i64 - 1),
                win.ymin.max(1),
                win.ymax.min(h as i64 - 1),
            );
            let mut mask = d.clone();
            let mut want = vec![];
            for i in b.2..b.3 {
                for j in b.0..b.1 {
                    let idx = i as usize * w + j as usize;
                    let gv = mask[idx];
                    let nb = [idx - 1, idx + 1, idx - w, idx + w, idx - w - 1, idx + w - 1];
                    let nb2 = [idx - w + 1, idx + w + 1];
                    if (gv as i64) <= thres || nb.iter().chain(&nb2).any(|&k| gv < mask[k]) {
                        continue;
                    }
                    want.push(grow_reference(&d, &mut mask, w, b, thres, disco, j, i));
                }
            }
            assert_eq!(got.len(), want.len(), "case {case}: number of targets");
            for (t, &(n, sumg, xs, ys, bb)) in got.iter().zip(&want) {
                let weight = (sumg - n * thres) as f64;
                assert_eq!(
                    (t.n as i64, t.sumg as i64, t.nx as i64, t.ny as i64),
                    (n, sumg, bb.1 - bb.0 + 1, bb.3 - bb.2 + 1),
                    "case {case}"
                );
                assert_eq!(
                    (t.x, t.y),
                    (xs as f64 / weight + 0.5, ys as f64 / weight + 0.5)
                );
            }
            // The same image in 16 bits (grey values, threshold and discontinuity times
            // 257): every test scales, so the same blobs with 257 times the grey sums.
            let img16 = GreyImage::new(w, h, d.iter().map(|&v| v as u16 * 257).collect()).unwrap();
            let mut tp16 = tpar(thres as i32 * 257, disco as i32 * 257, 100_000, 0);
            tp16.sumg_min = -1;
            let got16 = targ_rec_window(&img16, &tp16, 0, win, &opts).unwrap();
            let scaled: Vec<Target> = got
                .iter()
                .map(|t| Target {
                    sumg: t.sumg * 257,
                    ..*t
                })
                .collect();
            assert_eq!(got16, scaled, "case {case}: 16 bits");
        }
    }
}
