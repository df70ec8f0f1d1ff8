//! A mutation fuzzer on stable Rust for the readers of experiment files (shared by
//! `crates/openptv/tests/fuzz_readers.rs` and `crates/openptv-gui/tests/fuzz_query.rs`).
//!
//! Why not cargo-fuzz / libFuzzer: it needs a nightly toolchain (sanitizer coverage), which
//! these machines cannot install. Why not proptest: its strategies generate values from
//! scratch, while the bugs of a file reader sit next to the real files (a count one too
//! large, a header claiming a huge image, a token cut in half); and 1,000,000 inputs per
//! reader need a loop that costs microseconds per input. So this is a structure-aware,
//! coverage-free mutation loop over a seed corpus of real files:
//!
//! - each input is one seed (every seed is also run unchanged, first) with 1 to 16 stacked
//!   mutations drawn by a seeded RNG (splitmix64: a failure is replayed from its seed);
//! - text files: token-level edits (a number replaced by an extreme one: `nan`, `1e308`,
//!   `2147483648`, `-1`, ...; tokens and lines deleted, duplicated up to 100 times, swapped,
//!   spliced from another seed; non-ASCII digits and whitespace; a cut anywhere) and byte
//!   edits;
//! - TIFF: the IFD entries are found and their type, count, value or offset set to extreme
//!   values (0, 1, 0xffff, 0xffffffff, the file size, 100000 ...), strips' offsets/counts
//!   too; PNG: chunk data and IHDR fields edited with the CRC fixed afterwards (so the
//!   decoder gets past the CRC check); both also get byte edits, cuts and splices.
//!
//! Checks per input: no panic (`catch_unwind`), no input over 1 s (and a watchdog aborts the
//! process, after saving the input, on one still running after 10 s: a hang), and the peak
//! of live heap bytes allocated during the call within a bound proportional to the input's
//! length: a counting global allocator (this test binary only) tracks each thread's live
//! bytes, and an allocation beyond the bound is refused, after saving the input (a refused
//! allocation aborts the process: nothing is actually allocated).
//!
//! A failing input is written to `target/tmp/fuzz-crashes/` (path printed); once fixed it
//! goes into the reader's corpus folder, which makes it a regression test (seeds run first).

#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------
// Counting allocator

/// Heap bytes live on this thread (allocated minus freed), its peak since the last reset,
/// and the limit on it (`usize::MAX`: none) above `BASE`.
struct Counters {
    live: Cell<isize>,
    peak: Cell<isize>,
    base: Cell<isize>,
    limit: Cell<usize>,
    /// Accounting off (while the allocator itself writes a crash file).
    off: Cell<bool>,
    /// The current input, for the crash file: (pointer, length, crash path).
    input: Cell<(*const u8, usize)>,
}

thread_local! {
    static COUNTERS: Counters = const {
        Counters {
            live: Cell::new(0),
            peak: Cell::new(0),
            base: Cell::new(0),
            limit: Cell::new(usize::MAX),
            off: Cell::new(false),
            input: Cell::new((std::ptr::null(), 0)),
        }
    };
    static CRASH_PATH: std::cell::RefCell<Option<PathBuf>> = const { std::cell::RefCell::new(None) };
}

/// [`System`] with per-thread counts of live bytes (see [`Counters`]).
pub struct Counting;

