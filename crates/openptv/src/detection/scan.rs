//! The bit maps of `targ_rec`'s scan and growth (one bit per pixel, bit `x % 64` of word
//! `y * wpr + x / 64`): the pixels above the grey threshold, the local maxima of the image
//! (`>=` each of their 8 neighbours) and the static part of the growth test in each of the
//! 4 directions, and the bit operations of the growth. A portable kernel for every pixel
//! type and an AVX2 one for 8-bit images (32 pixels per step); both set exactly the same
//! bits (integer comparisons only; tested against the one-pixel definition below).

use crate::image_processing::Pixel;

/// Which map kernel runs: AVX2 (8-bit images) or portable.
pub(super) use crate::isa::Isa;

/// The two tests of one pixel `k` (not on the image border): `(orig[k] > thres,
/// orig[k] >= each of its 8 neighbours)`.
#[inline(always)]
fn pixel_tests<T: Pixel>(orig: &[T], w: usize, k: usize, thres: T) -> (bool, bool) {
    let g = orig[k];
    let m = orig[k - w - 1]
        .max(orig[k - w])
        .max(orig[k - w + 1])
        .max(orig[k - 1])
        .max(orig[k + 1])
        .max(orig[k + w - 1])
        .max(orig[k + w])
        .max(orig[k + w + 1]);
    (g > thres, g >= m)
}

/// `targ_rec`'s search window after liboptv's clamping, pixels, half-open `[xmin, xmax) x
/// [ymin, ymax)` (never the outermost rows or columns).
#[derive(Debug, Clone, Copy)]
pub(super) struct Window {
    pub xmin: usize,
    pub xmax: usize,
    pub ymin: usize,
    pub ymax: usize,
}

/// The growth test of `targ_rec` with its static part made in advance: a free pixel `k`
/// joins a blob from its neighbour `p` iff `orig[k] > thres` and `m5(k) <= orig[p] +
/// disco`, where `m5(k)` is the maximum of `orig` over `k` and its 4 neighbours (liboptv's
/// `g > thres && g <= lim && lim >=` each of the 4 neighbours of `k`, `lim = orig[p] +
/// disco`; the copy's `g` is `orig[k]` for a free pixel). This gives `(orig[k] > thres,
/// m5(k))` for a pixel not on the image border; the direction maps of [`join_maps`] hold,
/// for each pixel `p` of the window, whether its right, left, upper, lower neighbour lies
/// in the window and passes the test from `p` (whether it is still free is left to the
/// growth).
#[inline(always)]
fn target_tests<T: Pixel>(orig: &[T], w: usize, k: usize, thres: T) -> (bool, T) {
    let g = orig[k];
    let m = g
        .max(orig[k - 1])
        .max(orig[k + 1])
        .max(orig[k - w])
        .max(orig[k + w]);
    (g > thres, m)
}

/// The map bits of pixel `(x, y)` (in the window): right, left, up, down, above the
/// threshold, above the threshold and a local maximum.
#[inline(always)]
fn join_bits<T: Pixel>(
    orig: &[T],
    w: usize,
    win: Window,
    x: usize,
    y: usize,
    thres: T,
    disco: i64,
) -> [bool; MAPS] {
    let k = y * w + x;
    let lim = orig[k].to_i64() + disco;
    let ok = |kk: usize| {
        let (c, m) = target_tests(orig, w, kk, thres);
        c && m.to_i64() <= lim
    };
    let (above, lmax) = pixel_tests(orig, w, k, thres);
    [
        x + 1 < win.xmax && ok(k + 1),
        x > win.xmin && ok(k - 1),
        y > win.ymin && ok(k - w),
        y + 1 < win.ymax && ok(k + w),
        above,
        above && lmax,
    ]
}

/// Number of maps of [`join_maps`].
pub(super) const MAPS: usize = 6;

