//! Image files: TIFF (8/16 bit; uncompressed, LZW, deflate, PackBits), PNG, BMP, JPEG
//! through the `image` crate, headerless raw 8-bit files of a given size, and liboptv's
//! 3×3 filter files.
//!
//! The format is recognised from the file's content, not its name (test_cavity's frames
//! `img/cam1.10000` are extension-less TIFFs). Colour images become grey as PyPTV does
//! (`skimage.color.rgb2gray`, then `img_as_ubyte`); 16-bit grey images keep their precision
//! in [`Image::U16`] and convert to 8 bit as PyPTV does ([`GreyImage::to_u8_pyptv`]).

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, ImageReader};

use super::tokens::{read_text, Tokens};
use crate::error::{Error, Result};
use crate::image_processing::{Filter3, GreyImage};

/// A decoded grey image at its native depth.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Image {
    /// 8-bit grey (liboptv's only type).
    U8(GreyImage<u8>),
    /// 16-bit grey.
    U16(GreyImage<u16>),
}

impl Image {
    /// Width, pixels.
    pub fn width(&self) -> usize {
        match self {
            Image::U8(i) => i.width(),
            Image::U16(i) => i.width(),
        }
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        match self {
            Image::U8(i) => i.height(),
            Image::U16(i) => i.height(),
        }
    }

    /// The 8-bit image PyPTV's pipeline works on: 8-bit data as is, 16-bit data through
    /// `img_as_ubyte` (`v >> 8`).
    pub fn into_u8_pyptv(self) -> GreyImage<u8> {
        match self {
            Image::U8(i) => i,
            Image::U16(i) => i.to_u8_pyptv(),
        }
    }
}

