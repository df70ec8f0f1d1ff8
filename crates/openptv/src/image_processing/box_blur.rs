//! liboptv's `fast_box_blur` (the lowpass of `prepare_image`), exact to its integer
//! arithmetic, with row sums kept in a ring of rows and a fused highpass variant.

use std::any::Any;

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

/// Exact truncating division by a fixed divisor `d >= 1` as one 64-bit multiply and a
/// shift: `a / d == (a * m) >> k` with `m = floor(2^k / d) + 1`, for every `a` with
/// `a * d < 2^k` and `(a / d + 1) * 2^k <= 2^64`. Proof: `m = 2^k / d + e` with
/// `0 < e <= 1`, so `a * m / 2^k = a / d + a * e / 2^k` where `a * e / 2^k < 1 / d`; the
/// fractional part of `a / d` is at most `1 - 1 / d`, so the sum stays in
/// `[a / d, floor(a / d) + 1)`. No overflow: `a * m <= (a / d) * 2^k + a < (a / d + 1) * 2^k`.
/// (Vectorisable, where integer division is not.)
#[derive(Debug, Clone, Copy)]
struct Recip {
    m: u64,
    k: u32,
}

impl Recip {
    fn new(d: u32, k: u32) -> Self {
        Recip {
            m: (1u64 << k) / d.max(1) as u64 + 1,
            k,
        }
    }
    #[inline(always)]
    fn div(self, a: u32) -> u32 {
        ((a as u64 * self.m) >> self.k) as u32
    }
}

/// The 8-bit highpass `max(src - blur, 0)` (what [`box_blur_core`] computes for `u8` and
/// `HIGHPASS`), with row sums stored as `u16` (each is at most `n * 255`) and every
/// division by a fixed divisor done by [`Recip`]; the row pass's running sum (a serial
/// chain) is computed 16 columns at a time by a SIMD prefix sum where AVX2 is available.
/// Same values as [`box_blur_core`] (tests compare both, and both instruction sets, with
/// the spec's formula).
mod fast_u8 {
    use super::Recip;

    /// Which kernels run: AVX2 or portable.
    pub(super) use crate::isa::Isa;

    /// Divisors of the row pass's edge values (`accum * n / m`, `m = 3, 5, .., n`), indexed
    /// by `m`.
    /// Here `a = accum * n <= m * 255 * n` and `d = m <= n`: `a * d <= 255 n^3 < 2^31`
    /// ([`super::fast_u8_applies`]) and `a / d <= 255 n < 2^16`, so `k = 32` is exact.
    pub(super) struct Divs {
        by_m: Vec<Recip>,
    }

    impl Divs {
        pub(super) fn new(n: usize) -> Self {
            Divs {
                by_m: (0..=n as u32).map(|m| Recip::new(m, 32)).collect(),
            }
        }
    }

    /// The row pass's left and right edges (the first and last `fs` values, and the first
    /// one), liboptv's shrinking window with `accum * n / m`. Returns the running sum at
    /// `k = fs` (the window sum of `srow[..n]`).
    #[inline(always)]
    fn row_left(srow: &[u8], arow: &mut [u16], fs: usize, divs: &Divs) -> u32 {
        let ni = 2 * fs as u32 + 1;
        let mut accum = srow[0] as u32;
        arow[0] = (accum * ni) as u16;
        for k in 1..=fs {
            accum += srow[2 * k - 1] as u32 + srow[2 * k] as u32;
            arow[k] = divs.by_m[2 * k + 1].div(accum * ni) as u16;
        }
        accum
    }

    /// The right edge, from the running sum `accum` at `k = imx - fs - 1`.
    #[inline(always)]
    fn row_right(srow: &[u8], arow: &mut [u16], fs: usize, mut accum: u32, divs: &Divs) {
        let imx = srow.len();
        let n = 2 * fs + 1;
        let ni = n as u32;
        let mut l = imx - n;
        let mut m = n - 2;
        for a in arow[imx - fs..].iter_mut() {
            accum -= srow[l] as u32 + srow[l + 1] as u32;
            *a = divs.by_m[m].div(accum * ni) as u16;
            l += 2;
            m -= 2;
        }
    }

    /// One row of the row pass, portable.
    #[inline(always)]
    pub(super) fn row_portable(srow: &[u8], arow: &mut [u16], fs: usize, divs: &Divs) {
        let imx = srow.len();
        let mut accum = row_left(srow, arow, fs, divs);
        for k in fs + 1..imx - fs {
            accum = accum + srow[k + fs] as u32 - srow[k - fs - 1] as u32;
            arow[k] = accum as u16;
        }
        row_right(srow, arow, fs, accum, divs);
    }