/// Fills rows `rows` of the maps `maps = [right, left, up, down, above, lmax]` (the
/// direction maps, then the pixels above the threshold, and those of them that are local
/// maxima of `orig`, `>=` each of their 8 neighbours; each `wpr`
/// words per row, the image's rows; bit `x % 64` of word `y * wpr + x / 64`): the bits
/// of the pixels of the window `win` (inside the image's inner part: `1 <= xmin`, `xmax
/// <= w - 1`, the same for rows), zero elsewhere (rows outside the window are left as
/// they are). `thres` is below the type's maximum.
#[allow(clippy::too_many_arguments)]
pub(super) fn join_maps<T: Pixel>(
    isa: Isa,
    orig: &[T],
    orig_u8: Option<&[u8]>,
    w: usize,
    win: Window,
    rows: std::ops::Range<usize>,
    thres: T,
    disco: i64,
    wpr: usize,
    mut maps: [&mut [u64]; MAPS],
) {
    let (y0, y1) = (rows.start.max(win.ymin), rows.end.min(win.ymax));
    if y0 >= y1 {
        return;
    }
    for m in maps.iter_mut() {
        m[y0 * wpr..y1 * wpr].fill(0);
    }
    if win.xmin >= win.xmax {
        return;
    }
    let win_rows = Window {
        ymin: y0,
        ymax: y1,
        ..win
    };
    match (isa, orig_u8) {
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        (Isa::Avx2, Some(px)) => {
            let t = thres.to_i64() as u8;
            // SAFETY: `join_maps_avx2` only needs the CPU to support AVX2 (its slice
            // accesses are all bounds-checked), and `isa` is `Avx2` only when
            // `Isa::detect` found it with `is_x86_feature_detected!` (or a test chose it
            // from `Isa::all`, after the same check). `T` is `u8` here (`orig_u8` is
            // `orig` itself), so `t` is the threshold's value.
            unsafe { join_maps_avx2(px, w, win, win_rows, t, disco, wpr, maps) }
        }
        _ => {
            for y in y0..y1 {
                for x in win.xmin..win.xmax {
                    let b = join_bits(orig, w, win, x, y, thres, disco);
                    let (q, s) = (y * wpr + (x >> 6), x & 63);
                    for (m, &bit) in maps.iter_mut().zip(&b) {
                        m[q] |= (bit as u64) << s;
                    }
                }
            }
        }
    }
}

