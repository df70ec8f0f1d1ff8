//! A fast path for the TIFF files PTV cameras write: single-channel 8- or 16-bit grey
//! (BlackIsZero), stored in strips, uncompressed or LZW (with or without horizontal
//! predictor). Everything else (tiles, colour, deflate, old-style LZW, odd tags) returns
//! `None` and is decoded by the `image` crate, which also produces the error messages for
//! damaged files.
//!
//! Why: LZW decoding is most of the cost of reading a frame. This decoder keeps every
//! dictionary string as an (offset, length) reference into the already decoded output (a
//! new entry is always the previous string plus one byte, i.e. a contiguous run of the
//! output), so each code costs one table write and one short copy. The result is checked
//! against the `image` crate on every test image (`formats::image` tests).

use crate::image_processing::GreyImage;

/// A decoded grey TIFF.
#[derive(Debug)]
pub enum FastTiff {
    /// 8-bit grey.
    U8(GreyImage<u8>),
    /// 16-bit grey (native-endian values).
    U16(GreyImage<u16>),
}

struct Ifd<'a> {
    b: &'a [u8],
    le: bool,
}

impl Ifd<'_> {
    fn u16_at(&self, o: usize) -> Option<u16> {
        let s = self.b.get(o..o + 2)?;
        Some(if self.le {
            u16::from_le_bytes([s[0], s[1]])
        } else {
            u16::from_be_bytes([s[0], s[1]])
        })
    }
    fn u32_at(&self, o: usize) -> Option<u32> {
        let s = self.b.get(o..o + 4)?;
        let a = [s[0], s[1], s[2], s[3]];
        Some(if self.le {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        })
    }
    /// Values of an IFD entry of type SHORT or LONG.
    fn values(&self, entry: usize) -> Option<Vec<u32>> {
        let typ = self.u16_at(entry + 2)?;
        let count = self.u32_at(entry + 4)? as usize;
        let size = match typ {
            3 => 2,
            4 => 4,
            _ => return None,
        };
        let total = count.checked_mul(size)?;
        let base = if total <= 4 {
            entry + 8
        } else {
            self.u32_at(entry + 8)? as usize
        };
        if base.checked_add(total)? > self.b.len() {
            return None;
        }
        (0..count)
            .map(|i| {
                if size == 2 {
                    self.u16_at(base + 2 * i).map(u32::from)
                } else {
                    self.u32_at(base + 4 * i)
                }
            })
            .collect()
    }
}

/// Decodes `bytes` if it is a TIFF this fast path handles; `None` otherwise (also for
/// damaged files: the caller then decodes with the `image` crate and reports its error).
pub fn decode(bytes: &[u8]) -> Option<FastTiff> {
    decode_with(bytes, Vec::new())
}

/// [`decode`] into a recycled pixel buffer (its capacity is reused; contents ignored).
pub fn decode_with(bytes: &[u8], buf: Vec<u8>) -> Option<FastTiff> {
    let le = match bytes.get(..4)? {
        [b'I', b'I', 42, 0] => true,
        [b'M', b'M', 0, 42] => false,
        _ => return None,
    };
    let f = Ifd { b: bytes, le };
    let ifd = f.u32_at(4)? as usize;
    let n = f.u16_at(ifd)? as usize;
    let (mut width, mut height, mut bps, mut compression, mut photometric) = (0, 0, 1, 1, 9);
    let (mut offsets, mut counts) = (None, None);
    let (mut spp, mut rows_per_strip, mut predictor) = (1, u32::MAX, 1);
    for i in 0..n {
        let e = ifd + 2 + 12 * i;
        let tag = f.u16_at(e)?;
        let first = || f.values(e).and_then(|v| v.first().copied());
        match tag {
            256 => width = first()?,
            257 => height = first()?,
            258 => {
                let v = f.values(e)?;
                bps = *v.first()?;
                if v.iter().any(|&x| x != bps) {
                    return None;
                }
            }
            259 => compression = first()?,
            262 => photometric = first()?,
            273 => offsets = Some(f.values(e)?),
            277 => spp = first()?,
            278 => rows_per_strip = first()?,
            279 => counts = Some(f.values(e)?),
            317 => predictor = first()?,
            // FillOrder, PlanarConfiguration, SampleFormat: only the defaults.
            266 | 284 | 339 if first()? != 1 => return None,
            // Tiles, colour maps, extra samples, JPEG tables ...: not for this path.
            320 | 322 | 323 | 324 | 325 | 338 | 347 => return None,
            _ => {}
        }
    }
    let (offsets, counts) = (offsets?, counts?);
    if spp != 1 || photometric != 1 || !(bps == 8 || bps == 16) || width == 0 || height == 0 {
        return None;
    }
    if !(compression == 1 || compression == 5) || !(predictor == 1 || predictor == 2) {
        return None;
    }
    let (w, h) = (width as usize, height as usize);
    let bpp = bps as usize / 8;
    let row_bytes = w.checked_mul(bpp)?;
    let rps = (rows_per_strip as usize).clamp(1, h);
    let nstrips = h.div_ceil(rps);
    if offsets.len() < nstrips || counts.len() < nstrips {
        return None;
    }
    let total = row_bytes.checked_mul(h)?;
    // SLACK spare bytes after the image let the LZW decoder copy in 16-byte blocks.
    let mut out = buf;
    out.clear();
    out.resize(total + SLACK, 0);
    let mut lzw = Lzw::new();
    for s in 0..nstrips {
        let (off, cnt) = (offsets[s] as usize, counts[s] as usize);
        let src = bytes.get(off..off.checked_add(cnt)?)?;
        let start = s * rps * row_bytes;
        let end = ((s + 1) * rps * row_bytes).min(total);
        if compression == 1 {
            out[start..end].copy_from_slice(src.get(..end - start)?);
        } else {
            // Old-style (pre-TIFF 6) LZW is LSB-first: leave it to the image crate.
            if src.len() >= 2 && src[0] == 0 && src[1] & 1 == 1 {
                return None;
            }
            lzw.decode_strip(src, &mut out[start..], end - start)?;
        }
    }
    out.truncate(total);
    if bpp == 1 {
        if predictor == 2 {
            for row in out.chunks_exact_mut(row_bytes) {
                for x in 1..w {
                    row[x] = row[x].wrapping_add(row[x - 1]);
                }
            }
        }
        return GreyImage::new(w, h, out).ok().map(FastTiff::U8);
    }
    let mut v: Vec<u16> = out
        .chunks_exact(2)
        .map(|p| {
            if le {
                u16::from_le_bytes([p[0], p[1]])
            } else {
                u16::from_be_bytes([p[0], p[1]])
            }
        })
        .collect();
    if predictor == 2 {
        for row in v.chunks_exact_mut(w) {
            for x in 1..w {
                row[x] = row[x].wrapping_add(row[x - 1]);
            }
        }
    }
    GreyImage::new(w, h, v).ok().map(FastTiff::U16)
}