fn image_error(path: &Path, message: impl Into<String>) -> Error {
    Error::Image {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The most a compressed image may expand by: decoded bytes per byte of the file. TIFF LZW
/// reaches ~2730 (a 12-bit code for a 4096-byte string), deflate (PNG, TIFF) 1032, PackBits
/// 64, JPEG a few hundred. A file claiming a larger image than this times its size is
/// refused before its pixels are allocated.
pub const MAX_EXPANSION: usize = 4096;

/// The most [`decode_image_with_crate`] lets a decoder allocate for a file of `len` bytes:
/// [`MAX_EXPANSION`] bytes per byte + 64 KiB, at most the `image` crate's default 512 MiB.
pub fn max_alloc(len: usize) -> u64 {
    let most = (len as u64)
        .saturating_mul(MAX_EXPANSION as u64)
        .saturating_add(64 << 10);
    most.min(512 << 20)
}

const SUPPORTED: &str = "supported: TIFF, PNG, BMP, JPEG; headerless 8-bit raw files need \
                         the `.raw` extension and the image size";

/// skimage's `rgb2gray` + `img_as_ubyte` for channel values already scaled to [0, 1]:
/// `rint(255 * (0.2125 r + 0.7154 g + 0.0721 b))` (ties to even), in f64.
#[inline]
fn rgb_to_grey_pyptv(r: f64, g: f64, b: f64) -> u8 {
    let v = r * 0.2125 + g * 0.7154 + b * 0.0721;
    (v * 255.0).round_ties_even().clamp(0.0, 255.0) as u8
}

fn grey_from_rgb<const C: usize>(
    path: &Path,
    w: u32,
    h: u32,
    raw: &[impl Copy + Into<f64>],
    max: f64,
) -> Result<GreyImage<u8>> {
    let data = raw
        .chunks_exact(C)
        .map(|p| rgb_to_grey_pyptv(p[0].into() / max, p[1].into() / max, p[2].into() / max))
        .collect();
    GreyImage::new(w as usize, h as usize, data).map_err(|e| image_error(path, e.to_string()))
}

fn from_dynamic(path: &Path, img: DynamicImage) -> Result<Image> {
    let (w, h) = (img.width(), img.height());
    let wrap = |r: Result<GreyImage<u8>>| r.map(Image::U8);
    match img {
        DynamicImage::ImageLuma8(b) => GreyImage::new(w as usize, h as usize, b.into_raw())
            .map(Image::U8)
            .map_err(|e| image_error(path, e.to_string())),
        DynamicImage::ImageLuma16(b) => GreyImage::new(w as usize, h as usize, b.into_raw())
            .map(Image::U16)
            .map_err(|e| image_error(path, e.to_string())),
        // Grey + alpha: the alpha channel is ignored.
        DynamicImage::ImageLumaA8(b) => {
            let d = b.into_raw().chunks_exact(2).map(|p| p[0]).collect();
            GreyImage::new(w as usize, h as usize, d)
                .map(Image::U8)
                .map_err(|e| image_error(path, e.to_string()))
        }
        DynamicImage::ImageLumaA16(b) => {
            let d = b.into_raw().chunks_exact(2).map(|p| p[0]).collect();
            GreyImage::new(w as usize, h as usize, d)
                .map(Image::U16)
                .map_err(|e| image_error(path, e.to_string()))
        }
        // Colour: PyPTV's rgb2gray (alpha ignored), to 8 bit.
        DynamicImage::ImageRgb8(b) => wrap(grey_from_rgb::<3>(path, w, h, b.as_raw(), 255.0)),
        DynamicImage::ImageRgba8(b) => wrap(grey_from_rgb::<4>(path, w, h, b.as_raw(), 255.0)),
        DynamicImage::ImageRgb16(b) => wrap(grey_from_rgb::<3>(path, w, h, b.as_raw(), 65535.0)),
        DynamicImage::ImageRgba16(b) => wrap(grey_from_rgb::<4>(path, w, h, b.as_raw(), 65535.0)),
        other => Err(image_error(
            path,
            format!(
                "unsupported pixel type {:?} (8- or 16-bit grey or colour expected)",
                other.color()
            ),
        )),
    }
}

/// Decodes an image file's bytes; `path` names the file in errors.
pub fn decode_image(path: &Path, bytes: &[u8]) -> Result<Image> {
    if bytes.is_empty() {
        return Err(image_error(path, "empty file"));
    }
    match super::tiff_fast::decode(bytes) {
        Some(super::tiff_fast::FastTiff::U8(g)) => return Ok(Image::U8(g)),
        Some(super::tiff_fast::FastTiff::U16(g)) => return Ok(Image::U16(g)),
        None => {}
    }
    decode_image_with_crate(path, bytes)
}

/// [`decode_image`] through the `image` crate only (no TIFF fast path).
pub fn decode_image_with_crate(path: &Path, bytes: &[u8]) -> Result<Image> {
    if bytes.is_empty() {
        return Err(image_error(path, "empty file"));
    }
    if let Some((tag, count, size)) = super::tiff_fast::entry_beyond_file(bytes) {
        return Err(image_error(
            path,
            format!(
                "corrupt TIFF: tag {tag} claims {count} values of {size} bytes, more than the \
                 file's {} bytes hold",
                bytes.len()
            ),
        ));
    }
    let mut reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| image_error(path, e.to_string()))?;
    // The decoders allocate what the header claims before decoding (the `image` crate
    // checks it against `max_alloc` first): at most what the file can expand to.
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(max_alloc(bytes.len()));
    reader.limits(limits);
    if reader.format().is_none() {
        return Err(image_error(
            path,
            format!("not an image file of a known format ({SUPPORTED})"),
        ));
    }
    let img = reader.decode().map_err(|e| {
        let kind = match &e {
            image::ImageError::Unsupported(_) => "unsupported image variant",
            image::ImageError::Decoding(_) | image::ImageError::IoError(_) => {
                "corrupt or truncated image"
            }
            image::ImageError::Limits(_) => {
                return image_error(
                    path,
                    format!(
                        "image too large for a file of {} bytes (its header claims more pixels \
                         than the file can hold; at most {MAX_EXPANSION} decoded bytes per \
                         file byte): {e}",
                        bytes.len()
                    ),
                )
            }
            _ => "cannot decode image",
        };
        image_error(path, format!("{kind}: {e}"))
    })?;
    from_dynamic(path, img)
}

/// Reads and decodes an image file at its native depth. Files with the extension `.raw`
/// cannot be decoded without a size: use [`read_raw_u8`] (or [`read_image_sized`]).
pub fn read_image(path: &Path) -> Result<Image> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_image(path, &bytes)
}

