//! Grey images and liboptv's image filters (`image_processing.c`), plus the PyPTV
//! preprocessing steps around them (negative images, background subtraction, masks).
//!
//! All filters work in **pixel** coordinates on row-major images (row `y`, column `x`,
//! index `y * width + x`). With 8-bit images every function reproduces liboptv 0.3.2 bit
//! for bit, including its integer truncations, its edge normalisations and the
//! row wrap-around of the 3×3 filters. 16-bit images run through the same code with wider
//! accumulators (liboptv itself is 8-bit only).

use std::fmt::Debug;

use crate::error::{Error, Result};
use crate::params::Chfield;

mod box_blur;
pub use box_blur::{fast_box_blur, subtract_box_blur, subtract_box_blur_reusing, BlurScratch};

/// A grey value type: `u8` (liboptv's only type) or `u16` (the native 16-bit path).
pub trait Pixel: Copy + Default + Ord + Debug + Send + Sync + 'static {
    /// The largest grey value (255 or 65535).
    const MAX: u16;
    /// The value as an `i64`.
    fn to_i64(self) -> i64;
    /// The value as an `i32`.
    fn to_i32(self) -> i32;
    /// `v` stored into the type as C's assignment to an unsigned type does (modulo 2^bits).
    fn from_i64_wrapping(v: i64) -> Self;
}

impl Pixel for u8 {
    const MAX: u16 = 255;
    #[inline(always)]
    fn to_i64(self) -> i64 {
        self as i64
    }
    #[inline(always)]
    fn to_i32(self) -> i32 {
        self as i32
    }
    #[inline(always)]
    fn from_i64_wrapping(v: i64) -> Self {
        v as u8
    }
}

impl Pixel for u16 {
    const MAX: u16 = 65535;
    #[inline(always)]
    fn to_i64(self) -> i64 {
        self as i64
    }
    #[inline(always)]
    fn to_i32(self) -> i32 {
        self as i32
    }
    #[inline(always)]
    fn from_i64_wrapping(v: i64) -> Self {
        v as u16
    }
}

/// A row-major grey image of `width × height` pixels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GreyImage<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

impl<T: Pixel> GreyImage<T> {
    /// An image from its row-major pixels; `data.len()` must be `width * height` and both
    /// sizes positive.
    pub fn new(width: usize, height: usize, data: Vec<T>) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(Error::invalid(
                "image size",
                format!("{width} x {height} px: both sizes must be positive"),
            ));
        }
        match width.checked_mul(height) {
            Some(n) if n == data.len() => Ok(GreyImage {
                width,
                height,
                data,
            }),
            _ => Err(Error::invalid(
                "image data",
                format!(
                    "{} pixels given for a {width} x {height} px image",
                    data.len()
                ),
            )),
        }
    }

    /// An image with every pixel set to `value`.
    pub fn filled(width: usize, height: usize, value: T) -> Result<Self> {
        let n = width
            .checked_mul(height)
            .ok_or_else(|| Error::invalid("image size", "width * height overflows"))?;
        Self::new(width, height, vec![value; n])
    }

    /// Width (number of columns), pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height (number of rows), pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The row-major pixels.
    pub fn data(&self) -> &[T] {
        &self.data
    }

    /// The row-major pixels, mutable (the size cannot change).
    pub fn data_mut(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// The pixel vector.
    pub fn into_data(self) -> Vec<T> {
        self.data
    }

    /// Pixel at column `x`, row `y`; `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<T> {
        if x < self.width && y < self.height {
            Some(self.data[y * self.width + x])
        } else {
            None
        }
    }

    /// Row `y`.
    pub fn row(&self, y: usize) -> &[T] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    fn same_size<U>(&self, other: &GreyImage<U>, what: &str) -> Result<()> {
        if self.width == other.width && self.height == other.height {
            Ok(())
        } else {
            Err(Error::invalid(
                what,
                format!(
                    "{} x {} px, but the image is {} x {} px",
                    other.width, other.height, self.width, self.height
                ),
            ))
        }
    }
}

