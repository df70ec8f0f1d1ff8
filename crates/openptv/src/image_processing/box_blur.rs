//! liboptv's `fast_box_blur` (the lowpass of `prepare_image`), exact to its integer
//! arithmetic, with row sums kept in a ring of rows and a fused highpass variant.

use super::{GreyImage, Pixel};
use crate::error::{Error, Result};

/// Integer accumulator of the box blur: `i32` as liboptv's `int` for 8-bit images (while
/// `255 * n^3` fits), `i64` otherwise.
trait Acc:
    Copy
    + Default
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::AddAssign
    + std::ops::SubAssign
    + PartialOrd
{
    fn of(v: i64) -> Self;
    fn get(self) -> i64;
    /// Truncating `self / d` for `0 <= self`, through floating point (exact, see
    /// the implementations): vectorisable where integer division is not.
    fn div_float(self, d: f64) -> Self;
}

impl Acc for i32 {
    #[inline(always)]
    fn of(v: i64) -> Self {
        v as i32
    }
    #[inline(always)]
    fn get(self) -> i64 {
        self as i64
    }
    #[inline(always)]
    fn div_float(self, d: f64) -> Self {
        // |self| < 2^24 and d <= 65000 (checked by the caller): the f32 quotient of two
        // such integers is within q * 2^-24 < 1/d of the true one, so it truncates exactly.
        trunc_nonneg_f32(self as f32 / d as f32)
    }
}

/// `q as i32` for `0 <= q < 2^23` without Rust's saturating float-to-int conversion (which
/// LLVM does not vectorise on x86-64 before AVX-512): `r = (q + 2^23) - 2^23` is `q`
/// rounded to the nearest integer (exact: every float in `[2^23, 2^24)` is an integer),
/// one less where that rounded up gives `floor(q) = trunc(q)`, and the integer is read off
/// the bits of `r + 2^23`.
#[inline(always)]
fn trunc_nonneg_f32(q: f32) -> i32 {
    const MAGIC: f32 = 8_388_608.0; // 2^23
    let r = (q + MAGIC) - MAGIC;
    let t = if r > q { r - 1.0 } else { r };
    ((t + MAGIC).to_bits() - MAGIC.to_bits()) as i32
}

impl Acc for i64 {
    #[inline(always)]
    fn of(v: i64) -> Self {
        v
    }
    #[inline(always)]
    fn get(self) -> i64 {
        self
    }
    #[inline(always)]
    fn div_float(self, d: f64) -> Self {
        // |self| < 2^53 and the quotient < 2^17: the f64 quotient truncates exactly.
        (self as f64 / d) as i64
    }
}

/// liboptv's row pass of one row: `out[k]` = window sum (middle) or `sum * n / m` (edges).
#[inline]
fn box_row<T: Pixel, A: Acc>(srow: &[T], arow: &mut [A], fs: usize) {
    let imx = srow.len();
    let n = 2 * fs + 1;
    let ni = A::of(n as i64);
    let mut accum = A::of(srow[0].to_i64());
    arow[0] = accum * ni;
    let mut m = 3;
    for k in 1..=fs {
        accum += A::of(srow[2 * k - 1].to_i64()) + A::of(srow[2 * k].to_i64());
        arow[k] = accum * ni / A::of(m);
        m += 2;
    }
    for k in fs + 1..imx - fs {
        accum += A::of(srow[k + fs].to_i64()) - A::of(srow[k - fs - 1].to_i64());
        arow[k] = accum;
    }
    let mut l = imx - n;
    let mut m = n as i64 - 2;
    for a in arow[imx - fs..].iter_mut() {
        accum -= A::of(srow[l].to_i64()) + A::of(srow[l + 1].to_i64());
        *a = accum * ni / A::of(m);
        l += 2;
        m -= 2;
    }
}

