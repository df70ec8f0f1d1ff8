//! A strict, allocation-free scanner for the numeric tables the tracker reads
//! (`_targets`, `rt_is`, `ptv_is`, `added`): a header count line, then rows of plain
//! decimal numbers.
//!
//! It is only a fast path: it accepts a subset of what the general readers
//! ([`super::targets::parse_targets`], [`super::results::parse_rt_is`],
//! [`super::results::parse_links`]) accept and gives exactly their values there; on
//! anything else (a byte other than printable ASCII and the separators space, tab, CR,
//! LF; a field that is not a plain number; a malformed row) it answers `None` and the
//! caller runs the general reader, which also produces the error messages.
//!
//! Numbers: an integer is an optional sign and 1 to 9 digits (always an exact `i32`). A
//! decimal `[sign] digits [. digits]` with mantissa `m < 2^53` (all digits as one integer)
//! and `k <= 22` digits after the point is `m / 10^k`: both operands are exact doubles, so
//! the IEEE quotient is the correctly rounded value of the decimal, which is what Rust's
//! `str::parse::<f64>` returns (the same Clinger fast path it takes itself); the sign is
//! applied by negation (round-to-nearest-even is symmetric). Other decimals go through
//! `str::parse`.

/// Most fields of a row the scanner keeps; a row with more makes a caller fall back when it
/// needs them all (`rt_is`), or ignores the rest (its content still has to be numeric).
pub const MAX_FIELDS: usize = 16;

/// Exact powers of ten as doubles (`10^k`, `k <= 22`).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The fields of one row (byte ranges of the text), at most [`MAX_FIELDS`] kept.
#[derive(Debug)]
pub struct Row<'a> {
    fields: [&'a [u8]; MAX_FIELDS],
    /// Fields on the line (may exceed [`MAX_FIELDS`]).
    pub len: usize,
}

impl Default for Row<'_> {
    fn default() -> Self {
        Self::new()
    }
}

impl<'a> Row<'a> {
    /// An empty row (for [`Lines::fill`]).
    pub fn new() -> Self {
        Row {
            fields: [&[][..]; MAX_FIELDS],
            len: 0,
        }
    }

    /// Field `i` (`i < min(len, MAX_FIELDS)`).
    #[inline]
    pub fn field(&self, i: usize) -> &'a [u8] {
        self.fields[i]
    }

    /// Field `i` as an `i32` ([`int`]); `None` when absent or not a plain integer.
    #[inline]
    pub fn int(&self, i: usize) -> Option<i32> {
        (i < self.len.min(MAX_FIELDS)).then(|| int(self.fields[i]))?
    }

    /// Field `i` as a finite `f64` ([`float`]); `None` when absent or not a plain decimal.
    #[inline]
    pub fn float(&self, i: usize) -> Option<f64> {
        (i < self.len.min(MAX_FIELDS)).then(|| float(self.fields[i]))?
    }
}

/// The non-empty lines of `text` split into fields, or `None` at the first byte outside
/// the accepted set (then the whole text goes to the general reader).
#[derive(Debug)]
pub struct Lines<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Lines<'a> {
    /// A scanner over `text`.
    pub fn new(text: &'a str) -> Self {
        Lines {
            b: text.as_bytes(),
            pos: 0,
        }
    }

    /// The next non-empty line's fields: `Some(Some(row))`, `Some(None)` at the end of
    /// the text, `None` on a byte the scanner does not accept.
    #[allow(clippy::option_option)]
    pub fn next_row(&mut self) -> Option<Option<Row<'a>>> {
        let mut row = Row::new();
        Some(self.fill(&mut row)?.then_some(row))
    }

    /// [`Lines::next_row`] into `row`: `Some(true)` with a row, `Some(false)` at the end.
    #[inline]
    pub fn fill(&mut self, row: &mut Row<'a>) -> Option<bool> {
        let b = self.b;
        let mut pos = self.pos;
        row.len = 0;
        loop {
            let Some(&c) = b.get(pos) else {
                self.pos = pos;
                return Some(row.len > 0);
            };
            match CLASS[c as usize] {
                SEP => pos += 1,
                EOL => {
                    pos += 1;
                    if row.len > 0 {
                        self.pos = pos;
                        return Some(true);
                    }
                }
                TOKEN => {
                    // Token bytes are checked by the conversions (an unconverted field is
                    // ignored by the general readers too); only the line structure must
                    // be plain ASCII here.
                    let start = pos;
                    pos += 1;
                    while b.get(pos).is_some_and(|&c| CLASS[c as usize] == TOKEN) {
                        pos += 1;
                    }
                    if row.len < MAX_FIELDS {
                        row.fields[row.len] = &b[start..pos];
                    }
                    row.len += 1;
                }
                _ => return None,
            }
        }
    }
}