impl GreyImage<u16> {
    /// PyPTV's conversion to 8 bit (`skimage.img_as_ubyte` of a `uint16` array): the high
    /// byte, `v >> 8`. Images that use only the low bits (12-bit cameras) become dark; see
    /// [`GreyImage::to_u8_scaled`] for a conversion that keeps their range.
    pub fn to_u8_pyptv(&self) -> GreyImage<u8> {
        GreyImage {
            width: self.width,
            height: self.height,
            data: self.data.iter().map(|&v| (v >> 8) as u8).collect(),
        }
    }

    /// Conversion to 8 bit by `v * 255 / max` (truncating), where `max` is the largest
    /// value the camera produces (e.g. 4095 for 12-bit data). Not a PyPTV step.
    pub fn to_u8_scaled(&self, max: u16) -> Result<GreyImage<u8>> {
        if max == 0 {
            return Err(Error::invalid("16-bit scale maximum", "must be positive"));
        }
        let m = max as u32;
        Ok(GreyImage {
            width: self.width,
            height: self.height,
            data: self
                .data
                .iter()
                .map(|&v| ((v as u32).min(m) * 255 / m) as u8)
                .collect(),
        })
    }
}

/// PyPTV's negative image (`255 - img` for 8 bit; `65535 - img` for 16 bit).
pub fn negative<T: Pixel>(img: &GreyImage<T>) -> GreyImage<T> {
    let max = T::MAX as i64;
    GreyImage {
        width: img.width,
        height: img.height,
        data: img
            .data
            .iter()
            .map(|&v| T::from_i64_wrapping(max - v.to_i64()))
            .collect(),
    }
}

/// liboptv's `subtract_img`: `max(a - b, 0)` per pixel. This is also the background
/// subtraction PyPTV intends ("clipped to 0..255").
pub fn subtract_img<T: Pixel>(a: &GreyImage<T>, b: &GreyImage<T>) -> Result<GreyImage<T>> {
    a.same_size(b, "subtracted image")?;
    Ok(GreyImage {
        width: a.width,
        height: a.height,
        data: a
            .data
            .iter()
            .zip(&b.data)
            .map(|(&x, &y)| {
                if x > y {
                    T::from_i64_wrapping(x.to_i64() - y.to_i64())
                } else {
                    T::default()
                }
            })
            .collect(),
    })
}

/// How a background image is subtracted from a frame (PyPTV's masking step).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackgroundMode {
    /// `max(img - background, 0)`: what PyPTV means (its `np.clip(img - background, 0, 255)`).
    #[default]
    Clamp,
    /// PyPTV's literal result: numpy subtracts two `uint8` arrays modulo 256 *before* its
    /// clip, so darker-than-background pixels wrap to bright values. Bit compatibility only.
    PyptvWrapping,
}

/// PyPTV's background subtraction (`masking.mask_flag`): `img - background` per pixel.
pub fn subtract_background(
    img: &GreyImage<u8>,
    background: &GreyImage<u8>,
    mode: BackgroundMode,
) -> Result<GreyImage<u8>> {
    match mode {
        BackgroundMode::Clamp => subtract_img(img, background),
        BackgroundMode::PyptvWrapping => {
            img.same_size(background, "background image")?;
            Ok(GreyImage {
                width: img.width,
                height: img.height,
                data: img
                    .data
                    .iter()
                    .zip(&background.data)
                    .map(|(&x, &y)| x.wrapping_sub(y))
                    .collect(),
            })
        }
    }
}

/// liboptv's `subtract_mask`: pixels where `mask == 0` become 0, the others keep their value.
pub fn subtract_mask<T: Pixel, M: Pixel>(
    img: &GreyImage<T>,
    mask: &GreyImage<M>,
) -> Result<GreyImage<T>> {
    img.same_size(mask, "mask image")?;
    Ok(GreyImage {
        width: img.width,
        height: img.height,
        data: img
            .data
            .iter()
            .zip(&mask.data)
            .map(|(&v, &m)| if m == M::default() { T::default() } else { v })
            .collect(),
    })
}

/// The linear index range liboptv's 3×3 filters write: `[imx + 1, imx*imy - imx - 1)`.
fn filter_range(imx: usize, imy: usize) -> std::ops::Range<usize> {
    let start = imx + 1;
    let end = (imx * imy).saturating_sub(imx + 1);
    start..end.max(start)
}