/// [`join_maps`] for 8-bit pixels, 32 at a time (blocks at multiples of 32, bits outside
/// the window dropped; blocks whose loads would leave the image one pixel at a time),
/// for the rows of `rows` (the window with the rows to fill).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn join_maps_avx2(
    orig: &[u8],
    w: usize,
    win: Window,
    rows: Window,
    thres: u8,
    disco: i64,
    wpr: usize,
    maps: [&mut [u64]; MAPS],
) {
    use std::arch::x86_64::*;
    let [rm, lm, um, dm, am, xm] = maps;
    let t1 = _mm256_set1_epi8(thres.saturating_add(1) as i8);
    // `lim = orig[p] + disco` as saturating bytes: exact where it lies in 0..=255; above,
    // 255 passes every m5 as the exact limit does; below 0 the exact test fails, and so
    // does 0, as m5 >= orig[k] > thres >= 0 wherever the test counts.
    let dpos = _mm256_set1_epi8(disco.clamp(0, 255) as u8 as i8);
    let dneg = _mm256_set1_epi8((-disco).clamp(0, 255) as u8 as i8);
    macro_rules! ld {
        ($o:expr) => {{
            let o: usize = $o;
            let b: [u8; 32] = orig[o..o + 32].try_into().expect("32 pixels");
            bytemuck::cast::<[u8; 32], __m256i>(b)
        }};
    }
    macro_rules! mx {
        ($a:expr, $($b:expr),+) => {{
            let mut v = $a;
            $(v = _mm256_max_epu8(v, $b);)+
            v
        }};
    }
    // Lanes where `a <= b` (unsigned), where `a > thres`.
    macro_rules! le {
        ($a:expr, $b:expr) => {{
            let b = $b;
            _mm256_cmpeq_epi8(_mm256_max_epu8($a, b), b)
        }};
    }
    macro_rules! gt_thres {
        ($a:expr) => {{
            let a = $a;
            _mm256_cmpeq_epi8(_mm256_max_epu8(a, t1), a)
        }};
    }
    macro_rules! bits {
        ($v:expr) => {
            _mm256_movemask_epi8($v) as u32 as u64
        };
    }
    // Columns of the window (as `keep` below) for each direction's source pixel.
    let cols = |a: usize, b: usize, x: usize| -> u64 {
        let lo = a.saturating_sub(x).min(32);
        let hi = b.saturating_sub(x).min(32);
        if lo >= hi {
            0
        } else {
            (u64::MAX << lo) & !(u64::MAX << hi) & 0xffff_ffff
        }
    };
    for y in rows.ymin..rows.ymax {
        let row = y * w;
        let (up_ok, dn_ok) = (y > win.ymin, y + 1 < win.ymax);
        let mut x = win.xmin & !31;
        while x < win.xmax {
            let k = row + x;
            let q = y * wpr + (x >> 6);
            let s = x & 63;
            // Loads read `k - 2w .. k + 2w + 34`; the row above / below in the image.
            if k >= 2 * w + 2 && k + 2 * w + 34 <= orig.len() {
                let c = ld!(k);
                let (cl, cr) = (ld!(k - 1), ld!(k + 1));
                let (a, b) = (ld!(k - w), ld!(k + w));
                // No pixel of the block or next to it above the threshold: no bit.
                if bits!(gt_thres!(mx!(c, cl, cr, a, b))) == 0 {
                    x += 32;
                    continue;
                }
                let (cl2, cr2) = (ld!(k - 2), ld!(k + 2));
                let (al, ar) = (ld!(k - w - 1), ld!(k - w + 1));
                let (bl, br) = (ld!(k + w - 1), ld!(k + w + 1));
                let (a2, b2) = (ld!(k - 2 * w), ld!(k + 2 * w));
                let lim = _mm256_subs_epu8(_mm256_adds_epu8(c, dpos), dneg);
                let m_r = mx!(cr, c, cr2, ar, br);
                let m_l = mx!(cl, c, cl2, al, bl);
                let m_u = mx!(a, al, ar, a2, c);
                let m_d = mx!(b, bl, br, b2, c);
                let jr = bits!(_mm256_and_si256(gt_thres!(cr), le!(m_r, lim)));
                let jl = bits!(_mm256_and_si256(gt_thres!(cl), le!(m_l, lim)));
                let ju = bits!(_mm256_and_si256(gt_thres!(a), le!(m_u, lim)));
                let jd = bits!(_mm256_and_si256(gt_thres!(b), le!(m_d, lim)));
                let ja = bits!(gt_thres!(c));
                let m8 = mx!(al, a, ar, cl, cr, bl, b, br);
                let jx = bits!(le!(m8, c)) & ja;
                let keep = cols(win.xmin, win.xmax, x);
                am[q] |= (ja & keep) << s;
                xm[q] |= (jx & keep) << s;
                rm[q] |= (jr & keep & cols(win.xmin, win.xmax - 1, x)) << s;
                lm[q] |= (jl & keep & cols(win.xmin + 1, win.xmax, x)) << s;
                if up_ok {
                    um[q] |= (ju & keep) << s;
                }
                if dn_ok {
                    dm[q] |= (jd & keep) << s;
                }
            } else {
                let orig_t: &[u8] = orig;
                for xx in x.max(win.xmin)..(x + 32).min(win.xmax) {
                    let b = join_bits(orig_t, w, win, xx, y, thres, disco);
                    let (q, s) = (y * wpr + (xx >> 6), xx & 63);
                    rm[q] |= (b[0] as u64) << s;
                    lm[q] |= (b[1] as u64) << s;
                    um[q] |= (b[2] as u64) << s;
                    dm[q] |= (b[3] as u64) << s;
                    am[q] |= (b[4] as u64) << s;
                    xm[q] |= (b[5] as u64) << s;
                }
            }
            x += 32;
        }
    }
}

/// The last column of the run that grows right from the taken pixel at column `x` of a
/// row: `jr` is the row of the right direction map, `tk` the row's taken bits (as they
/// are before the run: taking a pixel does not change whether the next one is free).
#[inline(always)]
pub(super) fn run_right(jr: &[u64], tk: &[u64], mut x: usize) -> usize {
    loop {
        let (q, s) = (x >> 6, x & 63);
        // Bit b: column 64 q + b + 1 is free.
        let free_next = !(tk[q] >> 1 | tk.get(q + 1).map_or(0, |v| v << 63));
        let stop = !(jr[q] & free_next) >> s;
        if stop != 0 {
            return x + stop.trailing_zeros() as usize;
        }
        // Every pixel from x to the word's end joins its right neighbour (which exists:
        // the map has no bit whose neighbour leaves the window).
        x = (q + 1) * 64;
    }
}