/// Reads an image that must be `width × height` pixels: a `.raw` file is read as headerless
/// 8-bit data of that size, any other file is decoded and its size checked.
pub fn read_image_sized(path: &Path, width: usize, height: usize) -> Result<Image> {
    let is_raw = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("raw"));
    let img = if is_raw {
        Image::U8(read_raw_u8(path, width, height)?)
    } else {
        read_image(path)?
    };
    check_size(path, &img, width, height)?;
    Ok(img)
}

/// [`read_image_sized`] reusing buffers: the file is read into `bytes` (its capacity kept
/// for the next call) and a TIFF on the fast path is decoded into `pixels` (a recycled
/// vector, contents ignored). Same results and errors.
pub fn read_image_sized_reusing(
    path: &Path,
    width: usize,
    height: usize,
    bytes: &mut Vec<u8>,
    pixels: Vec<u8>,
) -> Result<Image> {
    let is_raw = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("raw"));
    if is_raw {
        return read_image_sized(path, width, height);
    }
    bytes.clear();
    std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_to_end(&mut f, bytes))
        .map_err(|e| Error::io(path, e))?;
    let img = match super::tiff_fast::decode_with(bytes, pixels) {
        Some(super::tiff_fast::FastTiff::U8(g)) => Image::U8(g),
        Some(super::tiff_fast::FastTiff::U16(g)) => Image::U16(g),
        None => decode_image_with_crate(path, bytes)?,
    };
    check_size(path, &img, width, height)?;
    Ok(img)
}

/// PyPTV's splitter order (`pyptv.ptv.image_split(img, order=[0, 1, 3, 2])`): camera `k`
/// (0-based) sees quadrant `SPLITTER_ORDER[k]` of top-left (0), top-right (1), bottom-left
/// (2), bottom-right (3).
pub const SPLITTER_ORDER: [usize; 4] = [0, 1, 3, 2];

/// The view of camera `cam` (0-based, 0..4) in an image splitter's image, cut as PyPTV's
/// `image_split(img, order=[0, 1, 3, 2])`: the image is cut at half its height and width
/// (`h // 2`, `w // 2`; an odd size gives the bottom / right views the extra row / column),
/// camera 1..4 see the top-left, top-right, bottom-right and bottom-left quadrants.
pub fn split_view(img: &Image, cam: usize) -> Result<Image> {
    fn cut<T: crate::image_processing::Pixel>(g: &GreyImage<T>, q: usize) -> Result<GreyImage<T>> {
        let (w, h) = (g.width(), g.height());
        let (x0, x1) = if q % 2 == 0 { (0, w / 2) } else { (w / 2, w) };
        let (y0, y1) = if q < 2 { (0, h / 2) } else { (h / 2, h) };
        let mut data = Vec::with_capacity((x1 - x0) * (y1 - y0));
        for y in y0..y1 {
            data.extend_from_slice(&g.row(y)[x0..x1]);
        }
        GreyImage::new(x1 - x0, y1 - y0, data)
    }
    let Some(&q) = SPLITTER_ORDER.get(cam) else {
        return Err(Error::invalid(
            "splitter camera",
            format!("camera {} of an image splitter; it has 4 views", cam + 1),
        ));
    };
    Ok(match img {
        Image::U8(g) => Image::U8(cut(g, q)?),
        Image::U16(g) => Image::U16(cut(g, q)?),
    })
}

/// Reads an image splitter's image, which must be `2 width × 2 height` pixels (four views of
/// ptv.par's `imx × imy`), and returns the view of camera `cam` ([`split_view`]).
pub fn read_split_view(path: &Path, cam: usize, width: usize, height: usize) -> Result<Image> {
    let is_raw = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("raw"));
    let img = if is_raw {
        Image::U8(read_raw_u8(path, 2 * width, 2 * height)?)
    } else {
        read_image(path)?
    };
    if img.width() != 2 * width || img.height() != 2 * height {
        return Err(image_error(
            path,
            format!(
                "image is {} x {} px, but an image splitter's image holds 4 views of \
                 ptv.par's imx x imy = {width} x {height} px: {} x {} px expected",
                img.width(),
                img.height(),
                2 * width,
                2 * height
            ),
        ));
    }
    split_view(&img, cam)
}