/// liboptv's `lowpass_3` applied **in place**, as `prepare_image` does with `filter_hp = 1`:
/// for linear index `i` in `[imx+1, imx*imy-imx-1)`, `img[i] = (Σ of the 9 values around
/// i) / 9`, with linear indexing (rows wrap around at the left/right edges) and with the
/// already written pixels feeding later sums. Other pixels are left alone.
pub fn lowpass_3_in_place<T: Pixel>(img: &mut GreyImage<T>) {
    let imx = img.width;
    let d = &mut img.data;
    for i in filter_range(imx, img.height) {
        let s: i64 = [
            i - imx - 1,
            i - imx,
            i - imx + 1,
            i - 1,
            i,
            i + 1,
            i + imx - 1,
            i + imx,
            i + imx + 1,
        ]
        .iter()
        .map(|&k| d[k].to_i64())
        .sum();
        d[i] = T::from_i64_wrapping(s / 9);
    }
}

/// liboptv's `lowpass_3(img, out)` with separate buffers: writes the pixels of the range
/// `[imx+1, imx*imy-imx-1)` of `out` (others untouched) from the unmodified `img`.
pub fn lowpass_3<T: Pixel>(img: &GreyImage<T>, out: &mut GreyImage<T>) -> Result<()> {
    img.same_size(out, "lowpass output")?;
    let imx = img.width;
    let d = &img.data;
    for i in filter_range(imx, img.height) {
        let s: i64 = (d[i - imx - 1..=i - imx + 1].iter())
            .chain(&d[i - 1..=i + 1])
            .chain(&d[i + imx - 1..=i + imx + 1])
            .map(|v| v.to_i64())
            .sum();
        out.data[i] = T::from_i64_wrapping(s / 9);
    }
    Ok(())
}

/// A 3×3 filter kernel, row-major (`kernel[r][c]` weights the pixel at row offset `r-1`,
/// column offset `c-1`), liboptv's `filter_t`.
pub type Filter3 = [[f64; 3]; 3];

/// C's conversion of a double to `unsigned short` as x86 compilers emit it (truncate toward
/// zero into a 32-bit int, keep the low 16 bits).
#[inline(always)]
fn double_to_u16_c(v: f64) -> u16 {
    (v as i32) as u16
}

/// One `filter_3` value: `(u16)((u16)(Σ k·v) / sum)` clamped to `[8, 255]`.
#[inline(always)]
fn filter_3_value(vals: [i64; 9], kernel: &Filter3, sum: f64) -> i64 {
    let mut acc = 0.0f64;
    for r in 0..3 {
        for c in 0..3 {
            acc += kernel[r][c] * vals[3 * r + c] as f64;
        }
    }
    let buf = double_to_u16_c(acc);
    let buf = double_to_u16_c(buf as f64 / sum);
    buf.clamp(8, 255) as i64
}

fn kernel_sum(kernel: &Filter3) -> Result<f64> {
    let sum: f64 = kernel.iter().flatten().sum();
    if sum == 0.0 {
        return Err(Error::invalid(
            "3x3 filter",
            "its coefficients sum to 0 (liboptv's filter_3 refuses such a filter)",
        ));
    }
    Ok(sum)
}

/// liboptv's `filter_3(img, out, filt)` with separate buffers: for linear index `i` in
/// `[imx+1, imx*imy-imx-1)`, `out[i] = clamp((u16)((u16)(Σ filt·img) / Σfilt), 8, 255)`
/// (row wrap-around as [`lowpass_3`]). Error when the kernel sums to 0.
pub fn filter_3(img: &GreyImage<u8>, out: &mut GreyImage<u8>, kernel: &Filter3) -> Result<()> {
    img.same_size(out, "filter output")?;
    let sum = kernel_sum(kernel)?;
    let imx = img.width;
    let d = &img.data;
    for i in filter_range(imx, img.height) {
        let vals = nine(d, i, imx);
        out.data[i] = filter_3_value(vals, kernel, sum) as u8;
    }
    Ok(())
}