const SEP: u8 = 0;
const EOL: u8 = 1;
const TOKEN: u8 = 2;
const BAD: u8 = 3;

/// Byte classes: space, tab and CR separate fields, LF ends a line, printable ASCII forms
/// tokens; anything else (other control bytes, which `str::trim` and
/// `split_ascii_whitespace` classify differently, and non-ASCII bytes) is refused.
const CLASS: [u8; 256] = {
    let mut t = [BAD; 256];
    let mut c = 0x21;
    while c < 0x7f {
        t[c] = TOKEN;
        c += 1;
    }
    t[b' ' as usize] = SEP;
    t[b'\t' as usize] = SEP;
    t[b'\r' as usize] = SEP;
    t[b'\n' as usize] = EOL;
    t
};

/// A plain integer: optional sign, 1 to 9 digits.
#[inline]
pub fn int(s: &[u8]) -> Option<i32> {
    let (neg, d) = match s.first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    if d.is_empty() || d.len() > 9 {
        return None;
    }
    let mut v: i32 = 0;
    for &c in d {
        if !c.is_ascii_digit() {
            return None;
        }
        v = v * 10 + (c - b'0') as i32;
    }
    Some(if neg { -v } else { v })
}

/// A plain decimal `[sign] digits [. digits]` (at least one digit) as the correctly
/// rounded `f64` (see the module documentation).
#[inline]
pub fn float(s: &[u8]) -> Option<f64> {
    let (neg, d) = match s.first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    let mut m: u64 = 0;
    let mut digits = 0usize;
    let mut frac: Option<usize> = None;
    for (i, &c) in d.iter().enumerate() {
        match c {
            b'0'..=b'9' => {
                digits += 1;
                if digits > 19 {
                    return slow_float(s);
                }
                m = m * 10 + (c - b'0') as u64;
            }
            b'.' if frac.is_none() => frac = Some(i + 1),
            _ => return None,
        }
    }
    if digits == 0 {
        return None;
    }
    let k = frac.map_or(0, |f| d.len() - f);
    if m >= 1 << 53 || k >= POW10.len() {
        return slow_float(s);
    }
    let v = m as f64 / POW10[k];
    Some(if neg { -v } else { v })
}

/// `str::parse` of a token the fast conversion does not handle (finite values only).
fn slow_float(s: &[u8]) -> Option<f64> {
    std::str::from_utf8(s)
        .ok()?
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
}

/// One column of a fixed-layout table as the result writers print it (C's `%Wd` /
/// `%W.Df`, which [`super::fixed`] reproduces): right-aligned in `width`, `-` for negative
/// values, no `+`, no leading zeros.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Col {
    /// `%Wd` of an `i32`.
    Int(usize),
    /// `%Wd` of the row's 1-based number (`rt_is`'s first column).
    RowNumber(usize),
    /// `%W.Df`: width, decimals (at least 1).
    Fixed(usize, usize),
}

/// Most digits of a [`Col::Fixed`] field that [`is_canonical`] accepts: the digits as one
/// integer `m` are then below `10^15 < 2^52`, where parsing the field and formatting the
/// parsed `f64` with the same decimals gives the field back (the parsed value is within
/// `|m| 2^-53 < 0.5` units of the last decimal of the exact decimal, so it rounds back to
/// it).
pub const CANONICAL_DIGITS: usize = 15;

