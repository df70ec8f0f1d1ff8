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

        #[test]
        fn fixed_format_round_trips(x in -1e7f64..1e7, d in 0usize..10) {
            let s = format!("{x:.d$}");
            prop_assert_eq!(float(s.as_bytes()).map(f64::to_bits),
                            s.parse::<f64>().ok().map(f64::to_bits), "{}", s);
        }
    }
}