/// liboptv's `filter_3` applied in place, as `prepare_image` does with `filter_hp = 2`.
pub fn filter_3_in_place(img: &mut GreyImage<u8>, kernel: &Filter3) -> Result<()> {
    let sum = kernel_sum(kernel)?;
    let imx = img.width;
    for i in filter_range(imx, img.height) {
        let vals = nine(&img.data, i, imx);
        img.data[i] = filter_3_value(vals, kernel, sum) as u8;
    }
    Ok(())
}

#[inline(always)]
fn nine<T: Pixel>(d: &[T], i: usize, imx: usize) -> [i64; 9] {
    [
        d[i - imx - 1].to_i64(),
        d[i - imx].to_i64(),
        d[i - imx + 1].to_i64(),
        d[i - 1].to_i64(),
        d[i].to_i64(),
        d[i + 1].to_i64(),
        d[i + imx - 1].to_i64(),
        d[i + imx].to_i64(),
        d[i + imx + 1].to_i64(),
    ]
}

/// liboptv's `split(img, field)`: for an odd (even) field, rows `2y + 1` (`2y`) are packed
/// into the top `height / 2` rows; then every pixel from linear index `width*height / 2` on
/// is set to 2 (so the bottom half starts in the middle of a row for odd heights).
/// `Chfield::Frame` leaves the image unchanged; another code splits as liboptv's
/// `half_selector % 2` decides (odd rows for an odd code, even rows for an even one).
pub fn split<T: Pixel>(img: &mut GreyImage<T>, field: Chfield) {
    let (imx, imy) = (img.width, img.height);
    let offset = match field {
        Chfield::Frame => return,
        Chfield::Odd => imx,
        Chfield::Even => 0,
        Chfield::Other(c) if c % 2 != 0 => imx,
        Chfield::Other(_) => 0,
    };
    for i in 0..imy / 2 {
        let src = 2 * imx * i + offset;
        img.data.copy_within(src..src + imx, imx * i);
    }
    let half = imx * imy / 2;
    let two = T::from_i64_wrapping(2);
    img.data[half..].iter_mut().for_each(|v| *v = two);
}

/// `prepare_image`'s field split: [`split`] for `chfield` 1 and 2 only (liboptv's
/// `if (cpar->chfield == 1 || cpar->chfield == 2)`); any other code leaves the image whole.
pub fn split_fields<T: Pixel>(img: &mut GreyImage<T>, chfield: Chfield) {
    if matches!(chfield, Chfield::Odd | Chfield::Even) {
        split(img, chfield);
    }
}

/// The optional 3×3 filter `prepare_image` applies after the highpass (`filter_hp`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum HighpassFilter {
    /// 0: none (PyPTV's choice).
    #[default]
    None,
    /// 1: `lowpass_3`, in place.
    Lowpass3,
    /// 2: `filter_3` with this kernel (liboptv reads it from a filter file), in place.
    Kernel(Filter3),
}

/// liboptv's `prepare_image(img, img_hp, dim_lp, filter_hp, filter_file, cpar)`: subtracts
/// the `fast_box_blur(dim_lp)` lowpass (clamped at 0), splits interlaced fields when
/// `chfield` is 1 or 2 ([`split_fields`]), then applies `filter`. PyPTV's batch calls it with
/// `dim_lp = 25, filter = None` (see [`PYPTV_HIGHPASS_SIZE`]).
pub fn prepare_image<T: Pixel>(
    img: &GreyImage<T>,
    dim_lp: usize,
    filter: &HighpassFilter,
    chfield: Chfield,
) -> Result<GreyImage<T>> {
    let mut hp = subtract_box_blur(dim_lp, img)?;
    split_fields(&mut hp, chfield);
    match filter {
        HighpassFilter::None => {}
        HighpassFilter::Lowpass3 => lowpass_3_in_place(&mut hp),
        HighpassFilter::Kernel(k) => {
            // liboptv's filter_3 is 8-bit only.
            if T::MAX != 255 {
                return Err(Error::invalid(
                    "highpass filter",
                    "filter_3 (filter_hp = 2) exists for 8-bit images only",
                ));
            }
            let mut as_u8 = GreyImage::new(
                hp.width,
                hp.height,
                hp.data
                    .iter()
                    .map(|v| v.to_i64().clamp(0, 255) as u8)
                    .collect(),
            )?;
            filter_3_in_place(&mut as_u8, k)?;
            hp = GreyImage::new(
                hp.width,
                hp.height,
                as_u8
                    .data
                    .iter()
                    .map(|&v| T::from_i64_wrapping(v as i64))
                    .collect(),
            )?;
        }
    }
    Ok(hp)
}