/// Whether `text` is exactly what the result writers print for some table with the
/// header `rows` (`"{rows}\n"`) and then `rows` lines of the columns `cols` (separated by
/// one space, each line ended by `\n`, nothing after the last): every field has the
/// width's left padding and no more, no sign but a leading `-`, no leading zeros, the
/// exact number of decimals, at most 9 digits for integers and [`CANONICAL_DIGITS`] for
/// decimals, `-0` never (`-0.000` is what `%.3f` prints for `-0.0` and small negative
/// values). For such a text, formatting the values the readers parse from it gives the
/// same bytes: a writer may compare its values with those parsed instead of formatting
/// them (see `pipeline::track`).
pub fn is_canonical(text: &[u8], rows: usize, cols: &[Col]) -> bool {
    let mut head = [0u8; 24];
    let h = {
        let mut i = head.len();
        let mut k = rows;
        loop {
            i -= 1;
            head[i] = b'0' + (k % 10) as u8;
            k /= 10;
            if k == 0 {
                break;
            }
        }
        &head[i..]
    };
    let Some(rest) = text.strip_prefix(h) else {
        return false;
    };
    let Some(mut b) = rest.strip_prefix(b"\n") else {
        return false;
    };
    for row in 1..=rows {
        for (c, col) in cols.iter().enumerate() {
            if c > 0 {
                let Some(r) = b.strip_prefix(b" ") else {
                    return false;
                };
                b = r;
            }
            let Some(len) = canonical_field(b, *col, row) else {
                return false;
            };
            b = &b[len..];
        }
        let Some(r) = b.strip_prefix(b"\n") else {
            return false;
        };
        b = r;
    }
    b.is_empty()
}

/// The length of the canonical field `col` at the start of `b` (padding included), or
/// `None` when it is not canonical. `row`: the 1-based row number, for [`Col::RowNumber`].
#[inline]
fn canonical_field(b: &[u8], col: Col, row: usize) -> Option<usize> {
    let width = match col {
        Col::Int(w) | Col::RowNumber(w) | Col::Fixed(w, _) => w,
    };
    let pad = b.iter().take_while(|&&c| c == b' ').count();
    let tok = &b[pad..];
    let end = tok
        .iter()
        .position(|&c| c == b' ' || c == b'\n')
        .unwrap_or(tok.len());
    let tok = &tok[..end];
    // Padding: exactly up to the width (none for a field as wide or wider).
    if pad != width.saturating_sub(tok.len()) {
        return None;
    }
    let (neg, d) = match tok.split_first() {
        Some((b'-', d)) => (true, d),
        _ => (false, tok),
    };
    let (int, frac) = match col {
        Col::Fixed(_, dec) => {
            if dec == 0 || d.len() < dec + 2 || d[d.len() - dec - 1] != b'.' {
                return None;
            }
            let (i, f) = d.split_at(d.len() - dec - 1);
            (i, &f[1..])
        }
        _ => (d, &[][..]),
    };
    let digits_ok = |s: &[u8]| s.iter().all(u8::is_ascii_digit);
    if int.is_empty() || !digits_ok(int) || !digits_ok(frac) {
        return None;
    }
    if int.len() > 1 && int[0] == b'0' {
        return None;
    }
    match col {
        Col::Fixed(..) => {
            if int.len() + frac.len() > CANONICAL_DIGITS {
                return None;
            }
        }
        Col::Int(_) | Col::RowNumber(_) => {
            // 9 digits at most (an exact i32), and no "-0".
            if int.len() > 9 || (neg && int == b"0") {
                return None;
            }
            if let Col::RowNumber(_) = col {
                let v = int
                    .iter()
                    .fold(0usize, |v, &c| v * 10 + (c - b'0') as usize);
                if neg || v != row {
                    return None;
                }
            }
        }
    }
    Some(pad + tok.len())
}

/// [`is_canonical`] decided while a fast reader scans the text, per token instead of per
/// byte: the reader hands over the header and every row it converts ([`Lines::fill`]'s
/// rows of `text`, every field converted by [`int`] / [`float`], so each is a plain
/// number); the check then needs only the tokens' positions, lengths, first bytes and
/// decimal points. Equal to [`is_canonical`] on the same text (tested).
#[derive(Debug)]
pub struct CanonicalScan<'c> {
    base: usize,
    text_len: usize,
    cols: &'c [Col],
    /// Offset of the next line's first byte.
    next: usize,
    rows: usize,
    ok: bool,
}

