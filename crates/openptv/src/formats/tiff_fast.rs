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

/// Bytes per value of TIFF field type `typ` (TIFF 6 and BigTIFF types); `None`: unknown.
fn type_size(typ: u16) -> Option<u64> {
    Some(match typ {
        1 | 2 | 6 | 7 => 1,
        3 | 8 => 2,
        4 | 9 | 11 | 13 => 4,
        5 | 10 | 12 | 16 | 17 | 18 => 8,
        _ => return None,
    })
}

/// The first entry of a TIFF's first IFD whose values do not fit in the file, as (tag,
/// count, bytes per value); `None` when all fit or `bytes` is not a (Big)TIFF. The `tiff`
/// crate allocates an entry's values (16 bytes each, up to 256 MiB) before reading them,
/// whatever the file's size: check this first.
pub fn entry_beyond_file(bytes: &[u8]) -> Option<(u16, u64, u64)> {
    let (le, big) = match bytes.get(..4)? {
        [b'I', b'I', 42, 0] => (true, false),
        [b'M', b'M', 0, 42] => (false, false),
        [b'I', b'I', 43, 0] => (true, true),
        [b'M', b'M', 0, 43] => (false, true),
        _ => return None,
    };
    let f = Ifd { b: bytes, le };
    let u64_at = |o: usize| -> Option<u64> {
        let (a, b) = (u64::from(f.u32_at(o)?), u64::from(f.u32_at(o + 4)?));
        Some(if le { a | (b << 32) } else { (a << 32) | b })
    };
    let len = bytes.len() as u64;
    let (ifd, n, entry_size, inline) = if big {
        let ifd = usize::try_from(u64_at(8)?).ok()?;
        (ifd + 8, usize::try_from(u64_at(ifd)?).ok()?, 20, 8)
    } else {
        let ifd = f.u32_at(4)? as usize;
        (ifd + 2, usize::from(f.u16_at(ifd)?), 12, 4)
    };
    for i in 0..n {
        let e = ifd.checked_add(i.checked_mul(entry_size)?)?;
        let (Some(tag), Some(typ)) = (f.u16_at(e), f.u16_at(e + 2)) else {
            return None; // a truncated IFD: the decoder reports it
        };
        let Some(size) = type_size(typ) else { continue };
        let (count, offset) = if big {
            (u64_at(e + 4)?, u64_at(e + 12))
        } else {
            (u64::from(f.u32_at(e + 4)?), f.u32_at(e + 8).map(u64::from))
        };
        let total = count.saturating_mul(size);
        if total <= inline {
            continue;
        }
        let end = offset.map_or(u64::MAX, |o| o.saturating_add(total));
        if end > len {
            return Some((tag, count, size));
        }
    }
    None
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
    // Before allocating: the strips must lie in the file and be able to hold the pixels
    // the header claims (uncompressed: byte for byte; LZW: at most `LZW_MAX_EXPANSION`
    // bytes per byte), so a small file claiming a huge image allocates nothing.
    let mut stored = 0usize;
    for s in 0..nstrips {
        let (off, cnt) = (offsets[s] as usize, counts[s] as usize);
        stored += bytes.get(off..off.checked_add(cnt)?)?.len();
    }
    let most = if compression == 1 {
        stored
    } else {
        stored.saturating_mul(LZW_MAX_EXPANSION)
    };
    if total > most {
        return None;
    }
    // Every byte is written below (the strips cover the image), so a recycled buffer is
    // used as it is. Strips are decoded in place, each writing up to SLACK bytes past its end (into the
    // next strip's place, decoded later, or the spare tail), so the buffer has SLACK more.
    // A recycled buffer keeps its (stale) contents: `resize` writes only the bytes it adds
    // (the pipeline's recycled buffers hold `total` bytes: just the slack is written).
    let mut out = buf;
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
            lzw.decode_into(src, &mut out[start..], end - start)?;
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

const CLEAR: usize = 256;
const EOI: usize = 257;
const MAX_CODES: usize = 4096;
/// Spare bytes after a strip's decoded data: a string (at most `MAX_CODES` bytes) may run
/// past the strip's end before the excess is dropped, and block copies write up to 16
/// bytes past a string's end.
const SLACK: usize = MAX_CODES + 16;
/// The most bytes LZW decodes per byte of input: a code has at least 9 bits and stands
/// for at most `MAX_CODES` bytes.
pub const LZW_MAX_EXPANSION: usize = MAX_CODES * 8 / 9 + 1;

/// Copies `len` bytes from `buf[src..]` to `buf[pos..]` where `src + len <= pos`, in
/// 16-byte blocks: bytes past `src + len` that a block reads are never the ones the string
/// needs, and bytes a block writes past `pos + len` are overwritten later (or are slack).
#[inline(always)]
fn copy_string(buf: &mut [u8], src: usize, pos: usize, len: usize) {
    let mut k = 0;
    loop {
        let block: [u8; 16] = buf[src + k..src + k + 16].try_into().unwrap();
        buf[pos + k..pos + k + 16].copy_from_slice(&block);
        k += 16;
        if k >= len {
            break;
        }
    }
}

/// Bytes of a string kept in its table head.
const HEAD_BYTES: usize = 7;
const HEAD_MASK: u64 = (1 << (8 * HEAD_BYTES)) - 1;
/// Table size: a power of two above `MAX_CODES` (codes and `next <= MAX_CODES` index it
/// masked, without bounds checks).
const TAB: usize = 2 * MAX_CODES;

/// A table head: the first [`HEAD_BYTES`] bytes of a string, little-endian (zero beyond
/// the string), and `min(len, 255)` in the top byte. Never 0 (a string has a byte).
#[inline(always)]
fn head(bytes: u64, len: usize) -> u64 {
    bytes | (len.min(255) as u64) << 56
}

/// The head bytes of a string of `len` bytes whose head bytes are `bytes`, extended by
/// the byte `b`.
#[inline(always)]
fn extend(bytes: u64, len: usize, b: u64) -> u64 {
    if len < HEAD_BYTES {
        bytes | b << (8 * len)
    } else {
        bytes
    }
}

/// The `width`-bit code at bit `bitpos` of `src` (MSB first); `None` when `src` ends
/// first. Reads byte by byte (used only near a strip's end and for rare codes).
#[inline(always)]
fn code_checked(src: &[u8], bitpos: usize, width: u32) -> Option<usize> {
    if bitpos + width as usize > src.len() * 8 {
        return None;
    }
    let byte = bitpos >> 3;
    let mut word = 0u64;
    for k in 0..8 {
        word = (word << 8) | src.get(byte + k).copied().unwrap_or(0) as u64;
    }
    Some(((word << (bitpos & 7)) >> (64 - width)) as usize)
}

/// The decoder's state between two codes.
#[derive(Debug, Clone, Copy)]
struct State {
    /// Next bit of the strip's data to read.
    bitpos: usize,
    /// Current code width (9..=12).
    width: u32,
    /// Next table entry.
    next: usize,
    /// `next` at which the code width grows ("early change": 511, 1023, 2047).
    bump: usize,
    /// Output position.
    pos: usize,
    /// Start of the previous code's string in the output.
    pstart: usize,
    /// Head of the previous code's string; 0 right after a clear code (no previous string).
    ph: u64,
    /// Length of the previous code's string.
    plen: usize,
}

/// TIFF LZW (MSB-first, 9-12 bit codes, "early change" width switch at 511/1023/2047).
///
/// A strip is decoded straight into its place in the image; every dictionary string is
/// an (offset, length) reference into the output (a new entry is always the previous
/// string plus one byte, i.e. a contiguous run of the output) with a copy of its first
/// bytes and length in one word (its head). The common code (a defined string of at most
/// [`HEAD_BYTES`] bytes after a string of fewer than [`HEAD_BYTES`]: 99.9 % of
/// test_cavity's codes) runs in a short loop that keeps the whole state in registers:
/// the code read at a bit position (no refill chain), one head read, one 8-byte store of
/// it into the output, one head write for the new entry; everything else (clear codes,
/// long strings, the KwKwK case, the end of the strip's data, errors) goes through
/// [`Lzw::slow_code`], which decodes one code the general way.
struct Lzw {
    /// Codes < 256: the literal bytes; 256, 257: unused; from 258: strings in the output.
    heads: Box<[u64; TAB]>,
    /// Start of each code's string in the output, and its length (codes from 258 whose
    /// string is longer than [`HEAD_BYTES`]).
    ranges: Box<[(u32, u32); TAB]>,
    /// Scratch output for [`Lzw::decode_strip`].
    #[cfg(test)]
    buf: Vec<u8>,
}

impl Lzw {
    fn new() -> Self {
        let mut heads: Box<[u64; TAB]> = vec![0u64; TAB]
            .into_boxed_slice()
            .try_into()
            .expect("TAB entries");
        for (c, h) in heads.iter_mut().enumerate().take(256) {
            *h = head(c as u64, 1);
        }
        Lzw {
            heads,
            ranges: vec![(0u32, 0u32); TAB]
                .into_boxed_slice()
                .try_into()
                .expect("TAB entries"),
            #[cfg(test)]
            buf: Vec::new(),
        }
    }

    /// Decodes one strip into all of `dst` (data beyond it is ignored); `None` for damaged
    /// data (a code not yet defined, a string code right after a clear code, an EOI code
    /// or the end of the input before `dst` is full).
    #[cfg(test)]
    fn decode_strip(&mut self, src: &[u8], dst: &mut [u8]) -> Option<()> {
        let end = dst.len();
        let mut buf = std::mem::take(&mut self.buf);
        if buf.len() < end + SLACK {
            buf.resize(end + SLACK, 0);
        }
        let r = self.decode_into(src, &mut buf, end);
        if r.is_some() {
            dst.copy_from_slice(&buf[..end]);
        }
        self.buf = buf;
        r
    }

    /// Decodes one strip into `buf[..end]` (data beyond it is ignored), overwriting up
    /// to [`SLACK`] bytes after it; `buf.len() >= end + SLACK`. `None` as
    /// [`Lzw::decode_strip`].
    fn decode_into(&mut self, src: &[u8], buf: &mut [u8], end: usize) -> Option<()> {
        if buf.len() < end + SLACK {
            return None;
        }
        let mut s = State {
            bitpos: 0,
            width: 9,
            next: 258,
            bump: 511,
            pos: 0,
            pstart: 0,
            ph: 0,
            plen: 0,
        };
        // The fast loop reads 8 bytes at `bitpos / 8`: up to `src.len() - 8`.
        let fast_lim = src.len().checked_sub(8);
        let heads = &mut *self.heads;
        while s.pos < end {
            if let (Some(lim), true) = (fast_lim, s.ph != 0) {
                let State {
                    mut bitpos,
                    mut width,
                    mut next,
                    mut bump,
                    mut pos,
                    mut pstart,
                    mut ph,
                    mut plen,
                } = s;
                loop {
                    let byte = bitpos >> 3;
                    if byte > lim || pos >= end {
                        break;
                    }
                    let word = u64::from_be_bytes(src[byte..byte + 8].try_into().unwrap());
                    let code = ((word << (bitpos & 7)) >> (64 - width)) as usize;
                    let h = heads[code & (TAB - 1)];
                    let l = (h >> 56) as usize;
                    // Codes >= next (KwKwK, errors), CLEAR and EOI (length 0), long
                    // strings, and entries that become long: the general way.
                    if code >= next || l.wrapping_sub(1) >= HEAD_BYTES || plen >= HEAD_BYTES {
                        break;
                    }
                    bitpos += width as usize;
                    buf[pos..pos + 8].copy_from_slice(&h.to_le_bytes());
                    // New entry: the previous string (fewer than HEAD_BYTES bytes, zero
                    // beyond) plus this string's first byte; its length one more.
                    heads[next & (TAB - 1)] = (ph + (1 << 56)) | ((h & 0xff) << (plen * 8));
                    next += (next < MAX_CODES) as usize;
                    if next == bump {
                        width += 1;
                        bump = if width < 12 {
                            (1 << width) - 1
                        } else {
                            usize::MAX
                        };
                    }
                    ph = h;
                    plen = l;
                    pstart = pos;
                    pos += l;
                }
                s = State {
                    bitpos,
                    width,
                    next,
                    bump,
                    pos,
                    pstart,
                    ph,
                    plen,
                };
                if s.pos >= end {
                    break;
                }
            }
            s = Self::slow_code(heads, &mut self.ranges, src, buf, s)?;
        }
        Some(())
    }

    /// One code, the general way (any code, any position in the strip's data).
    #[inline(never)]
    fn slow_code(
        heads: &mut [u64; TAB],
        ranges: &mut [(u32, u32); TAB],
        src: &[u8],
        buf: &mut [u8],
        mut s: State,
    ) -> Option<State> {
        let pos = s.pos;
        if s.ph == 0 {
            // After a clear code (or at the start): 9-bit codes, no previous string.
            let code = code_checked(src, s.bitpos, 9)?;
            s.bitpos += 9;
            if code == CLEAR {
                return Some(s);
            }
            if code >= 256 {
                return None;
            }
            s.width = 9;
            s.next = 258;
            s.bump = 511;
            buf[pos] = code as u8;
            s.pstart = pos;
            s.ph = head(code as u64, 1);
            s.plen = 1;
            s.pos = pos + 1;
            return Some(s);
        }
        let code = code_checked(src, s.bitpos, s.width)?;
        s.bitpos += s.width as usize;
        let (plen, pbytes, next) = (s.plen, s.ph & HEAD_MASK, s.next);
        let (bytes, len);
        if code == CLEAR {
            s.ph = 0;
            return Some(s);
        }
        if code >= next || code == EOI {
            if code != next {
                // EOI before the strip is full, or a code not yet defined.
                return None;
            }
            // The KwKwK case: previous string + its first byte, an overlapping copy
            // from `pos - plen`.
            len = plen + 1;
            for k in 0..len {
                buf[pos + k] = buf[s.pstart + k];
            }
            bytes = extend(pbytes, plen, pbytes & 0xff);
        } else {
            let h = heads[code];
            buf[pos..pos + 8].copy_from_slice(&h.to_le_bytes());
            bytes = h & HEAD_MASK;
            let l = (h >> 56) as usize;
            len = if l <= HEAD_BYTES {
                l
            } else {
                let (st, l) = ranges[code];
                let (st, l) = (st as usize, l as usize);
                copy_string(buf, st + HEAD_BYTES, pos + HEAD_BYTES, l - HEAD_BYTES);
                l
            };
        }
        // New entry: previous string + first byte of this one, contiguous in the output
        // (once the table is full, into the spare slot MAX_CODES).
        heads[next] = head(extend(pbytes, plen, bytes & 0xff), plen + 1);
        ranges[next] = (s.pstart as u32, plen as u32 + 1);
        s.next = next + (next < MAX_CODES) as usize;
        if s.next == s.bump {
            s.width += 1;
            s.bump = if s.width < 12 {
                (1 << s.width) - 1
            } else {
                usize::MAX
            };
        }
        s.ph = head(bytes, len);
        s.plen = len;
        s.pstart = pos;
        s.pos = pos + len;
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The previous decoder of this module (codes written straight into the image, a
    /// branch per kind of code), kept as the reference for the fast one's error handling.
    fn reference_decode_strip(src: &[u8], dst: &mut [u8]) -> Option<()> {
        let out_len = dst.len();
        let mut table = vec![(0usize, 0usize); MAX_CODES];
        let mut out = vec![0u8; out_len];
        let (mut bitbuf, mut nbits, mut inpos) = (0u64, 0u32, 0usize);
        let (mut width, mut next, mut pos) = (9u32, 258usize, 0usize);
        let (mut pstart, mut plen) = (0usize, 0usize);
        while pos < out_len {
            while nbits < width {
                bitbuf |= (*src.get(inpos)? as u64) << (56 - nbits);
                inpos += 1;
                nbits += 8;
            }
            let code = (bitbuf >> (64 - width)) as usize;
            bitbuf <<= width;
            nbits -= width;
            let string: Vec<u8> = if code < 256 {
                vec![code as u8]
            } else if code >= 258 {
                if plen == 0 {
                    return None;
                }
                if code < next {
                    let (s, l) = table[code];
                    out[s..s + l].to_vec()
                } else if code == next {
                    let mut v = out[pstart..pstart + plen].to_vec();
                    v.push(out[pstart]);
                    v
                } else {
                    return None;
                }
            } else if code == CLEAR {
                width = 9;
                next = 258;
                plen = 0;
                continue;
            } else {
                return None;
            };
            let len = string.len();
            let fit = len.min(out_len - pos);
            out[pos..pos + fit].copy_from_slice(&string[..fit]);
            if fit < len {
                break;
            }
            if plen != 0 && next < MAX_CODES {
                table[next] = (pstart, plen + 1);
                next += 1;
                if next + 1 == (1 << width) && width < 12 {
                    width += 1;
                }
            }
            pstart = pos;
            plen = len;
            pos += len;
        }
        dst.copy_from_slice(&out);
        Some(())
    }

    /// A TIFF-LZW encoder (MSB-first, early change, clear code first and, with `clear`,
    /// when the table is full (as libtiff); without, it keeps coding with the full table),
    /// EOI last, for test data.
    fn encode(data: &[u8], clear: bool) -> Vec<u8> {
        struct W {
            out: Vec<u8>,
            acc: u64,
            nacc: u32,
            /// The decoder's state: code width, next table entry, first code after clear.
            width: u32,
            dec_next: usize,
            first: bool,
        }
        impl W {
            fn put(&mut self, code: usize) {
                self.acc = (self.acc << self.width) | code as u64;
                self.nacc += self.width;
                while self.nacc >= 8 {
                    self.out.push((self.acc >> (self.nacc - 8)) as u8);
                    self.nacc -= 8;
                }
                if code == CLEAR {
                    (self.width, self.dec_next, self.first) = (9, 258, true);
                } else if self.first {
                    self.first = false;
                } else if self.dec_next < MAX_CODES {
                    self.dec_next += 1;
                    if self.dec_next + 1 == (1 << self.width) && self.width < 12 {
                        self.width += 1;
                    }
                }
            }
        }
        let mut w = W {
            out: Vec::new(),
            acc: 0,
            nacc: 0,
            width: 9,
            dec_next: 258,
            first: true,
        };
        let mut dict = std::collections::HashMap::<Vec<u8>, usize>::new();
        let mut enc_next = 258;
        w.put(CLEAR);
        let code_of = |cur: &[u8], dict: &std::collections::HashMap<Vec<u8>, usize>| {
            if cur.len() == 1 {
                cur[0] as usize
            } else {
                dict[cur]
            }
        };
        let mut cur: Vec<u8> = Vec::new();
        for &b in data {
            let mut ext = cur.clone();
            ext.push(b);
            if ext.len() == 1 || dict.contains_key(&ext) {
                cur = ext;
                continue;
            }
            w.put(code_of(&cur, &dict));
            if enc_next < MAX_CODES {
                dict.insert(ext, enc_next);
                enc_next += 1;
            }
            if clear && enc_next == MAX_CODES - 2 {
                w.put(CLEAR);
                dict.clear();
                enc_next = 258;
            }
            cur = vec![b];
        }
        if !cur.is_empty() {
            w.put(code_of(&cur, &dict));
        }
        w.put(EOI);
        if w.nacc > 0 {
            w.out.push((w.acc << (8 - w.nacc)) as u8);
        }
        w.out
    }

    /// A small deterministic generator (xorshift64*).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
    }

    /// Data with runs, repeats and noise (long strings, KwKwK codes, table resets).
    fn sample(rng: &mut Rng, len: usize) -> Vec<u8> {
        let mut v = Vec::with_capacity(len);
        while v.len() < len {
            let r = rng.next();
            let run = 1 + (r >> 8) as usize % 300;
            match r % 4 {
                0 => v.extend(std::iter::repeat_n((r >> 20) as u8, run)),
                1 => v.extend((0..run).map(|_| (rng.next() % 4) as u8)),
                2 if v.len() > 10 => {
                    let from = (r >> 30) as usize % v.len();
                    let n = run.min(v.len() - from);
                    v.extend_from_within(from..from + n);
                }
                _ => v.extend((0..run).map(|_| rng.next() as u8)),
            }
        }
        v.truncate(len);
        v
    }

    /// Round trip through the test encoder, and agreement with the reference decoder,
    /// on valid, truncated and corrupted streams and on wrong output sizes.
    #[test]
    fn fast_lzw_equals_reference() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut lzw = Lzw::new();
        for round in 0..400 {
            let len = 1 + rng.next() as usize % 20000;
            let data = sample(&mut rng, len);
            // Every third stream without clear codes: the decoder's table fills up.
            let enc = encode(&data, round % 3 != 0);
            let mut out = vec![0u8; len];
            assert_eq!(lzw.decode_strip(&enc, &mut out), Some(()), "round {round}");
            assert_eq!(out, data, "round {round}");
            assert_eq!(reference_decode_strip(&enc, &mut out), Some(()));
            assert_eq!(out, data, "round {round}");
            // Damaged variants and other sizes: same verdict and bytes as the reference.
            let mut bad = enc.clone();
            match round % 4 {
                0 => bad.truncate(rng.next() as usize % bad.len()),
                1 => {
                    for _ in 0..1 + rng.next() % 8 {
                        let i = rng.next() as usize % bad.len();
                        bad[i] ^= 1 << (rng.next() % 8);
                    }
                }
                2 => {
                    let i = rng.next() as usize % bad.len();
                    bad[i..].iter_mut().for_each(|b| *b = 0xff);
                }
                _ => {}
            }
            for n in [len, len / 2 + 1, len + 1 + rng.next() as usize % 100] {
                let (mut a, mut b) = (vec![0u8; n], vec![0u8; n]);
                let ra = lzw.decode_strip(&bad, &mut a);
                let rb = reference_decode_strip(&bad, &mut b);
                assert_eq!(ra, rb, "round {round}, size {n}");
                if ra.is_some() {
                    assert_eq!(a, b, "round {round}, size {n}");
                }
            }
        }
    }
}