/// The lowpass half-size PyPTV's batch and GUI use: `preprocess_image(img, 0, cpar, 25)`.
pub const PYPTV_HIGHPASS_SIZE: usize = 25;

/// PyPTV's highpass: [`prepare_image`] with `dim_lp = 25` and no extra filter.
pub fn highpass_pyptv<T: Pixel>(img: &GreyImage<T>, chfield: Chfield) -> Result<GreyImage<T>> {
    prepare_image(img, PYPTV_HIGHPASS_SIZE, &HighpassFilter::None, chfield)
}

/// Running minimum of `src` over windows of `2 r + 1` samples (clipped at the ends),
/// written to `dst` (the same length).
fn running_min(src: &[f32], dst: &mut [f32], r: usize) {
    let n = src.len();
    // Van Herk / Gil-Werman: prefix minima within blocks of `2 r + 1`, suffix minima
    // within the same blocks; the window's minimum is the smaller of a suffix and a prefix.
    let w = 2 * r + 1;
    let mut pre = vec![0f32; n];
    let mut suf = vec![0f32; n];
    for i in 0..n {
        pre[i] = if i % w == 0 {
            src[i]
        } else {
            pre[i - 1].min(src[i])
        };
    }
    for i in (0..n).rev() {
        suf[i] = if i % w == w - 1 || i == n - 1 {
            src[i]
        } else {
            suf[i + 1].min(src[i])
        };
    }
    for (i, d) in dst.iter_mut().enumerate() {
        let (lo, hi) = (i.saturating_sub(r), (i + r).min(n - 1));
        *d = suf[lo].min(pre[hi]);
    }
}