    /// One row of the row pass with AVX2: the middle's running sum `H[k] = H[k-1] +
    /// s[k+fs] - s[k-fs-1]` 16 columns at a time, as a prefix sum of the 16 differences
    /// (three shift-and-add steps in each 128-bit half, then the low half's total added to
    /// the high half) plus the previous block's last value. In `u16` lanes with wrapping
    /// adds: every true partial sum lies in `(-65536, 65536)` and every `H` in `[0, 65535]`,
    /// so the wrapped results are exact.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) fn row_avx2(srow: &[u8], arow: &mut [u16], fs: usize, divs: &Divs) {
        use std::arch::x86_64::*;
        let imx = srow.len();
        let mut accum = row_left(srow, arow, fs, divs);
        let (mut k, kend) = (fs + 1, imx - fs);
        // Byte shuffle that copies word 7 of each 128-bit half to all its words.
        let word7 = _mm256_set1_epi16(0x0f0e);
        let mut carry = _mm256_set1_epi16(accum as u16 as i16);
        while k + 16 <= kend {
            let a: [u8; 16] = srow[k + fs..k + fs + 16].try_into().unwrap();
            let b: [u8; 16] = srow[k - fs - 1..k - fs + 15].try_into().unwrap();
            let a = _mm256_cvtepu8_epi16(bytemuck::cast::<[u8; 16], __m128i>(a));
            let b = _mm256_cvtepu8_epi16(bytemuck::cast::<[u8; 16], __m128i>(b));
            let mut p = _mm256_sub_epi16(a, b);
            p = _mm256_add_epi16(p, _mm256_slli_si256::<2>(p));
            p = _mm256_add_epi16(p, _mm256_slli_si256::<4>(p));
            p = _mm256_add_epi16(p, _mm256_slli_si256::<8>(p));
            // [0, low half] then its word 7 everywhere: the low half's total, high half.
            let low_total = _mm256_shuffle_epi8(_mm256_permute2x128_si256::<0x08>(p, p), word7);
            let h = _mm256_add_epi16(_mm256_add_epi16(p, low_total), carry);
            let out: [u16; 16] = bytemuck::cast(h);
            arow[k..k + 16].copy_from_slice(&out);
            // Word 15 everywhere: the next block's start.
            carry = _mm256_shuffle_epi8(_mm256_permute2x128_si256::<0x11>(h, h), word7);
            k += 16;
        }
        if k > fs + 1 {
            accum = arow[k - 1] as u32;
        }
        for k in k..kend {
            accum = accum + srow[k + fs] as u32 - srow[k - fs - 1] as u32;
            arow[k] = accum as u16;
        }
        row_right(srow, arow, fs, accum, divs);
    }

    /// `max(s - lp, 0)` as liboptv's `subtract_img` of the lowpass.
    #[inline(always)]
    fn hp(s: u8, lp: u32) -> u8 {
        (s as u32).saturating_sub(lp) as u8
    }

    /// A middle row of the column pass: `col += ra - rs`, then `d = max(s - col / n^2, 0)`.
    #[inline(always)]
    fn col_mid(col: &mut [u32], ra: &[u16], rs: &[u16], s: &[u8], d: &mut [u8], nq: Recip) {
        let len = col.len();
        let (ra, rs, s, d) = (&ra[..len], &rs[..len], &s[..len], &mut d[..len]);
        for x in 0..len {
            col[x] = col[x] + ra[x] as u32 - rs[x] as u32;
            d[x] = hp(s[x], nq.div(col[x]));
        }
    }

    /// An edge row of the column pass: `col += r1 + r2` (`sub`: `-=`), then `d = max(s -
    /// n * col / n^2 / den, 0)` (C's nested truncations equal one truncation by `n^2 * den`).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn col_edge(
        col: &mut [u32],
        r1: &[u16],
        r2: &[u16],
        sub: bool,
        s: &[u8],
        d: &mut [u8],
        ni: u32,
        div: Recip,
    ) {
        let len = col.len();
        let (r1, r2, s, d) = (&r1[..len], &r2[..len], &s[..len], &mut d[..len]);
        for x in 0..len {
            let v = r1[x] as u32 + r2[x] as u32;
            col[x] = if sub { col[x] - v } else { col[x] + v };
            d[x] = hp(s[x], div.div(ni * col[x]));
        }
    }

    /// The whole highpass (see the module); `row` is the row-pass kernel.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn highpass<R: FnMut(&[u8], &mut [u16])>(
        fs: usize,
        src: &[u8],
        imx: usize,
        imy: usize,
        ring: &mut Vec<u16>,
        col: &mut Vec<u32>,
        dest: &mut [u8],
        mut row: R,
    ) {
        // Divisions with k = 54 (quotients are 8-bit means, < 2^9): the column sums are at
        // most `255 n^2` (middle rows, d = n^2: `a * d <= 255 n^4 < 2^31 n < 2^39`), the
        // edge rows divide `n * col <= 255 n^3 < 2^31` by `d = n^2 (2i + 1) <= n^3 < 2^23`
        // (`a * d < 2^54`), the first row `col <= 255 n` by `n`.
        let n = 2 * fs + 1;
        let ni = n as u32;
        let nq = Recip::new(ni * ni, 54);
        let slots = n + 1;
        ring.clear();
        ring.resize(slots * imx, 0);
        let srow = |r: usize| &src[r * imx..(r + 1) * imx];
        for r in 0..n {
            row(srow(r), &mut ring[r * imx..(r + 1) * imx]);
        }
        col.clear();
        col.extend(ring[..imx].iter().map(|&v| v as u32));
        let by_n = Recip::new(ni, 54);
        for x in 0..imx {
            dest[x] = hp(src[x], by_n.div(col[x]));
        }
        let slot = |r: usize| (r % slots) * imx..(r % slots + 1) * imx;
        for i in 1..=fs {
            let div = Recip::new(ni * ni * (2 * i as u32 + 1), 54);
            let (r1, r2) = (&ring[slot(2 * i - 1)], &ring[slot(2 * i)]);
            let d = &mut dest[i * imx..(i + 1) * imx];
            col_edge(col, r1, r2, false, srow(i), d, ni, div);
        }
        for i in fs + 1..imy - fs {
            let add = slot(i + fs);
            row(srow(i + fs), &mut ring[add.clone()]);
            let d = &mut dest[i * imx..(i + 1) * imx];
            col_mid(col, &ring[add], &ring[slot(i - fs - 1)], srow(i), d, nq);
        }
        for i in (1..=fs).rev() {
            let div = Recip::new(ni * ni * (2 * i as u32 + 1), 54);
            let (r1, r2) = (&ring[slot(imy - 2 * i - 1)], &ring[slot(imy - 2 * i)]);
            let d = &mut dest[(imy - i) * imx..(imy - i + 1) * imx];
            col_edge(col, r1, r2, true, srow(imy - i), d, ni, div);
        }
    }

    /// [`highpass`] compiled for AVX2 (the column pass vectorises 8 columns wide).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn highpass_avx2(
        fs: usize,
        src: &[u8],
        imx: usize,
        imy: usize,
        ring: &mut Vec<u16>,
        col: &mut Vec<u32>,
        dest: &mut [u8],
        divs: &Divs,
    ) {
        highpass(fs, src, imx, imy, ring, col, dest, |s, a| {
            row_avx2(s, a, fs, divs)
        })
    }
}

