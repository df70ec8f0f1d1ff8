//! The per-row masks of `targ_rec`'s scan: which pixels of a row are above the grey
//! threshold and which are local maxima of the image (`>=` each of their 8 neighbours),
//! one bit per pixel (bit `x % 64` of word `x / 64` for column `x`). A portable kernel for
//! every pixel type and an AVX2 one for 8-bit images (32 pixels per step); both set
//! exactly the same bits (integer comparisons only; tested against each other below).

use crate::image_processing::Pixel;

/// Which row kernel runs: AVX2 (x86-64, detected at run time, 8-bit images) or portable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Isa {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    /// The best the CPU offers.
    pub(super) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Isa::Avx2;
        }
        Isa::Portable
    }

    /// Every kernel this CPU runs (for the tests).
    #[cfg(test)]
    pub(super) fn all() -> Vec<Isa> {
        let mut v = vec![Isa::Portable];
        if Isa::detect() != Isa::Portable {
            v.push(Isa::detect());
        }
        v
    }
}

/// ORs into `above` / `lmax` the bits of the pixels `x0..x1` of row `i` (image width `w`)
/// that are `> thres` / `>=` each of their 8 neighbours. The pixels must not lie in the
/// outermost rows or columns (`1 <= i`, `i + 2 <= height`, `1 <= x0 <= x1 <= w - 1`);
/// `above` and `lmax` hold `w.div_ceil(64)` words. `orig_u8` is `orig` when the pixels
/// are `u8` (for the AVX2 kernel; `None` runs the portable one).
#[allow(clippy::too_many_arguments)]
pub(super) fn row_masks<T: Pixel>(
    isa: Isa,
    orig: &[T],
    orig_u8: Option<&[u8]>,
    w: usize,
    i: usize,
    x0: usize,
    x1: usize,
    thres: T,
    above: &mut [u64],
    lmax: &mut [u64],
) {
    match (isa, orig_u8) {
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        (Isa::Avx2, Some(px)) => {
            // `T` is `u8` here (`orig_u8` is `orig` itself), so this is its value.
            let t = thres.to_i64() as u8;
            // SAFETY: `row_masks_avx2` only needs the CPU to support AVX2, and `isa` is
            // `Avx2` only when `Isa::detect` found it with `is_x86_feature_detected!`
            // (or a test chose it from `Isa::all`, after the same check).
            unsafe { row_masks_avx2(px, w, i, x0, x1, t, above, lmax) }
        }
        _ => row_masks_portable(orig, w, i, x0, x1, thres, above, lmax),
    }
}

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

/// [`row_masks`], one pixel at a time.
#[allow(clippy::too_many_arguments)]
fn row_masks_portable<T: Pixel>(
    orig: &[T],
    w: usize,
    i: usize,
    x0: usize,
    x1: usize,
    thres: T,
    above: &mut [u64],
    lmax: &mut [u64],
) {
    for x in x0..x1 {
        let (a, l) = pixel_tests(orig, w, i * w + x, thres);
        above[x >> 6] |= (a as u64) << (x & 63);
        lmax[x >> 6] |= (l as u64) << (x & 63);
    }
}

/// [`row_masks`] for 8-bit pixels, in blocks of 32 starting at multiples of 32 (each
/// fills one half of a word), the bits outside `x0..x1` dropped; a block whose loads would
/// leave the image (next to its first or last pixel) one pixel at a time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn row_masks_avx2(
    orig: &[u8],
    w: usize,
    i: usize,
    x0: usize,
    x1: usize,
    thres: u8,
    above: &mut [u64],
    lmax: &mut [u64],
) {
    use std::arch::x86_64::*;
    let row = i * w;
    // `g > thres` as `max(g, thres + 1) == g` (unsigned bytes; `thres < 255` here, the
    // caller never scans for a threshold at the type's maximum).
    let t1 = _mm256_set1_epi8(thres.saturating_add(1) as i8);
    macro_rules! ld {
        ($o:expr) => {{
            let o: usize = $o;
            let b: [u8; 32] = orig[o..o + 32].try_into().expect("32 pixels");
            bytemuck::cast::<[u8; 32], __m256i>(b)
        }};
    }
    let mut x = x0 & !31;
    while x < x1 {
        let k = row + x;
        // The loads read `k - w - 1 .. k + w + 33`.
        if k > w && k + w + 33 <= orig.len() {
            let c = ld!(k);
            let a = _mm256_movemask_epi8(_mm256_cmpeq_epi8(_mm256_max_epu8(c, t1), c)) as u32;
            let m = _mm256_max_epu8(
                _mm256_max_epu8(
                    _mm256_max_epu8(ld!(k - w - 1), ld!(k - w)),
                    _mm256_max_epu8(ld!(k - w + 1), ld!(k - 1)),
                ),
                _mm256_max_epu8(
                    _mm256_max_epu8(ld!(k + 1), ld!(k + w - 1)),
                    _mm256_max_epu8(ld!(k + w), ld!(k + w + 1)),
                ),
            );
            let l = _mm256_movemask_epi8(_mm256_cmpeq_epi8(_mm256_max_epu8(c, m), c)) as u32;
            // Lanes of columns x0..x1 only.
            let lo = x0.saturating_sub(x).min(32);
            let hi = (x1 - x).min(32);
            let keep = ((u64::MAX << lo) & !(u64::MAX << hi)) as u32;
            above[x >> 6] |= ((a & keep) as u64) << (x & 63);
            lmax[x >> 6] |= ((l & keep) as u64) << (x & 63);
        } else {
            for x in x.max(x0)..(x + 32).min(x1) {
                let (a, l) = pixel_tests(orig, w, row + x, thres);
                above[x >> 6] |= (a as u64) << (x & 63);
                lmax[x >> 6] |= (l as u64) << (x & 63);
            }
        }
        x += 32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kernel sets the bits of the one-pixel definition ([`pixel_tests`]) on random
    /// 8-bit images of random widths, rows, column ranges and thresholds (0..=254).
    #[test]
    fn kernels_equal_pixel_definition() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = move |n: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % n
        };
        for case in 0..300 {
            let w = 3 + rnd(200) as usize;
            let h = 3 + rnd(6) as usize;
            // Few grey levels make ties (>=) frequent.
            let levels = if case % 2 == 0 { 4 } else { 256 };
            let img: Vec<u8> = (0..w * h).map(|_| rnd(levels) as u8).collect();
            let i = 1 + rnd(h as u64 - 2) as usize;
            let x0 = 1 + rnd(w as u64 - 2) as usize;
            let x1 = x0 + rnd((w - 1 - x0) as u64 + 1) as usize;
            let thres = rnd(255) as u8;
            let words = w.div_ceil(64);
            let (mut wa, mut wl) = (vec![0u64; words], vec![0u64; words]);
            for x in x0..x1 {
                let (a, l) = pixel_tests(&img, w, i * w + x, thres);
                wa[x >> 6] |= (a as u64) << (x & 63);
                wl[x >> 6] |= (l as u64) << (x & 63);
            }
            for isa in Isa::all() {
                let (mut a, mut l) = (vec![0u64; words], vec![0u64; words]);
                row_masks(isa, &img, Some(&img), w, i, x0, x1, thres, &mut a, &mut l);
                assert_eq!((&a, &l), (&wa, &wl), "case {case}, {isa:?}");
            }
        }
    }
}