/// Background removal for dense particle images: subtracts the **sliding minimum**
/// over `(2 radius + 1)^2` pixels, smoothed by a box mean of the same size, from a grey
/// image (`width x height`, row-major, in place). Unlike the highpass (image minus its
/// box mean), the minimum carries no particle light however dense the seeding, so
/// overlapping particle images keep their amplitude; walls and reflections broader than
/// the window are removed. Values may go slightly negative (noise below the smoothed
/// minimum).
pub fn subtract_sliding_minimum(img: &mut [f32], width: usize, height: usize, radius: usize) {
    if img.len() != width * height || width == 0 || height == 0 {
        return;
    }
    let mut bg = vec![0f32; img.len()];
    let mut row = vec![0f32; width];
    for j in 0..height {
        running_min(&img[j * width..(j + 1) * width], &mut row, radius);
        bg[j * width..(j + 1) * width].copy_from_slice(&row);
    }
    let (mut col, mut out) = (vec![0f32; height], vec![0f32; height]);
    for i in 0..width {
        for j in 0..height {
            col[j] = bg[j * width + i];
        }
        running_min(&col, &mut out, radius);
        for j in 0..height {
            bg[j * width + i] = out[j];
        }
    }
    // Box mean of the minimum (separable, clipped windows), in f64 running sums.
    let mean1d = |src: &[f32], dst: &mut [f32]| {
        let n = src.len();
        let mut acc = vec![0f64; n + 1];
        for k in 0..n {
            acc[k + 1] = acc[k] + f64::from(src[k]);
        }
        for (k, d) in dst.iter_mut().enumerate() {
            let (lo, hi) = (k.saturating_sub(radius), (k + radius + 1).min(n));
            *d = ((acc[hi] - acc[lo]) / (hi - lo) as f64) as f32;
        }
    };
    for j in 0..height {
        mean1d(&bg[j * width..(j + 1) * width], &mut row);
        bg[j * width..(j + 1) * width].copy_from_slice(&row);
    }
    for i in 0..width {
        for j in 0..height {
            col[j] = bg[j * width + i];
        }
        mean1d(&col, &mut out);
        for j in 0..height {
            bg[j * width + i] = out[j];
        }
    }
    for (v, b) in img.iter_mut().zip(&bg) {
        *v -= b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sliding_minimum_keeps_crowded_spots_and_removes_a_ramp() {
        // A ramp background plus two overlapping bright spots: the spots' light stays
        // whole (the highpass would subtract a part of it), the ramp goes.
        let (w, h) = (64usize, 48usize);
        let mut img: Vec<f32> = (0..w * h).map(|k| 10.0 + 0.5 * (k % w) as f32).collect();
        for (cx, cy) in [(30.0f32, 20.0f32), (33.0, 21.0)] {
            for j in 0..h {
                for i in 0..w {
                    let (dx, dy) = (i as f32 - cx, j as f32 - cy);
                    img[j * w + i] += 100.0 * (-(dx * dx + dy * dy) / 2.0).exp();
                }
            }
        }
        let mut out = img.clone();
        subtract_sliding_minimum(&mut out, w, h, 7);
        // Far from the spots the ramp is removed (linear ramp: the smoothed minimum is
        // the ramp minus the window's half width times the slope).
        assert!(
            out[5 * w + 5].abs() <= 0.5 * 7.0 + 1e-3,
            "{}",
            out[5 * w + 5]
        );
        // At a spot's centre nearly all its light is kept.
        let peak = out[20 * w + 30] - out[5 * w + 30];
        assert!(peak > 99.0, "{peak}");
        // Running minimum by hand.
        let mut d = vec![0f32; 7];
        running_min(&[5.0, 3.0, 4.0, 9.0, 1.0, 8.0, 7.0], &mut d, 1);
        assert_eq!(d, vec![3.0, 3.0, 3.0, 1.0, 1.0, 1.0, 7.0]);
    }

    /// The 5×5 test image of liboptv's `check_image_proc.c` and `test_image_processing.py`:
    /// a 3×3 block of 255 in a zero frame.
    fn block() -> GreyImage<u8> {
        let mut d = vec![0u8; 25];
        for y in 1..4 {
            for x in 1..4 {
                d[y * 5 + x] = 255;
            }
        }
        GreyImage::new(5, 5, d).unwrap()
    }

    #[test]
    fn constructor_validates() {
        assert!(GreyImage::new(3, 2, vec![0u8; 6]).is_ok());
        assert!(GreyImage::new(3, 2, vec![0u8; 5]).is_err());
        assert!(GreyImage::<u8>::new(0, 2, vec![]).is_err());
    }

    /// check_image_proc.c `test_general_filter`: cross kernel 0.2, compared from index 6
    /// to 25 - 6.
    #[test]
    fn general_filter_liboptv() {
        let k = [[0.0, 0.2, 0.0], [0.2, 0.2, 0.2], [0.0, 0.2, 0.0]];
        let correct: [u8; 25] = [
            0, 0, 0, 0, 0, 0, 153, 204, 153, 51, 51, 204, 255, 204, 51, 51, 153, 204, 153, 0, 0, 0,
            0, 0, 0,
        ];
        let img = block();
        let mut out = GreyImage::filled(5, 5, 0u8).unwrap();
        filter_3(&img, &mut out, &k).unwrap();
        assert_eq!(&out.data()[6..19], &correct[6..19]);
        let zero = [[0.0; 3]; 3];
        assert!(filter_3(&img, &mut out, &zero).is_err());
    }

    /// check_image_proc.c `test_mean_filter`: the all-ones kernel equals lowpass_3.
    #[test]
    fn mean_filter_equals_lowpass() {
        let k = [[1.0; 3]; 3];
        let img = block();
        let mut a = GreyImage::filled(5, 5, 0u8).unwrap();
        let mut b = GreyImage::filled(5, 5, 0u8).unwrap();
        filter_3(&img, &mut a, &k).unwrap();
        lowpass_3(&img, &mut b).unwrap();
        assert_eq!(&a.data()[6..19], &b.data()[6..19]);
    }

    /// check_image_proc.c `test_box_blur`: fast_box_blur(1) equals lowpass_3 with the edge
    /// columns zeroed.
    #[test]
    fn box_blur_equals_lowpass_without_wrap() {
        let img = block();
        let blur = fast_box_blur(1, &img).unwrap();
        let mut mean = GreyImage::filled(5, 5, 0u8).unwrap();
        lowpass_3(&img, &mut mean).unwrap();
        for row in 0..5 {
            mean.data_mut()[5 * row] = 0;
            mean.data_mut()[5 * row + 4] = 0;
        }
        assert_eq!(&blur.data()[6..19], &mean.data()[6..19]);
        assert!(fast_box_blur(3, &img).is_err());
    }

    /// check_image_proc.c `test_split`.
    #[test]
    fn split_fields() {
        let mut odd = block();
        split(&mut odd, Chfield::Odd);
        assert_eq!(
            &odd.data()[..10],
            &[0, 255, 255, 255, 0, 0, 255, 255, 255, 0]
        );
        assert!(odd.data()[12..].iter().all(|&v| v == 2));
        let mut even = block();
        split(&mut even, Chfield::Even);
        assert_eq!(&even.data()[..10], &[0, 0, 0, 0, 0, 0, 255, 255, 255, 0]);
        assert!(even.data()[12..].iter().all(|&v| v == 2));
        let mut frame = block();
        split(&mut frame, Chfield::Frame);
        assert_eq!(frame, block());
        // Other codes as liboptv's `half_selector % 2`: odd (also negative) as 1, even as 2.
        for (code, like) in [(3, &odd), (-1, &odd), (4, &even), (-2, &even)] {
            let mut img = block();
            split(&mut img, Chfield::from_code(code).unwrap());
            assert_eq!(&img, like, "chfield {code}");
            // prepare_image's split: only 1 and 2.
            let mut img = block();
            super::split_fields(&mut img, Chfield::from_code(code).unwrap());
            assert_eq!(img, block(), "chfield {code}");
        }
        let mut img = block();
        super::split_fields(&mut img, Chfield::Odd);
        assert_eq!(&img, &odd);
    }

    /// check_image_proc.c `test_subtract_img` and `test_subtract_mask`.
    #[test]
    fn subtract_and_mask() {
        let img = block();
        let zero = GreyImage::filled(5, 5, 0u8).unwrap();
        let same = subtract_img(&img, &zero).unwrap();
        assert_eq!(same, img);
        assert_eq!(subtract_img(&img, &same).unwrap(), zero);
        let ones = GreyImage::filled(5, 5, 1u8).unwrap();
        assert_eq!(subtract_mask(&img, &ones).unwrap(), img);
        let mut mask2 = ones.clone();
        mask2.data_mut()[12] = 0;
        let mut correct = img.clone();
        correct.data_mut()[12] = 0;
        assert_eq!(subtract_mask(&img, &mask2).unwrap(), correct);
        let small = GreyImage::filled(4, 5, 0u8).unwrap();
        assert!(subtract_img(&img, &small).is_err());
    }

    /// test_image_processing.py: prepare_image(block, dim_lp 1, filter 0) is the full 5×5
    /// array below.
    #[test]
    fn prepare_image_python_binding_figures() {
        let hp = prepare_image(&block(), 1, &HighpassFilter::None, Chfield::Frame).unwrap();
        #[rustfmt::skip]
        let correct: [u8; 25] = [
            0, 0, 0, 0, 0,
            0, 142, 85, 142, 0,
            0, 85, 0, 85, 0,
            0, 142, 85, 142, 0,
            0, 0, 0, 0, 0,
        ];
        assert_eq!(hp.data(), &correct);
    }

    #[test]
    fn negative_and_background() {
        let img = GreyImage::new(3, 1, vec![0u8, 10, 255]).unwrap();
        assert_eq!(negative(&img).data(), &[255, 245, 0]);
        let bg = GreyImage::new(3, 1, vec![5u8, 5, 5]).unwrap();
        assert_eq!(
            subtract_background(&img, &bg, BackgroundMode::Clamp)
                .unwrap()
                .data(),
            &[0, 5, 250]
        );
        assert_eq!(
            subtract_background(&img, &bg, BackgroundMode::PyptvWrapping)
                .unwrap()
                .data(),
            &[251, 5, 250]
        );
        let wide = GreyImage::new(2, 1, vec![0x1234u16, 0xff00]).unwrap();
        assert_eq!(wide.to_u8_pyptv().data(), &[0x12, 0xff]);
        assert_eq!(wide.to_u8_scaled(0xff00).unwrap().data(), &[18, 255]);
    }
}