impl Counting {
    /// Counts `size` more bytes on this thread; false when that passes the limit (the
    /// input is then saved and the allocation must fail).
    #[allow(unsafe_code)]
    fn grow(size: usize) -> bool {
        COUNTERS
            .try_with(|c| {
                if c.off.get() {
                    return true;
                }
                let live = c.live.get().saturating_add(size as isize);
                let above = live.saturating_sub(c.base.get());
                if above > 0 && above as usize > c.limit.get() {
                    c.off.set(true);
                    let (ptr, len) = c.input.get();
                    let path = CRASH_PATH.with(|p| p.borrow().clone());
                    if let (false, Some(path)) = (ptr.is_null(), path) {
                        // SAFETY: `ptr`/`len` were set by `Fuzzer::run_one` from a live
                        // slice that outlives the call in which this allocation happens
                        // (it is reset to null after the call).
                        let bytes = unsafe { std::slice::from_raw_parts(ptr, len) };
                        let _ = std::fs::write(&path, bytes);
                        // Straight to stderr: the test harness's capture is lost on abort.
                        let _ = writeln!(
                            std::io::stderr(),
                            "fuzz: allocation of {size} bytes would bring the input's heap \
                             use to {above} bytes, over its bound of {} bytes; input saved \
                             to {}",
                            c.limit.get(),
                            path.display()
                        );
                        let bt = std::backtrace::Backtrace::force_capture();
                        let _ = writeln!(std::io::stderr(), "{bt}");
                    }
                    c.off.set(false);
                    return false;
                }
                c.live.set(live);
                if live > c.peak.get() {
                    c.peak.set(live);
                }
                true
            })
            .unwrap_or(true)
    }

    fn shrink(size: usize) {
        let _ = COUNTERS.try_with(|c| {
            if !c.off.get() {
                c.live.set(c.live.get().saturating_sub(size as isize));
            }
        });
    }
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged (so
// `System`'s guarantees hold); the bookkeeping touches only this thread's `Cell`s (const
// thread-locals, which do not allocate) and, on a refusal, returns null, which
// `GlobalAlloc` allows for a failed allocation.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !Self::grow(layout.size()) {
            return std::ptr::null_mut();
        }
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if !Self::grow(layout.size()) {
            return std::ptr::null_mut();
        }
        System.alloc_zeroed(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        Self::shrink(layout.size());
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old = layout.size();
        if new_size > old {
            if !Self::grow(new_size - old) {
                return std::ptr::null_mut();
            }
        } else {
            Self::shrink(old - new_size);
        }
        System.realloc(ptr, layout, new_size)
    }
}

// ---------------------------------------------------------------------------------------
// RNG and mutations

/// splitmix64.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    pub fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// What a reader reads: decides the structure-aware mutations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Whitespace-separated text (`.par`, `.ori`, tables, YAML, URLs).
    Text,
    Tiff,
    Png,
    /// An URL with a query (`/api/image?cam=0&frame=1`): tokens between `&=?/;,`.
    Query,
    /// Bytes without structure (headerless raw images).
    Bytes,
}

/// Tokens put in place of a token of a text file.
const TEXT_DICT: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "2",
    "3",
    "4",
    "5",
    "8",
    "255",
    "256",
    "65535",
    "65536",
    "100000",
    "2147483647",
    "2147483648",
    "-2147483648",
    "-2147483649",
    "4294967296",
    "9223372036854775807",
    "9223372036854775808",
    "18446744073709551616",
    "99999999999999999999999999999999999999",
    "1e308",
    "-1e308",
    "1e309",
    "1e-320",
    "4.9e-324",
    "nan",
    "NaN",
    "-nan",
    "inf",
    "-inf",
    "infinity",
    "0.5",
    "-0.5",
    "1.",
    ".5",
    "1e",
    "e5",
    "+",
    "-",
    "0x10",
    "1_000",
    "",
    " ",
    "\t",
    "\n",
    "\r\n",
    "\r",
    "\0",
    "#",
    ":",
    "- ",
    "[",
    "]",
    "{",
    "}",
    "&a",
    "*a",
    "!!str",
    "~",
    "null",
    "true",
    "false",
    "yes",
    "'",
    "\"",
    "\\",
    "%",
    "%00",
    "%zz",
    "&",
    "=",
    "?",
    "é",
    "\u{00a0}",
    "\u{2003}",
    "\u{feff}",
    "١٢٣",
    "１",
    "💥",
    "\u{fffd}",
];

const INTERESTING_U32: &[u32] = &[
    0,
    1,
    2,
    3,
    4,
    7,
    8,
    9,
    12,
    16,
    0x7f,
    0x80,
    0xff,
    0x100,
    0x7fff,
    0x8000,
    0xffff,
    0x1_0000,
    100_000,
    0x00ff_ffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_fffe,
    0xffff_ffff,
];