impl<'c> CanonicalScan<'c> {
    /// A check of `text` against rows of `cols`.
    pub fn new(text: &str, cols: &'c [Col]) -> Self {
        CanonicalScan {
            base: text.as_ptr() as usize,
            text_len: text.len(),
            cols,
            next: 0,
            rows: 0,
            // The scanner also separates fields by tabs and CRs: without them in the
            // text, the bytes between two fields of a row are spaces.
            ok: !text.bytes().any(|c| c == b'\t' || c == b'\r'),
        }
    }

    /// Offset of `field` (a sub-slice of the text) in the text.
    #[inline]
    fn offset(&self, field: &[u8]) -> usize {
        (field.as_ptr() as usize).wrapping_sub(self.base)
    }

    /// The header row: one plain integer at the very start, ended by `\n`.
    pub fn header(&mut self, text: &[u8], head: &Row) {
        self.ok = self.ok && head.len == 1 && {
            let f = head.field(0);
            self.offset(f) == 0 && canonical_int(f, false) && text.get(f.len()) == Some(&b'\n')
        };
        self.next = head.field(0).len() + 1;
    }

    /// A row after the header.
    #[inline]
    pub fn row(&mut self, text: &[u8], r: &Row) {
        if !self.ok {
            return;
        }
        self.rows += 1;
        if r.len != self.cols.len() {
            self.ok = false;
            return;
        }
        let mut pos = self.next;
        for (i, &col) in self.cols.iter().enumerate() {
            let f = r.field(i);
            let start = self.offset(f);
            let (width, tok_ok) = match col {
                Col::Int(w) => (w, canonical_int(f, true)),
                Col::RowNumber(w) => (
                    w,
                    canonical_int(f, false) && int(f) == Some(self.rows as i32),
                ),
                Col::Fixed(w, d) => (w, canonical_fixed(f, d)),
            };
            let gap = usize::from(i > 0) + width.saturating_sub(f.len());
            // Between the fields of a row only spaces (no tab, no CR in the text); before
            // the first, the scanner may also have skipped blank lines: checked.
            if !tok_ok
                || start != pos + gap
                || (i == 0 && !text[pos..start].iter().all(|&c| c == b' '))
            {
                self.ok = false;
                return;
            }
            pos = start + f.len();
        }
        if text.get(pos) != Some(&b'\n') {
            self.ok = false;
            return;
        }
        self.next = pos + 1;
    }

    /// Whether the text was canonical with `rows` rows: every row handed over was, there
    /// were `rows` of them, the header said so (`header` is its value), and nothing
    /// follows the last one.
    pub fn finish(&self, header: i64, rows: usize) -> bool {
        self.ok && self.rows == rows && header == rows as i64 && self.next == self.text_len
    }
}

/// A plain integer token (as [`int`] accepts) printed by `%d`: no `+`, no leading zero,
/// `-` only when `signed` and not `-0`.
#[inline]
fn canonical_int(t: &[u8], signed: bool) -> bool {
    let (neg, d) = match t.split_first() {
        Some((b'-', d)) => (true, d),
        _ => (false, t),
    };
    !d.is_empty()
        && d[0].is_ascii_digit()
        && (!neg || (signed && d != b"0"))
        && (d.len() == 1 || d[0] != b'0')
}

/// A plain decimal token (as [`float`] accepts) printed by `%.Df`: no `+`, `-` allowed,
/// at least one integer digit and no leading zero, the point followed by exactly `d`
/// digits, at most [`CANONICAL_DIGITS`] digits.
#[inline]
fn canonical_fixed(t: &[u8], d: usize) -> bool {
    let s = t.strip_prefix(b"-").unwrap_or(t);
    let Some(p) = s.len().checked_sub(d + 1) else {
        return false;
    };
    d > 0
        && p > 0
        && s[p] == b'.'
        && s[0].is_ascii_digit()
        && (p == 1 || s[0] != b'0')
        && s.len() - 1 <= CANONICAL_DIGITS
}

/// Test inputs for the readers' fast paths: tables of tokens that are mostly plain
/// numbers, sometimes not (exponents, `nan`, lone signs, several points, non-ASCII
/// spaces, vertical tabs), with blank lines, CRLF line ends, tabs and runs of spaces.
#[cfg(test)]
pub(crate) mod gen {
    use proptest::prelude::*;