/// `v` as a `Vec<B>` when `A` and `B` are the same type, else `v` back.
fn cast_vec<A: 'static, B: 'static>(v: Vec<A>) -> std::result::Result<Vec<B>, Vec<A>> {
    let mut v = Some(v);
    match (&mut v as &mut dyn Any).downcast_mut::<Option<Vec<B>>>() {
        Some(b) => Ok(b.take().unwrap_or_default()),
        None => Err(v.unwrap_or_default()),
    }
}

/// Whether [`fast_u8`] computes this highpass: 8-bit, and row sums fit `u16`, window
/// sums times `n` fit 31 bits (`n^3 * 255 < 2^31`), divisors below 2^23.
fn fast_u8_applies(n: usize) -> bool {
    n * 255 <= u16::MAX as usize
        && (n as u64).pow(3) * 255 < (1 << 31)
        && (n as u64).pow(3) < (1 << 23)
}

/// The 8-bit highpass through [`fast_u8`] with the kernels of `isa`.
fn highpass_u8(
    fs: usize,
    src: &GreyImage<u8>,
    scratch: &mut BlurScratch,
    mut dest: Vec<u8>,
    isa: fast_u8::Isa,
) -> Vec<u8> {
    let (imx, imy) = (src.width, src.height);
    // Every pixel is written (rows 0, 1..=fs, the middle, the last fs): a recycled
    // buffer of the right size is used as it is.
    if dest.len() != imx * imy {
        dest.clear();
        dest.resize(imx * imy, 0);
    }
    let divs = fast_u8::Divs::new(2 * fs + 1);
    let (ring, col) = (&mut scratch.ring16, &mut scratch.col);
    match isa {
        fast_u8::Isa::Portable => {
            fast_u8::highpass(fs, &src.data, imx, imy, ring, col, &mut dest, |s, a| {
                fast_u8::row_portable(s, a, fs, &divs)
            })
        }
        #[cfg(target_arch = "x86_64")]
        #[allow(unsafe_code)]
        fast_u8::Isa::Avx2 => {
            // SAFETY: `highpass_avx2` only needs the CPU to support AVX2, and `isa` is
            // `Avx2` only when `Isa::detect` found it with `is_x86_feature_detected!`
            // (or a test chose it after the same check).
            unsafe { fast_u8::highpass_avx2(fs, &src.data, imx, imy, ring, col, &mut dest, &divs) }
        }
    }
    dest
}