/// Up to this many bytes per input (duplications stop growing it).
const MAX_LEN: usize = 1 << 18;

fn text_delim(c: u8) -> bool {
    c.is_ascii_whitespace()
}

fn query_delim(c: u8) -> bool {
    matches!(c, b'&' | b'=' | b'?' | b'/' | b';' | b',')
}

fn token_spans(b: &[u8], delim: fn(u8) -> bool) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        while i < b.len() && delim(b[i]) {
            i += 1;
        }
        let s = i;
        while i < b.len() && !delim(b[i]) {
            i += 1;
        }
        if i > s {
            spans.push((s, i));
        }
    }
    spans
}

fn line_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut s = 0;
    for (i, &c) in b.iter().enumerate() {
        if c == b'\n' {
            spans.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < b.len() {
        spans.push((s, b.len()));
    }
    spans
}

fn random_number(rng: &mut Rng) -> String {
    match rng.below(5) {
        0 => (rng.next() as i64).to_string(),
        1 => (rng.next() as i32 % 1000).to_string(),
        2 => f64::from_bits(rng.next()).to_string(),
        3 => format!("{:e}", (rng.next() as i64) as f64),
        _ => format!("{}.{}", rng.below(100_000), rng.below(1_000_000)),
    }
}

/// One text mutation of `b` (`other`: another seed, for splices).
fn mutate_text(rng: &mut Rng, b: &mut Vec<u8>, other: &[u8], query: bool) {
    let delim = if query { query_delim } else { text_delim };
    match rng.below(14) {
        0..=3 => {
            let spans = token_spans(b, delim);
            if spans.is_empty() {
                return mutate_bytes(rng, b, other);
            }
            let (s, e) = *rng.pick(&spans);
            let new = if rng.chance(3) {
                random_number(rng).into_bytes()
            } else {
                rng.pick(TEXT_DICT).as_bytes().to_vec()
            };
            b.splice(s..e, new);
        }
        4 => {
            // delete a token
            let spans = token_spans(b, delim);
            if let Some(&(s, e)) = spans.get(rng.below(spans.len().max(1))) {
                b.drain(s..e);
            }
        }
        5 => {
            // duplicate a token
            let spans = token_spans(b, delim);
            if let Some(&(s, e)) = spans.get(rng.below(spans.len().max(1))) {
                let mut t = b[s..e].to_vec();
                t.push(if query { b'&' } else { b' ' });
                b.splice(s..s, t);
            }
        }
        6 => {
            // swap two tokens
            let spans = token_spans(b, delim);
            if spans.len() >= 2 {
                let (mut x, mut y) = (rng.below(spans.len()), rng.below(spans.len()));
                if x > y {
                    std::mem::swap(&mut x, &mut y);
                }
                if x != y {
                    let (a, c) = (spans[x], spans[y]);
                    let (ta, tc) = (b[a.0..a.1].to_vec(), b[c.0..c.1].to_vec());
                    b.splice(c.0..c.1, ta);
                    b.splice(a.0..a.1, tc);
                }
            }
        }
        7 => {
            // delete a line
            let spans = line_spans(b);
            if let Some(&(s, e)) = spans.get(rng.below(spans.len().max(1))) {
                b.drain(s..e);
            }
        }
        8 => {
            // duplicate a line, up to 100 times
            let spans = line_spans(b);
            if let Some(&(s, e)) = spans.get(rng.below(spans.len().max(1))) {
                let n = if rng.chance(4) { 1 + rng.below(100) } else { 1 };
                let mut line = b[s..e].to_vec();
                if line.last() != Some(&b'\n') {
                    line.push(b'\n');
                }
                let rep = line.repeat(n);
                b.splice(s..s, rep);
            }
        }
        9 => {
            // swap two lines
            let spans = line_spans(b);
            if spans.len() >= 2 {
                let (x, y) = (rng.below(spans.len()), rng.below(spans.len()));
                let (x, y) = (x.min(y), x.max(y));
                if x != y {
                    let (a, c) = (spans[x], spans[y]);
                    let (ta, tc) = (b[a.0..a.1].to_vec(), b[c.0..c.1].to_vec());
                    b.splice(c.0..c.1, ta);
                    b.splice(a.0..a.1, tc);
                }
            }
        }
        10 => {
            // a line of another seed inserted
            let theirs = line_spans(other);
            let ours = line_spans(b);
            if let (Some(&(s, e)), Some(&(at, _))) = (
                theirs.get(rng.below(theirs.len().max(1))),
                ours.get(rng.below(ours.len().max(1))),
            ) {
                let line = other[s..e].to_vec();
                b.splice(at..at, line);
            }
        }
        11 => {
            // cut
            let at = rng.below(b.len() + 1);
            b.truncate(at);
        }
        12 => {
            // insert a dictionary token anywhere (mid-token too)
            let at = rng.below(b.len() + 1);
            let t = rng.pick(TEXT_DICT).as_bytes().to_vec();
            b.splice(at..at, t);
        }
        _ => mutate_bytes(rng, b, other),
    }
}

/// One byte-level mutation.
fn mutate_bytes(rng: &mut Rng, b: &mut Vec<u8>, other: &[u8]) {
    match rng.below(9) {
        0 if !b.is_empty() => {
            let i = rng.below(b.len());
            b[i] ^= 1 << rng.below(8);
        }
        1 if !b.is_empty() => {
            let i = rng.below(b.len());
            b[i] = rng.next() as u8;
        }
        2 if !b.is_empty() => {
            let i = rng.below(b.len());
            b[i] = *rng.pick(&[0u8, 1, 0x7f, 0x80, 0xff, b'0', b'9', b'-', b'.', b'e']);
        }
        3 if b.len() >= 4 => {
            let i = rng.below(b.len() - 3);
            let v = *rng.pick(INTERESTING_U32);
            let bytes = if rng.chance(2) {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            };
            b[i..i + 4].copy_from_slice(&bytes);
        }
        4 => {
            let at = rng.below(b.len() + 1);
            let n = 1 + rng.below(8);
            let ins: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            b.splice(at..at, ins);
        }
        5 if !b.is_empty() => {
            let s = rng.below(b.len());
            let e = (s + 1 + rng.below(64)).min(b.len());
            b.drain(s..e);
        }
        6 if !b.is_empty() => {
            let s = rng.below(b.len());
            let e = (s + 1 + rng.below(256)).min(b.len());
            let chunk = b[s..e].to_vec();
            let at = rng.below(b.len() + 1);
            b.splice(at..at, chunk);
        }
        7 if !other.is_empty() => {
            // splice: our head, their tail
            let at = rng.below(b.len() + 1);
            let from = rng.below(other.len());
            b.truncate(at);
            b.extend_from_slice(&other[from..]);
        }
        _ => {
            let at = rng.below(b.len() + 1);
            b.truncate(at);
        }
    }
}

fn rd16(b: &[u8], o: usize, le: bool) -> Option<u16> {
    let s = b.get(o..o + 2)?;
    Some(if le {
        u16::from_le_bytes([s[0], s[1]])
    } else {
        u16::from_be_bytes([s[0], s[1]])
    })
}

fn rd32(b: &[u8], o: usize, le: bool) -> Option<u32> {
    let s = b.get(o..o + 4)?;
    let a = [s[0], s[1], s[2], s[3]];
    Some(if le {
        u32::from_le_bytes(a)
    } else {
        u32::from_be_bytes(a)
    })
}

fn wr16(b: &mut [u8], o: usize, le: bool, v: u16) {
    if let Some(s) = b.get_mut(o..o + 2) {
        s.copy_from_slice(&if le { v.to_le_bytes() } else { v.to_be_bytes() });
    }
}

fn wr32(b: &mut [u8], o: usize, le: bool, v: u32) {
    if let Some(s) = b.get_mut(o..o + 4) {
        s.copy_from_slice(&if le { v.to_le_bytes() } else { v.to_be_bytes() });
    }
}

/// One TIFF-aware mutation: an IFD entry's type, count or value/offset, or one value of an
/// offsets/counts array, set to an extreme value; else a byte mutation.
fn mutate_tiff(rng: &mut Rng, b: &mut Vec<u8>, other: &[u8]) {
    let le = match b.get(..2) {
        Some(b"II") => true,
        Some(b"MM") => false,
        _ => return mutate_bytes(rng, b, other),
    };
    let Some(ifd) = rd32(b, 4, le).map(|v| v as usize) else {
        return mutate_bytes(rng, b, other);
    };
    let Some(n) = rd16(b, ifd, le).map(usize::from) else {
        return mutate_bytes(rng, b, other);
    };
    if n == 0 || rng.chance(4) {
        return mutate_bytes(rng, b, other);
    }
    let e = ifd + 2 + 12 * rng.below(n);
    let len = b.len() as u32;
    let extreme = |rng: &mut Rng| match rng.below(4) {
        0 => len.wrapping_sub(rng.below(16) as u32),
        1 => len.wrapping_add(rng.below(16) as u32),
        _ => *rng.pick(INTERESTING_U32),
    };
    match rng.below(6) {
        0 => wr16(
            b,
            e,
            le,
            *rng.pick(&[0u16, 1, 2, 3, 4, 5, 7, 11, 12, 13, 16, 17, 0xffff]),
        ),
        1 => {
            let v = extreme(rng);
            wr32(b, e + 4, le, v)
        }
        2 | 3 => {
            // the value (inline SHORT: its first two bytes) or the offset
            let v = extreme(rng);
            if rd16(b, e + 2, le) == Some(3) && rng.chance(2) {
                wr16(b, e + 8, le, v as u16)
            } else {
                wr32(b, e + 8, le, v)
            }
        }
        4 => {
            // one element of an out-of-line array (strip offsets / counts)
            let count = rd32(b, e + 4, le).unwrap_or(0) as usize;
            let typ = rd16(b, e + 2, le).unwrap_or(0);
            let size = if typ == 3 { 2 } else { 4 };
            if count * size > 4 {
                let base = rd32(b, e + 8, le).unwrap_or(0) as usize;
                let at = base + size * rng.below(count.min(1 << 16));
                let v = extreme(rng);
                if size == 2 {
                    wr16(b, at, le, v as u16)
                } else {
                    wr32(b, at, le, v)
                }
            }
        }
        _ => {
            // the tag itself
            wr16(
                b,
                e,
                le,
                *rng.pick(&[
                    254u16, 256, 257, 258, 259, 262, 273, 277, 278, 279, 284, 317, 322, 339,
                ]),
            )
        }
    }
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &x in data {
        c ^= u32::from(x);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xedb8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// One PNG-aware mutation: inside a chunk (IHDR's width/height/depth/colour type often),
/// then that chunk's CRC recomputed; or a chunk deleted or duplicated; else bytes.
fn mutate_png(rng: &mut Rng, b: &mut Vec<u8>, other: &[u8]) {
    let mut chunks = Vec::new();
    let mut o = 8;
    while let Some(len) = rd32(b, o, false) {
        let end = o + 12 + len as usize;
        if end > b.len() {
            break;
        }
        chunks.push((o, len as usize));
        o = end;
    }
    if chunks.is_empty() || !b.starts_with(b"\x89PNG") || rng.chance(4) {
        return mutate_bytes(rng, b, other);
    }
    let (o, len) = *rng.pick(&chunks);
    match rng.below(5) {
        0 | 1 => {
            let is_ihdr = b.get(o + 4..o + 8) == Some(b"IHDR");
            if is_ihdr && rng.chance(2) {
                match rng.below(3) {
                    0 => {
                        let v = *rng.pick(INTERESTING_U32);
                        wr32(b, o + 8, false, v)
                    }
                    1 => {
                        let v = *rng.pick(INTERESTING_U32);
                        wr32(b, o + 12, false, v)
                    }
                    _ => {
                        let at = o + 16 + rng.below(5);
                        if let Some(x) = b.get_mut(at) {
                            *x = *rng.pick(&[0u8, 1, 2, 3, 4, 6, 8, 16, 255]);
                        }
                    }
                }
            } else if len > 0 {
                let mut data = b[o + 8..o + 8 + len].to_vec();
                mutate_bytes(rng, &mut data, &[]);
                data.truncate(len);
                data.resize(len, 0);
                b[o + 8..o + 8 + len].copy_from_slice(&data);
            }
            let crc = crc32(&b[o + 4..o + 8 + len]);
            wr32(b, o + 8 + len, false, crc);
        }
        2 => {
            b.drain(o..o + 12 + len);
        }
        3 => {
            let c = b[o..o + 12 + len].to_vec();
            b.splice(o..o, c);
        }
        _ => {
            // the length field
            let v = *rng.pick(INTERESTING_U32);
            wr32(b, o, false, v)
        }
    }
}

/// A seed with 1 to 16 stacked mutations of `kind`.
pub fn mutate(rng: &mut Rng, kind: Kind, seed: &[u8], other: &[u8], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(seed);
    let n = 1 << rng.below(5);
    for _ in 0..n {
        match kind {
            Kind::Text => mutate_text(rng, out, other, false),
            Kind::Query => mutate_text(rng, out, other, true),
            Kind::Tiff => mutate_tiff(rng, out, other),
            Kind::Png => mutate_png(rng, out, other),
            Kind::Bytes => mutate_bytes(rng, out, other),
        }
        out.truncate(MAX_LEN);
    }
}

// ---------------------------------------------------------------------------------------
// The loop

/// Longest an input may take.
pub const SLOW: Duration = Duration::from_secs(1);
/// A call still running after this is a hang: the watchdog saves the input and aborts.
pub const HANG: Duration = Duration::from_secs(10);

/// Reads the files of `dir` (sorted by name).
pub fn corpus(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    assert!(!v.is_empty(), "{}: empty corpus", dir.display());
    v
}

/// Inputs per reader: `OPENPTV_FUZZ_INPUTS`, else `default`.
pub fn inputs(default: u64) -> u64 {
    std::env::var("OPENPTV_FUZZ_INPUTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// RNG seed: `OPENPTV_FUZZ_SEED`, else a fixed one (CI runs the same inputs every time).
pub fn rng_seed() -> u64 {
    std::env::var("OPENPTV_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5eed)
}

/// Time limit per reader: `OPENPTV_FUZZ_SECONDS` (none by default); the seeds always run.
pub fn time_budget() -> Option<Duration> {
    std::env::var("OPENPTV_FUZZ_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .map(Duration::from_secs_f64)
}

/// Peak heap use bound of a text reader: 64 bytes per input byte + 256 KiB (the YAML
/// parser alone takes 66 KiB of buffers for an empty input).
pub fn text_bound(len: usize) -> usize {
    64 * len + (256 << 10)
}

/// What one reader's run saw.
#[derive(Debug, Default)]
pub struct Report {
    pub inputs: u64,
    pub accepted: u64,
    pub max_time: Duration,
    pub max_peak: usize,
    /// The largest peak / bound seen.
    pub max_bound_share: f64,
    pub wall: Duration,
}

/// Runs `target` on every seed of `dir` unchanged, then on `n` mutated seeds; panics
/// (after saving the input) on a panic of `target`, a slow input or an allocation over
/// `bound(input length)`. `target` returns whether the input was accepted (`Ok`).
pub fn fuzz(
    reader: &str,
    dir: &Path,
    kind: Kind,
    n: u64,
    bound: fn(usize) -> usize,
    target: impl Fn(&[u8]) -> bool,
) -> Report {
    let seeds = corpus(dir);
    let crash_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-crashes");
    std::fs::create_dir_all(&crash_dir).unwrap();
    let seed = rng_seed() ^ fnv(reader.as_bytes());
    let mut rng = Rng::new(seed);
    // The watchdog: the call's start (ns since `t0`, 0: idle) and its input.
    let t0 = Instant::now();
    let started = Arc::new(AtomicU64::new(0));
    let current = Arc::new(Mutex::new(Vec::<u8>::new()));
    let done = Arc::new(AtomicU64::new(0));
    let dog = {
        let (started, current, done) = (started.clone(), current.clone(), done.clone());
        let path = crash_dir.join(format!("{reader}-hang"));
        let reader = reader.to_string();
        std::thread::spawn(move || {
            while done.load(Ordering::Relaxed) == 0 {
                std::thread::sleep(Duration::from_millis(200));
                let s = started.load(Ordering::Relaxed);
                if s != 0 && t0.elapsed().as_nanos() as u64 - s > HANG.as_nanos() as u64 {
                    let input = current.lock().map(|v| v.clone()).unwrap_or_default();
                    let _ = std::fs::write(&path, &input);
                    let _ = writeln!(
                        std::io::stderr(),
                        "fuzz {reader}: an input has run for over {HANG:?}: hang; input saved to {}",
                        path.display()
                    );
                    std::process::abort();
                }
            }
        })
    };
    let mut report = Report::default();
    let mut input = Vec::new();
    let total = seeds.len() as u64 + n;
    let start = Instant::now();
    let budget = time_budget();
    let mut stopped = "";
    for i in 0..total {
        if (i as usize) >= seeds.len() && budget.is_some_and(|b| start.elapsed() > b) {
            stopped = "  (stopped by OPENPTV_FUZZ_SECONDS)";
            break;
        }
        let iseed = rng.clone();
        if (i as usize) < seeds.len() {
            input.clear();
            input.extend_from_slice(&seeds[i as usize].1);
        } else {
            let s = &seeds[rng.below(seeds.len())].1;
            let o = &seeds[rng.below(seeds.len())].1;
            mutate(&mut rng, kind, s, o, &mut input);
        }
        let crash = crash_dir.join(format!("{reader}-{:016x}", fnv(&input)));
        current.lock().unwrap().clone_from(&input);
        let limit = bound(input.len());
        CRASH_PATH.with(|p| *p.borrow_mut() = Some(crash.clone()));
        let base = COUNTERS.with(|c| {
            c.base.set(c.live.get());
            c.peak.set(c.live.get());
            c.input.set((input.as_ptr(), input.len()));
            c.limit.set(limit);
            c.live.get()
        });
        started.store(t0.elapsed().as_nanos().max(1) as u64, Ordering::Relaxed);
        let t = Instant::now();
        let r = catch_unwind(AssertUnwindSafe(|| target(&input)));
        let dt = t.elapsed();
        started.store(0, Ordering::Relaxed);
        let peak = COUNTERS.with(|c| {
            c.limit.set(usize::MAX);
            c.input.set((std::ptr::null(), 0));
            (c.peak.get() - base).max(0) as usize
        });
        let fail = |what: String| -> ! {
            std::fs::write(&crash, &input).unwrap();
            done.store(1, Ordering::Relaxed);
            panic!(
                "fuzz {reader}: input {i} (rng state {:#x}, {} bytes) {what}; saved to {}",
                iseed.0,
                input.len(),
                crash.display()
            );
        };
        match r {
            Ok(ok) => report.accepted += u64::from(ok),
            Err(_) => fail("panicked".into()),
        }
        if dt > SLOW {
            fail(format!("took {dt:?} (more than {SLOW:?})"));
        }
        report.inputs += 1;
        report.max_time = report.max_time.max(dt);
        report.max_peak = report.max_peak.max(peak);
        report.max_bound_share = report.max_bound_share.max(peak as f64 / limit as f64);
    }
    done.store(1, Ordering::Relaxed);
    let _ = dog.join();
    report.wall = start.elapsed();
    println!(
        "fuzz: {reader:<18} inputs {:>9} accepted {:>8} max {:>9.3} ms/input  peak heap {:>9} B  max peak/bound {:.4}  wall {:.1} s  seeds {}{stopped}",
        report.inputs,
        report.accepted,
        report.max_time.as_secs_f64() * 1e3,
        report.max_peak,
        report.max_bound_share,
        report.wall.as_secs_f64(),
        seeds.len(),
    );
    report
}

fn fnv(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| {
        (h ^ u64::from(x)).wrapping_mul(0x0100_0000_01b3)
    })
}