const CLEAR: u32 = 256;
const MAX_CODES: usize = 4096;
/// Spare bytes after the decoded data (block copies may write past a string's end).
const SLACK: usize = 16;

/// Copies `len` bytes from `dst[src..]` to `dst[pos..]` where `src + len <= pos`, in
/// 16-byte blocks: bytes past `src + len` that a block reads are never the ones the string
/// needs, and bytes a block writes past `pos + len` are overwritten later (or are slack).
#[inline(always)]
fn copy_string(dst: &mut [u8], src: usize, pos: usize, len: usize) {
    let mut k = 0;
    while k < len {
        let block: [u8; 16] = dst[src + k..src + k + 16].try_into().unwrap();
        dst[pos + k..pos + k + 16].copy_from_slice(&block);
        k += 16;
    }
}

/// TIFF LZW (MSB-first, 9-12 bit codes, "early change" width switch at 511/1023/2047).
struct Lzw {
    /// For codes >= 258: start of the string in the strip's output, and its length.
    table: Vec<(u32, u32)>,
}

impl Lzw {
    fn new() -> Self {
        Lzw {
            table: vec![(0, 0); MAX_CODES],
        }
    }

    /// Decodes one strip into exactly `out_len` bytes at the start of `dst`, which must
    /// extend at least [`SLACK`] bytes further; `None` for damaged data.
    fn decode_strip(&mut self, src: &[u8], dst: &mut [u8], out_len: usize) -> Option<()> {
        if dst.len() < out_len + SLACK {
            return None;
        }
        let table = &mut self.table[..MAX_CODES];
        let mut bitbuf: u64 = 0;
        let mut nbits: u32 = 0;
        let mut inpos = 0usize;
        let mut width: u32 = 9;
        let mut next: usize = 258;
        let mut pos = 0usize;
        // The previous code's string in the output (plen == 0: none, after a clear).
        let (mut pstart, mut plen) = (0usize, 0usize);
        while pos < out_len {
            if nbits < width {
                if inpos + 8 <= src.len() {
                    while nbits <= 56 {
                        bitbuf |= (src[inpos] as u64) << (56 - nbits);
                        inpos += 1;
                        nbits += 8;
                    }
                } else {
                    while nbits < width {
                        if inpos >= src.len() {
                            // Out of data without an EOI code: the strip is short.
                            return None;
                        }
                        bitbuf |= (src[inpos] as u64) << (56 - nbits);
                        inpos += 1;
                        nbits += 8;
                    }
                }
            }
            let code = (bitbuf >> (64 - width)) as usize;
            bitbuf <<= width;
            nbits -= width;
            let len;
            if code < 256 {
                dst[pos] = code as u8;
                len = 1;
            } else if code >= 258 {
                if plen == 0 {
                    return None;
                }
                if code < next {
                    let (s, l) = table[code];
                    let (s, l) = (s as usize, l as usize);
                    if pos + l > out_len {
                        // More data than the strip holds: keep what fits.
                        dst.copy_within(s..s + (out_len - pos), pos);
                        return Some(());
                    }
                    copy_string(dst, s, pos, l);
                    len = l;
                } else if code == next {
                    // The KwKwK case: previous string + its first byte.
                    if pos + plen + 1 > out_len {
                        dst.copy_within(pstart..pstart + (out_len - pos), pos);
                        return Some(());
                    }
                    copy_string(dst, pstart, pos, plen);
                    dst[pos + plen] = dst[pstart];
                    len = plen + 1;
                } else {
                    return None;
                }
            } else if code == CLEAR as usize {
                width = 9;
                next = 258;
                plen = 0;
                continue;
            } else {
                // EOI before the strip is full.
                return None;
            }
            if plen != 0 && next < MAX_CODES {
                // New entry: previous string + first byte of this one, contiguous in the
                // output.
                table[next] = (pstart as u32, (plen + 1) as u32);
                next += 1;
                if next + 1 == (1 << width) && width < 12 {
                    width += 1;
                }
            }
            pstart = pos;
            plen = len;
            pos += len;
        }
        Some(())
    }
}