    fn token() -> impl Strategy<Value = String> {
        prop_oneof![
            6 => (-2000i32..2000).prop_map(|v| v.to_string()),
            6 => (-1e4f64..1e4, 0usize..6).prop_map(|(x, d)| format!("{x:.d$}")),
            1 => prop::sample::select(vec![
                "1e3", "nan", "inf", "-", "+", ".", "+5", "-0", "5.", ".5", "1.2.3",
                "\u{a0}", "\x0b", "0x1", "1234567890", "99999999999999999999.5", "abc",
            ])
            .prop_map(str::to_string),
        ]
    }

    fn sep() -> impl Strategy<Value = &'static str> {
        prop::sample::select(vec![" ", " ", " ", "  ", "\t", " \r "])
    }

    fn line(fields: std::ops::Range<usize>) -> impl Strategy<Value = String> {
        (
            prop::collection::vec((token(), sep()), fields),
            sep(),
            any::<bool>(),
        )
            .prop_map(|(f, lead, crlf)| {
                let mut s = lead.to_string();
                for (t, sp) in f {
                    s.push_str(&t);
                    s.push_str(sp);
                }
                s.push_str(if crlf { "\r\n" } else { "\n" });
                s
            })
    }

    /// A header line (`n` or an odd token) and up to 12 rows of `fields` tokens (some
    /// blank lines between them), optionally without the last newline.
    pub fn table(fields: std::ops::Range<usize>) -> impl Strategy<Value = String> {
        (
            prop_oneof![4 => (0usize..14).prop_map(|n| n.to_string()), 1 => token()],
            prop::collection::vec((line(fields), prop::bool::weighted(0.1)), 0..12),
            any::<bool>(),
        )
            .prop_map(|(head, rows, cut)| {
                let mut s = format!("{head}\n");
                for (l, blank) in rows {
                    if blank {
                        s.push_str(" \n");
                    }
                    s.push_str(&l);
                }
                if cut {
                    s.pop();
                }
                s
            })
    }

    /// Like [`table`] but every token plain (columns `cols`: `i` an integer, `f` a
    /// decimal, written as liboptv's `%Nd` / `%.Nf` would) and the header the row count:
    /// the fast paths must accept these.
    pub fn plain_table(cols: &'static str) -> impl Strategy<Value = String> {
        let cell = (-20000i32..20000, -1e4f64..1e4, 0usize..6);
        prop::collection::vec(prop::collection::vec(cell, cols.len()), 0..12).prop_map(
            move |rows| {
                let mut s = format!("{}\n", rows.len());
                for r in rows {
                    for (c, (i, x, d)) in cols.chars().zip(r) {
                        if c == 'i' {
                            s.push_str(&format!(" {i:4}"));
                        } else {
                            s.push_str(&format!(" {x:9.d$}"));
                        }
                    }
                    s.push('\n');
                }
                s
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rows(text: &str) -> Option<Vec<Vec<String>>> {
        let mut l = Lines::new(text);
        let mut out = Vec::new();
        while let Some(r) = l.next_row()? {
            out.push(
                (0..r.len.min(MAX_FIELDS))
                    .map(|i| String::from_utf8(r.field(i).to_vec()).unwrap())
                    .collect(),
            );
        }
        Some(out)
    }

    #[test]
    fn lines_skip_blank_lines_and_refuse_other_bytes() {
        let r = rows("3\n\n \t\r\n 1 2.5\t-3\r\n4").unwrap();
        assert_eq!(r, vec![vec!["3"], vec!["1", "2.5", "-3"], vec!["4"]]);
        // Printable tokens pass the scanner; the conversions refuse what is not plain.
        assert_eq!(rows("1 2e5\n").unwrap(), vec![vec!["1", "2e5"]]);
        assert_eq!(float(b"2e5"), None);
        assert!(rows("1\x0b2\n").is_none());
        assert!(rows("1 \u{a0}\n").is_none());
        assert_eq!(rows("").unwrap(), Vec::<Vec<String>>::new());
    }

    #[test]
    fn numbers_as_the_standard_parsers_or_refused() {
        for s in ["0", "-0", "+7", "123456789", "-999999999"] {
            assert_eq!(int(s.as_bytes()), s.parse().ok(), "{s}");
        }
        for s in ["", "-", "+", "1234567890", "1.0", "--1", "1-"] {
            assert_eq!(int(s.as_bytes()), None, "{s}");
        }
        for s in [
            "0",
            "-0.000",
            "5.",
            ".5",
            "+1.25",
            "1023.7368",
            "-20.365",
            "9007199254740993",
            "0.1234567890123456789012",
            "12345678901234567890.5",
            "000000000000000000000001.5",
        ] {
            let ours = float(s.as_bytes()).map(f64::to_bits);
            assert_eq!(ours, s.parse::<f64>().ok().map(f64::to_bits), "{s}");
        }
        for s in ["", ".", "-", "1.2.3", "1-2", "+-1"] {
            assert_eq!(float(s.as_bytes()), None, "{s}");
        }
    }

    /// `text` (any table) re-rendered by `core::fmt` (which equals C's `%Wd` / `%W.Df`)
    /// from the values this module parses from it, `None` where a field does not parse:
    /// the reference for [`is_canonical`]'s promise.
    fn rerender(text: &str, cols: &[Col]) -> Option<String> {
        let mut lines = text.split_inclusive('\n');
        let head = lines.next()?;
        let n: usize = head.trim_end_matches('\n').parse().ok()?;
        let mut out = format!("{n}\n");
        for (row, line) in lines.enumerate() {
            let f: Vec<&str> = line.split_ascii_whitespace().collect();
            if f.len() != cols.len() {
                return None;
            }
            for (c, (tok, col)) in f.iter().zip(cols).enumerate() {
                if c > 0 {
                    out.push(' ');
                }
                match *col {
                    Col::Int(w) => out.push_str(&format!("{:w$}", int(tok.as_bytes())?)),
                    Col::RowNumber(w) => out.push_str(&format!("{:w$}", row + 1)),
                    Col::Fixed(w, d) => out.push_str(&format!("{:w$.d$}", float(tok.as_bytes())?)),
                }
            }
            out.push('\n');
        }
        Some(out)
    }

    const COLS: [Col; 6] = [
        Col::RowNumber(4),
        Col::Fixed(9, 3),
        Col::Fixed(10, 4),
        Col::Int(5),
        Col::Int(0),
        Col::Fixed(0, 1),
    ];

    fn table(rows: &[(f64, f64, i32, i32, f64)]) -> String {
        let mut s = format!("{}\n", rows.len());
        for (i, &(a, b, c, d, e)) in rows.iter().enumerate() {
            s.push_str(&format!("{:4} {a:9.3} {b:10.4} {c:5} {d} {e:.1}\n", i + 1));
        }
        s
    }

    #[test]
    fn canonical_tables_and_what_is_not() {
        let t = table(&[
            (-0.0, 1280.00004, -1, 0, 3.25),
            (12.5, -0.00001, 99999, -7, -0.0),
        ]);
        assert_eq!(
            t,
            "2\n   1    -0.000  1280.0000    -1 0 3.2\n   2    12.500    -0.0000 99999 -7 -0.0\n"
        );
        assert!(is_canonical(t.as_bytes(), 2, &COLS));
        assert_eq!(rerender(&t, &COLS).as_deref(), Some(&t[..]));
        assert!(is_canonical(b"0\n", 0, &COLS));
        // Each of these differs from what the writers print in one place.
        for (from, to) in [
            ("2\n", "02\n"),              // header with a leading zero
            ("2\n", " 2\n"),              // header padded
            ("   1 ", "  01 "),           // leading zero
            ("   2 ", "   3 "),           // wrong row number
            ("-0.000", "+0.000"),         // plus sign
            ("12.500", "12.50 "),         // fewer decimals
            ("12.500", " 12.50"),         // same width, one decimal fewer
            ("   -1", "   -0"),           // "-0" integer
            ("    -1", "     -1"),        // too much padding
            ("99999 -7", "99999  -7"),    // two separators
            ("3.2\n", "3.2\r\n"),         // CRLF
            ("3.2\n", "3.2 \n"),          // trailing space
            (" 1280.0000", "01280.0000"), // leading zero instead of padding
        ] {
            let bad = t.replacen(from, to, 1);
            assert_ne!(bad, t, "{from:?}");
            assert!(!is_canonical(bad.as_bytes(), 2, &COLS), "{bad:?}");
        }
        // Another value's canonical text: accepted (the caller compares the values, and
        // 0.0 is not -0.0 bit for bit).
        let other = t.replacen("-0.000", " 0.000", 1);
        assert!(is_canonical(other.as_bytes(), 2, &COLS));
        assert_eq!(rerender(&other, &COLS).as_deref(), Some(&other[..]));
        assert!(
            !is_canonical(t.as_bytes(), 3, &COLS),
            "header/rows mismatch"
        );
        assert!(
            !is_canonical(t.trim_end().as_bytes(), 2, &COLS),
            "no last newline"
        );
        assert!(
            !is_canonical(format!("{t}\n").as_bytes(), 2, &COLS),
            "blank line after"
        );
        assert!(
            !is_canonical(format!("{t}x").as_bytes(), 2, &COLS),
            "data after"
        );
        // More digits than round-trip for sure: refused even though they are canonical text.
        let big = table(&[(1234567890123.0, 0.0, 0, 0, 0.0)]);
        assert!(!is_canonical(big.as_bytes(), 1, &COLS), "{big}");
        let ok = table(&[(123456789012.0, 0.0, 0, 0, 0.0)]);
        assert!(is_canonical(ok.as_bytes(), 1, &COLS), "{ok}");
        // Integers beyond 9 digits are not canonical here.
        let wide = "1\n   1     0.000     0.0000 1234567890 0 0.0\n";
        assert!(!is_canonical(wide.as_bytes(), 1, &COLS));
    }

    /// One byte of `t` replaced: the texts a careless edit or another writer produces.
    fn mutate(t: &str, at: usize, b: u8) -> String {
        let mut v = t.as_bytes().to_vec();
        if !v.is_empty() {
            let i = at % v.len();
            v[i] = b;
        }
        String::from_utf8(v).unwrap_or_default()
    }

    proptest! {
        #[test]
        fn floats_equal_str_parse(int_part in 0u64..100_000_000_000, frac in 0u64..10_000_000_000,
                                  k in 0usize..12, neg in any::<bool>()) {
            let f = format!("{frac:0k$}");
            let f = &f[f.len().saturating_sub(k)..];
            let s = format!("{}{int_part}.{f}", if neg { "-" } else { "" });
            prop_assert_eq!(float(s.as_bytes()).map(f64::to_bits),
                            s.parse::<f64>().ok().map(f64::to_bits), "{}", s);
        }

        /// The promise: a canonical text is exactly what the writers print for the values
        /// parsed from it; the writers' own output is canonical.
        #[test]
        fn canonical_means_rerendered_identically(
            rows in proptest::collection::vec(
                (-1e7f64..1e7, -1e5f64..1e5, -99999i32..99999, -9i32..9, -1e3f64..1e3), 0..5),
            edits in proptest::collection::vec((0usize..1000, prop::sample::select(
                b" 0123456789-+.\n\r".to_vec())), 0..3),
        ) {
            let t = table(&rows);
            prop_assert!(is_canonical(t.as_bytes(), rows.len(), &COLS), "{}", t);
            prop_assert_eq!(rerender(&t, &COLS), Some(t.clone()));
            let mut m = t.clone();
            for (at, b) in edits {
                m = mutate(&m, at, b);
            }
            let n = m.split('\n').next().and_then(|h| h.parse::<usize>().ok());
            if let Some(n) = n {
                if is_canonical(m.as_bytes(), n, &COLS) {
                    prop_assert_eq!(rerender(&m, &COLS), Some(m.clone()));
                }
            }
        }

        #[test]
        fn fixed_format_round_trips(x in -1e7f64..1e7, d in 0usize..10) {
            let s = format!("{x:.d$}");
            prop_assert_eq!(float(s.as_bytes()).map(f64::to_bits),
                            s.parse::<f64>().ok().map(f64::to_bits), "{}", s);
        }
    }
}