/// `col += r1 + r2` (or `-=` with `sub`).
#[inline]
fn add_rows<A: Acc>(col: &mut [A], r1: &[A], r2: &[A], sub: bool) {
    for ((c, &a), &b) in col.iter_mut().zip(r1).zip(r2) {
        if sub {
            *c -= a + b;
        } else {
            *c += a + b;
        }
    }
}

/// One output value: the lowpass, or with `HIGHPASS` `max(src - lowpass, 0)`.
#[inline(always)]
fn value<T: Pixel, A: Acc, const HIGHPASS: bool>(s: T, lp: A) -> T {
    if HIGHPASS {
        let v = A::of(s.to_i64());
        T::from_i64_wrapping(if v > lp { (v - lp).get() } else { 0 })
    } else {
        T::from_i64_wrapping(lp.get())
    }
}

/// The box blur (or, with `HIGHPASS`, `max(src - blur, 0)`) with row accumulations kept in
/// a ring of `n + 1` rows instead of a full image (same values, much less memory traffic).
fn box_blur_core<T: Pixel, A: Acc, const HIGHPASS: bool>(
    fs: usize,
    src: &GreyImage<T>,
    ring: &mut Vec<A>,
    mut dest: Vec<T>,
) -> Vec<T> {
    let (imx, imy) = (src.width, src.height);
    let n = 2 * fs + 1;
    let ni = A::of(n as i64);
    let nq = ni * ni;
    let nqf = (n * n) as f64;
    let slots = n + 1;
    ring.clear();
    ring.resize(slots * imx, A::default());
    for r in 0..n {
        box_row(src.row(r), &mut ring[r * imx..(r + 1) * imx], fs);
    }
    dest.clear();
    dest.resize(imx * imy, T::default());
    let mut col: Vec<A> = ring[..imx].to_vec();
    for ((d, &s), &c) in dest[..imx].iter_mut().zip(src.row(0)).zip(&col) {
        *d = value::<T, A, HIGHPASS>(s, c / ni);
    }
    let edge = |col: &[A], i: usize, d: &mut [T], s: &[T]| {
        let den = A::of(2 * i as i64 + 1);
        for ((d, &s), &c) in d.iter_mut().zip(s).zip(col) {
            *d = value::<T, A, HIGHPASS>(s, ni * c / nq / den);
        }
    };
    for i in 1..=fs {
        let (r1, r2) = ((2 * i - 1) % slots, (2 * i) % slots);
        add_rows(
            &mut col,
            &ring[r1 * imx..(r1 + 1) * imx],
            &ring[r2 * imx..(r2 + 1) * imx],
            false,
        );
        edge(&col, i, &mut dest[i * imx..(i + 1) * imx], src.row(i));
    }
    for i in fs + 1..imy - fs {
        let add = (i + fs) % slots;
        box_row(src.row(i + fs), &mut ring[add * imx..(add + 1) * imx], fs);
        let sub = (i - fs - 1) % slots;
        let (s_row, d_row) = (src.row(i), &mut dest[i * imx..(i + 1) * imx]);
        let (ra, rs) = (
            &ring[add * imx..(add + 1) * imx],
            &ring[sub * imx..(sub + 1) * imx],
        );
        for (((c, &a), &b), (d, &s)) in col
            .iter_mut()
            .zip(ra)
            .zip(rs)
            .zip(d_row.iter_mut().zip(s_row))
        {
            *c += a - b;
            *d = value::<T, A, HIGHPASS>(s, c.div_float(nqf));
        }
    }
    for i in (1..=fs).rev() {
        let (r1, r2) = ((imy - 2 * i - 1) % slots, (imy - 2 * i) % slots);
        add_rows(
            &mut col,
            &ring[r1 * imx..(r1 + 1) * imx],
            &ring[r2 * imx..(r2 + 1) * imx],
            true,
        );
        edge(
            &col,
            i,
            &mut dest[(imy - i) * imx..(imy - i + 1) * imx],
            src.row(imy - i),
        );
    }
    dest
}