/// Error unless `img` is `width × height` pixels (ptv.par's `imx × imy`).
pub fn check_size(path: &Path, img: &Image, width: usize, height: usize) -> Result<()> {
    if img.width() != width || img.height() != height {
        return Err(image_error(
            path,
            format!(
                "image is {} x {} px, but the experiment (ptv.par imx x imy) expects {} x {} px{}",
                img.width(),
                img.height(),
                width,
                height,
                if (img.width(), img.height()) == (2 * width, 2 * height) {
                    " (four views of an image splitter? then say so: --splitter, or the \
                     YAML's ptv.splitter)"
                } else {
                    ""
                }
            ),
        ));
    }
    Ok(())
}

/// Decodes a headerless raw 8-bit image (row-major, no padding) of `width × height` pixels.
pub fn decode_raw_u8(
    path: &Path,
    bytes: &[u8],
    width: usize,
    height: usize,
) -> Result<GreyImage<u8>> {
    let expected = width.saturating_mul(height);
    if width == 0 || height == 0 {
        return Err(image_error(path, "raw image size must be positive"));
    }
    if bytes.len() != expected {
        return Err(image_error(
            path,
            format!(
                "raw 8-bit image of {width} x {height} px needs {expected} bytes, the file has {}",
                bytes.len()
            ),
        ));
    }
    GreyImage::new(width, height, bytes.to_vec()).map_err(|e| image_error(path, e.to_string()))
}

/// Reads a headerless raw 8-bit image of `width × height` pixels (e.g. the PIV-STD `.raw`
/// test images).
pub fn read_raw_u8(path: &Path, width: usize, height: usize) -> Result<GreyImage<u8>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_raw_u8(path, &bytes, width, height)
}

/// Parses liboptv's 3×3 filter file (`filter_hp = 2`): 9 numbers, row-major, any
/// whitespace.
pub fn parse_filter_par(path: &Path, text: &str) -> Result<Filter3> {
    let mut t = Tokens::new(path, text);
    let mut k = [[0.0; 3]; 3];
    for (r, row) in k.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = t.next_f64(&format!(
                "filter coefficient row {} column {}",
                r + 1,
                c + 1
            ))?;
        }
    }
    Ok(k)
}