/// The first column of the run that grows left from the taken pixel at column `x` (as
/// [`run_right`], `jl` the row of the left direction map).
#[inline(always)]
pub(super) fn run_left(jl: &[u64], tk: &[u64], mut x: usize) -> usize {
    loop {
        let (q, s) = (x >> 6, x & 63);
        // Bit b: column 64 q + b - 1 is free.
        let prev = if q > 0 { tk[q - 1] >> 63 } else { 0 };
        let free_prev = !(tk[q] << 1 | prev);
        let stop = !(jl[q] & free_prev) << (63 - s);
        if stop != 0 {
            return x - stop.leading_zeros() as usize;
        }
        // Every pixel from the word's start to x joins its left neighbour (column 0 and 1
        // never have a bit: the window starts at column 1 or later).
        x = q * 64 - 1;
    }
}

/// Sets the bits `l..=r` of a bitmap row.
#[inline(always)]
pub(super) fn set_range(tk: &mut [u64], l: usize, r: usize) {
    let (ql, qr) = (l >> 6, r >> 6);
    let lo = u64::MAX << (l & 63);
    let hi = u64::MAX >> (63 - (r & 63));
    if ql == qr {
        tk[ql] |= lo & hi;
    } else {
        tk[ql] |= lo;
        for v in &mut tk[ql + 1..qr] {
            *v = u64::MAX;
        }
        tk[qr] |= hi;
    }
}

/// The first column in `x..=r` whose bit is set in `m` and clear in `tk` (rows of two
/// bitmaps), if any.
#[inline(always)]
pub(super) fn next_free(m: &[u64], tk: &[u64], x: usize, r: usize) -> Option<usize> {
    let mut q = x >> 6;
    let mut word = m[q] & !tk[q] & (u64::MAX << (x & 63));
    loop {
        if word != 0 {
            let c = q * 64 + word.trailing_zeros() as usize;
            return (c <= r).then_some(c);
        }
        q += 1;
        if q * 64 > r {
            return None;
        }
        word = m[q] & !tk[q];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both kernels of `join_maps` give the same direction bits on random 8-bit images,
    /// windows, thresholds and discontinuities (all regimes: negative, beyond the grey
    /// range either way).
    #[test]
    fn join_map_kernels_agree() {
        let mut seed = 0x51f1_5eed_0bad_cafeu64;
        let mut rnd = move |n: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % n
        };
        for case in 0..300 {
            let w = 3 + rnd(150) as usize;
            let h = 3 + rnd(8) as usize;
            let levels = if case % 2 == 0 { 6 } else { 256 };
            let img: Vec<u8> = (0..w * h).map(|_| rnd(levels) as u8).collect();
            let xmin = 1 + rnd(3).min(w as u64 - 2) as usize;
            let xmax = (w - 1 - rnd(3) as usize).max(xmin);
            let ymin = 1 + rnd(2).min(h as u64 - 2) as usize;
            let ymax = (h - 1 - rnd(2) as usize).max(ymin);
            let win = Window {
                xmin,
                xmax,
                ymin,
                ymax,
            };
            let thres = if levels == 6 { rnd(4) } else { rnd(255) } as u8;
            let disco = match case % 4 {
                0 => rnd(10) as i64,
                1 => -(rnd(300) as i64),
                2 => 200 + rnd(300) as i64,
                _ => rnd(256) as i64 - 128,
            };
            let wpr = w.div_ceil(64);
            let mut want = vec![vec![0u64; wpr * h]; MAPS];
            for y in ymin..ymax {
                for x in xmin..xmax {
                    let b = join_bits(&img, w, win, x, y, thres, disco);
                    for (m, &bit) in want.iter_mut().zip(&b) {
                        m[y * wpr + (x >> 6)] |= (bit as u64) << (x & 63);
                    }
                }
            }
            for isa in Isa::all() {
                let mut got = vec![vec![u64::MAX; wpr * h]; MAPS];
                // In two parts, as the growth asks for them; rows outside the window stay.
                for rows in [0..3, 3..h] {
                    let mut it = got.iter_mut().map(|m| &mut m[..]);
                    let maps = std::array::from_fn(|_| it.next().expect("MAPS maps"));
                    join_maps(isa, &img, Some(&img), w, win, rows, thres, disco, wpr, maps);
                }
                for m in got.iter_mut() {
                    for y in (0..h).filter(|y| !(ymin..ymax).contains(y)) {
                        m[y * wpr..(y + 1) * wpr].fill(0);
                    }
                }
                assert_eq!(got, want, "case {case}, {isa:?}");
            }
        }
    }
}