/// Reusable buffers of the box blur (row sums), for repeated calls on many images.
#[derive(Debug, Default, Clone)]
pub struct BlurScratch {
    ring32: Vec<i32>,
    ring64: Vec<i64>,
}

fn box_blur_checked<T: Pixel>(
    filt_span: usize,
    src: &GreyImage<T>,
    highpass: bool,
) -> Result<GreyImage<T>> {
    box_blur_reusing(
        filt_span,
        src,
        highpass,
        &mut BlurScratch::default(),
        Vec::new(),
    )
}

fn box_blur_reusing<T: Pixel>(
    filt_span: usize,
    src: &GreyImage<T>,
    highpass: bool,
    scratch: &mut BlurScratch,
    out: Vec<T>,
) -> Result<GreyImage<T>> {
    let (imx, imy) = (src.width, src.height);
    let n = filt_span
        .checked_mul(2)
        .and_then(|v| v.checked_add(1))
        .unwrap_or(usize::MAX);
    if imx < n || imy < n {
        return Err(Error::invalid(
            "box blur size",
            format!("window {n} px is larger than the {imx} x {imy} px image"),
        ));
    }
    // i32 (liboptv's int) while 255 * n^3 fits and the f32 division is exact (n^2 <= 60000).
    let small = T::MAX == 255 && (n as u64).pow(3) * 255 < (1u64 << 31) && n * n <= 60000;
    let data = match (small, highpass) {
        (true, true) => box_blur_core::<T, i32, true>(filt_span, src, &mut scratch.ring32, out),
        (true, false) => box_blur_core::<T, i32, false>(filt_span, src, &mut scratch.ring32, out),
        (false, true) => box_blur_core::<T, i64, true>(filt_span, src, &mut scratch.ring64, out),
        (false, false) => box_blur_core::<T, i64, false>(filt_span, src, &mut scratch.ring64, out),
    };
    GreyImage::new(imx, imy, data)
}

/// liboptv's `fast_box_blur(filt_span, src, dest)`: a separable mean over a square of side
/// `n = 2 * filt_span + 1` with liboptv's edge normalisation (the window shrinks
/// symmetrically at the borders, see the spec §5.12) and C's truncating integer divisions.
/// Requires `width, height >= n`.
pub fn fast_box_blur<T: Pixel>(filt_span: usize, src: &GreyImage<T>) -> Result<GreyImage<T>> {
    box_blur_checked(filt_span, src, false)
}

/// `subtract_img(src, fast_box_blur(filt_span, src))` in one pass (the first two steps of
/// liboptv's `prepare_image`).
pub fn subtract_box_blur<T: Pixel>(filt_span: usize, src: &GreyImage<T>) -> Result<GreyImage<T>> {
    box_blur_checked(filt_span, src, true)
}