/// Reads liboptv's 3×3 filter file.
pub fn read_filter_par(path: &Path) -> Result<Filter3> {
    parse_filter_par(path, &read_text(path)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{ImageBuffer, ImageFormat, Luma, Rgb};

    fn encode(img: DynamicImage, fmt: ImageFormat) -> Vec<u8> {
        let mut out = Cursor::new(Vec::new());
        img.write_to(&mut out, fmt).unwrap();
        out.into_inner()
    }

    fn ramp8() -> ImageBuffer<Luma<u8>, Vec<u8>> {
        ImageBuffer::from_fn(7, 5, |x, y| Luma([(x * 30 + y) as u8]))
    }

    /// The fuzz corpus's hand-made files claiming 100000 x 100000 px (10 GB) in a few
    /// hundred bytes, and the inputs the fuzz test found allocating up to 256 MiB in the
    /// `tiff` crate for an IFD entry counting more values than the file holds: errors that
    /// say why. (Their allocation is bounded by the fuzz test, which runs them first.)
    #[test]
    fn headers_claiming_more_than_the_file_holds_are_refused() {
        let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_corpus");
        for (name, says) in [
            (
                "tiff/crafted__100000x100000_raw.tif",
                "image too large for a file of 222 bytes",
            ),
            (
                "tiff/crafted__100000x100000_lzw.tif",
                "image too large for a file of 126 bytes",
            ),
            (
                "png/crafted__100000x100000.png",
                "image too large for a file of 74 bytes",
            ),
            (
                "tiff/crash__entry_count_beyond_file_a.tif",
                "corrupt TIFF: tag",
            ),
            (
                "tiff/crash__entry_count_beyond_file_b.tif",
                "corrupt TIFF: tag",
            ),
        ] {
            let path = corpus.join(name);
            let bytes = std::fs::read(&path).unwrap();
            assert!(super::super::tiff_fast::decode(&bytes).is_none(), "{name}");
            let e = decode_image(&path, &bytes).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains(name), "{name}: {e}");
        }
    }

    #[test]
    fn png_bmp_tiff_round_trip() {
        let p = Path::new("mem");
        for fmt in [ImageFormat::Png, ImageFormat::Tiff, ImageFormat::Bmp] {
            let bytes = encode(DynamicImage::ImageLuma8(ramp8()), fmt);
            let img = decode_image(p, &bytes).unwrap();
            let Image::U8(g) = img else {
                panic!("{fmt:?}: not 8-bit")
            };
            assert_eq!(g.data(), ramp8().as_raw().as_slice(), "{fmt:?}");
        }
    }

    #[test]
    fn sixteen_bit_native_and_pyptv() {
        let b: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_fn(4, 3, |x, y| Luma([(x * 1000 + y * 7) as u16 + 300]));
        let bytes = encode(DynamicImage::ImageLuma16(b.clone()), ImageFormat::Png);
        let img = decode_image(Path::new("mem"), &bytes).unwrap();
        let Image::U16(g) = img.clone() else {
            panic!("not 16-bit")
        };
        assert_eq!(g.data(), b.as_raw().as_slice());
        let u8img = img.into_u8_pyptv();
        let want: Vec<u8> = b.as_raw().iter().map(|v| (v >> 8) as u8).collect();
        assert_eq!(u8img.data(), want.as_slice());
    }

    /// skimage's rgb2gray weights (0.2125, 0.7154, 0.0721) and img_as_ubyte rounding:
    /// pure red 255 → rint(54.1875) = 54, green → rint(182.427) = 182, blue → rint(18.3855)
    /// = 18, white → 255.
    #[test]
    fn colour_to_grey_as_pyptv() {
        let b: ImageBuffer<Rgb<u8>, Vec<u8>> = ImageBuffer::from_fn(4, 1, |x, _| match x {
            0 => Rgb([255, 0, 0]),
            1 => Rgb([0, 255, 0]),
            2 => Rgb([0, 0, 255]),
            _ => Rgb([255, 255, 255]),
        });
        let bytes = encode(DynamicImage::ImageRgb8(b), ImageFormat::Png);
        let g = decode_image(Path::new("mem"), &bytes)
            .unwrap()
            .into_u8_pyptv();
        assert_eq!(g.data(), &[54, 182, 18, 255]);
    }

    #[test]
    fn errors_are_clear() {
        let p = Path::new("frame.tif");
        let e = decode_image(p, b"").unwrap_err().to_string();
        assert!(e.contains("frame.tif") && e.contains("empty"), "{e}");
        let e = decode_image(p, b"hello world, not an image")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not an image file"), "{e}");
        let bytes = encode(DynamicImage::ImageLuma8(ramp8()), ImageFormat::Tiff);
        let e = decode_image(p, &bytes[..bytes.len() / 2])
            .unwrap_err()
            .to_string();
        assert!(e.contains("frame.tif"), "{e}");
        let bytes = encode(DynamicImage::ImageLuma8(ramp8()), ImageFormat::Png);
        let e = decode_image(p, &bytes[..bytes.len() - 20])
            .unwrap_err()
            .to_string();
        assert!(e.contains("corrupt or truncated"), "{e}");
        let img = decode_image(p, &bytes).unwrap();
        let e = check_size(p, &img, 8, 5).unwrap_err().to_string();
        assert!(e.contains("7 x 5") && e.contains("8 x 5"), "{e}");
        let e = decode_raw_u8(p, &[0u8; 10], 4, 3).unwrap_err().to_string();
        assert!(e.contains("12 bytes") && e.contains("has 10"), "{e}");
        assert_eq!(
            decode_raw_u8(p, &[7u8; 12], 4, 3).unwrap().data(),
            &[7u8; 12]
        );
    }

    #[test]
    fn filter_par() {
        let k = parse_filter_par(Path::new("f.par"), "0 .2 0\n.2 .2 .2\n0 .2 0\n").unwrap();
        assert_eq!(k[1], [0.2, 0.2, 0.2]);
        let e = parse_filter_par(Path::new("f.par"), "1 2 3\n4 5\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("f.par:3") || e.contains("f.par:2"), "{e}");
    }
}