/// Reusable buffers of the box blur (row sums), for repeated calls on many images.
#[derive(Debug, Default, Clone)]
pub struct BlurScratch {
    ring32: Vec<i32>,
    ring64: Vec<i64>,
    ring16: Vec<u16>,
    col: Vec<u32>,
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
    if highpass && fast_u8_applies(n) {
        if let Some(src8) = (src as &dyn Any).downcast_ref::<GreyImage<u8>>() {
            // `T` is `u8` here: both casts succeed.
            let out8 = cast_vec::<T, u8>(out).unwrap_or_default();
            let data = highpass_u8(filt_span, src8, scratch, out8, fast_u8::Isa::detect());
            return GreyImage::new(imx, imy, cast_vec::<u8, T>(data).unwrap_or_default());
        }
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
            // The 8-bit fast path with each instruction set this CPU has.
            for isa in fast_u8::Isa::all() {
                let got = highpass_u8(fs, &img, &mut scratch, Vec::new(), isa);
                assert_eq!(
                    got, want_hp,
                    "round {round}: {imx} x {imy}, fs {fs}, {isa:?}"
                );
            }
        }
    }

    /// Both instruction sets on test_cavity-sized images (1280 x 1024, PyPTV's window),
    /// noisy and saturated, equal the reference (ground truth: the spec's formula).
    #[test]
    fn fast_u8_highpass_on_large_images() {
        let (imx, imy, fs) = (1280, 1024, 25);
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut scratch = BlurScratch::default();
        for kind in 0..3 {
            let data: Vec<u8> = (0..imx * imy)
                .map(|i| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    match kind {
                        0 => state as u8,
                        1 => 255 - (state % 3) as u8,
                        _ => ((i % imx) / 40 * 8) as u8 | ((state % 16 == 0) as u8 * 200),
                    }
                })
                .collect();
            let img = GreyImage::new(imx, imy, data.clone()).unwrap();
            let want: Vec<u8> = reference_box_blur(fs, &data, imx, imy)
                .iter()
                .zip(&data)
                .map(|(&b, &s)| s.saturating_sub(b))
                .collect();
            for isa in fast_u8::Isa::all() {
                let got = highpass_u8(fs, &img, &mut scratch, Vec::new(), isa);
                assert_eq!(got, want, "kind {kind}, {isa:?}");
                // A recycled output buffer's old contents do not matter.
                let got = highpass_u8(fs, &img, &mut scratch, vec![0xa5; imx * imy], isa);
                assert_eq!(got, want, "kind {kind}, {isa:?}, recycled");
            }
            let hp = subtract_box_blur(fs, &img).unwrap();
            assert_eq!(hp.data(), &want[..], "kind {kind}, dispatched");
        }
    }

    /// [`Recip`] equals integer division on every dividend the fast path divides, for
    /// window sizes up to PyPTV's (exhaustive), and on the extreme dividends up to the
    /// largest window the fast path takes (ground truth: integer division).
    #[test]
    fn recip_division_is_exact() {
        let largest = (1..400)
            .filter(|&n| n % 2 == 1 && fast_u8_applies(n))
            .max()
            .unwrap();
        assert_eq!(largest, 203);
        for n in [1u32, 3, 5, 7, 11, 21, 51, 101, 203] {
            let exhaustive = n <= 51;
            let check = |a_max: u32, d: u32, k: u32| {
                let r = Recip::new(d, k);
                let step = if exhaustive { 1 } else { (a_max / 5000).max(1) };
                let mut a = 0;
                while a <= a_max {
                    assert_eq!(r.div(a), a / d, "a {a}, d {d}, k {k}");
                    a += step;
                }
                for a in a_max.saturating_sub(300)..=a_max {
                    assert_eq!(r.div(a), a / d, "a {a}, d {d}, k {k}");
                }
            };
            // Row edges: accum * n / m, accum <= 255 m.
            for m in (3..=n).step_by(2) {
                check(255 * m * n, m, 32);
            }
            // Middle rows, the first row, the edge rows.
            check(255 * n * n, n * n, 54);
            check(255 * n, n, 54);
            for i in 1..=n / 2 {
                let rows = 2 * i + 1;
                check(n * rows * n * 255, n * n * rows, 54);
            }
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