/// [`subtract_box_blur`] reusing `scratch` and the recycled vector `out` (contents
/// ignored) for the result.
pub fn subtract_box_blur_reusing<T: Pixel>(
    filt_span: usize,
    src: &GreyImage<T>,
    scratch: &mut BlurScratch,
    out: Vec<T>,
) -> Result<GreyImage<T>> {
    box_blur_reusing(filt_span, src, true, scratch, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// liboptv's `fast_box_blur` written out as the spec (§5.12) states it: a full-image
    /// `int` row accumulation, then the column pass, C truncating divisions.
    fn reference_box_blur(fs: usize, src: &[u8], imx: usize, imy: usize) -> Vec<u8> {
        let n = 2 * fs + 1;
        let (ni, nq) = (n as i64, (n * n) as i64);
        let mut row = vec![0i64; imx * imy];
        for y in 0..imy {
            let s = &src[y * imx..(y + 1) * imx];
            let r = &mut row[y * imx..(y + 1) * imx];
            let mut acc = s[0] as i64;
            r[0] = acc * ni;
            let mut m = 3;
            for k in 1..=fs {
                acc += s[2 * k - 1] as i64 + s[2 * k] as i64;
                r[k] = acc * ni / m;
                m += 2;
            }
            for k in fs + 1..imx - fs {
                acc += s[k + fs] as i64 - s[k - fs - 1] as i64;
                r[k] = acc;
            }
            let (mut l, mut m) = (imx - n, n as i64 - 2);
            for k in imx - fs..imx {
                acc -= s[l] as i64 + s[l + 1] as i64;
                r[k] = acc * ni / m;
                l += 2;
                m -= 2;
            }
        }
        let mut dest = vec![0u8; imx * imy];
        for x in 0..imx {
            let at = |y: usize| row[y * imx + x];
            let mut col = at(0);
            dest[x] = (col / ni) as u8;
            for i in 1..=fs {
                col += at(2 * i - 1) + at(2 * i);
                dest[i * imx + x] = (ni * col / nq / (2 * i as i64 + 1)) as u8;
            }
            for i in fs + 1..imy - fs {
                col += at(i + fs) - at(i - fs - 1);
                dest[i * imx + x] = (col / nq) as u8;
            }
            for i in (1..=fs).rev() {
                col -= at(imy - 2 * i - 1) + at(imy - 2 * i);
                dest[(imy - i) * imx + x] = (ni * col / nq / (2 * i as i64 + 1)) as u8;
            }
        }
        dest
    }

    /// The ring-buffer, fused and vectorised blur and highpass equal the spec's formula on
    /// random images of random sizes and window sizes (and PyPTV's 25), with smooth,
    /// noisy and saturated content.
    #[test]
    fn box_blur_equals_reference_on_random_images() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = move |m: u64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state % m
        };
        let mut scratch = BlurScratch::default();
        for round in 0..300 {
            let fs = if round % 10 == 0 { 25 } else { rnd(7) as usize };
            let n = 2 * fs + 1;
            let imx = n + rnd(40) as usize;
            let imy = n + rnd(40) as usize;
            let kind = rnd(3);
            let data: Vec<u8> = (0..imx * imy)
                .map(|i| match kind {
                    0 => rnd(256) as u8,
                    1 => ((i % imx) * 7 + (i / imx) * 3) as u8 | (rnd(2) as u8 * 250),
                    _ => 255 - rnd(4) as u8,
                })
                .collect();
            let img = GreyImage::new(imx, imy, data.clone()).unwrap();
            let want = reference_box_blur(fs, &data, imx, imy);
            let blur = fast_box_blur(fs, &img).unwrap();
            assert_eq!(
                blur.data(),
                &want[..],
                "round {round}: {imx} x {imy}, fs {fs}"
            );
            let hp = subtract_box_blur_reusing(fs, &img, &mut scratch, Vec::new()).unwrap();
            let want_hp: Vec<u8> = data
                .iter()
                .zip(&want)
                .map(|(&s, &b)| s.saturating_sub(b))
                .collect();
            assert_eq!(
                hp.data(),
                &want_hp[..],
                "round {round}: {imx} x {imy}, fs {fs}"
            );
        }
    }

    /// The vectorisable truncation equals `as i32` and C's integer division on every
    /// window sum the 8-bit box blur can produce, for windows up to the largest the i32
    /// path takes (n^2 <= 60000; ground truth: integer division).
    #[test]
    fn float_division_is_exact_integer_division() {
        for n in [1i32, 3, 5, 7, 9, 11, 21, 31, 51, 101, 151, 201, 243] {
            let d = (n * n) as f64;
            for c in 0..=255 * n * n {
                let q = c.div_float(d);
                assert_eq!(q, c / (n * n), "c {c}, n {n}");
            }
        }
        // Also beyond the window sums: every float in [0, 2^23) that is a quotient.
        for q in [
            0.0f32,
            0.5,
            0.999_999_9,
            1.0,
            1.5,
            2.5,
            254.999_98,
            255.0,
            8_388_607.5,
        ] {
            assert_eq!(trunc_nonneg_f32(q), q as i32, "{q}");
        }
    }
}
