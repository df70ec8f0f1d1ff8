//! Fast fixed-point text for the result writers: `{:W.D}` of an `f64` and `{:W}` of an
//! integer, byte-identical to `core::fmt` (which for these equals C's `%W.Df` / `%Wd`, so the
//! files stay liboptv's).
//!
//! `core::fmt` formats a float exactly (big-integer arithmetic) for every value; for the
//! magnitudes of result files (pixels, mm) a scaled product rounded to an integer gives the
//! same digits, except within a hair of a rounding tie, where [`push_fixed_bytes`] falls back to
//! `core::fmt`. Bound: for `|x * 10^D| < 1e9` the product `s = x * 10^D` (with `10^D` exact)
//! is within `|s| 2^-53 < 1.2e-7` of the exact product, so when the fraction of `s` is
//! farther than `1e-6` from one half, `s.round()` is the correctly rounded exact value.

/// Powers of ten that `f64` holds exactly, `10^0 ..= 10^9`.
const SCALES: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

/// `x` rounded to `decimals` decimals as `core::fmt` rounds it, as (sign bit, `|x| 10^D`
/// rounded to an integer); `None` where the fast path cannot decide: non-finite values,
/// `|x| 10^D` of 1e9 or more, within 1e-6 of a tie, more than 9 decimals. The module
/// documentation gives the bound.
pub fn scaled(x: f64, decimals: usize) -> Option<(bool, u64)> {
    let &scale = SCALES.get(decimals)?;
    if !x.is_finite() {
        return None;
    }
    let s = x.abs() * scale;
    if s >= 1e9 {
        return None;
    }
    let frac = s - s.trunc();
    ((frac - 0.5).abs() > 1e-6).then(|| (x.is_sign_negative(), s.round() as u64))
}

/// `10^decimals` for `decimals <= 9` (exact in `f64`).
pub fn scale(decimals: usize) -> Option<f64> {
    SCALES.get(decimals).copied()
}

/// Widest field the byte writers right-align in place (wider ones go through `core::fmt`).
const FIELD: usize = 32;

/// Appends `x` as `format!("{x:width$.decimals$}")` would (right-aligned, `-` for negative
/// values including `-0.0`, `decimals` digits after the point): the field is built
/// right-aligned in a space-filled buffer and appended with one copy.
#[inline]
pub fn push_fixed_bytes(out: &mut Vec<u8>, x: f64, width: usize, decimals: usize) {
    match scaled(x, decimals) {
        // at most 10 integer digits + point + 9 decimals + sign < FIELD
        Some((negative, mut k)) if width <= FIELD => {
            let mut buf = [b' '; FIELD];
            let mut i = FIELD;
            for _ in 0..decimals {
                i -= 1;
                buf[i] = b'0' + (k % 10) as u8;
                k /= 10;
            }
            if decimals > 0 {
                i -= 1;
                buf[i] = b'.';
            }
            i = integer_digits(&mut buf, i, k);
            if negative {
                i -= 1;
                buf[i] = b'-';
            }
            out.extend_from_slice(&buf[i.min(FIELD - width)..]);
        }
        _ => out.extend_from_slice(format!("{x:width$.decimals$}").as_bytes()),
    }
}

/// Appends `v` as `format!("{v:width$}")` would (see [`push_fixed_bytes`]).
#[inline]
pub fn push_int_bytes(out: &mut Vec<u8>, v: i64, width: usize) {
    if width > FIELD {
        out.extend_from_slice(format!("{v:width$}").as_bytes());
        return;
    }
    // 20 digits and a sign at most
    let mut buf = [b' '; FIELD];
    let mut i = integer_digits(&mut buf, FIELD, v.unsigned_abs());
    if v < 0 {
        i -= 1;
        buf[i] = b'-';
    }
    out.extend_from_slice(&buf[i.min(FIELD - width)..]);
}

/// Writes the decimal digits of `k` (at least one) into `buf` ending before `end`, right
/// to left; returns the index of the first digit.
#[inline]
fn integer_digits(buf: &mut [u8; FIELD], mut end: usize, mut k: u64) -> usize {
    loop {
        end -= 1;
        buf[end] = b'0' + (k % 10) as u8;
        k /= 10;
        if k == 0 {
            return end;
        }
    }
}

/// The text of bytes that the writers above produced (ASCII only).
pub fn into_text(bytes: Vec<u8>) -> String {
    String::from_utf8(bytes).unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference is `core::fmt` itself (exact decimal expansion); appended after
    /// existing bytes.
    fn check(x: f64, w: usize, d: usize) {
        let reference = format!("{x:w$.d$}");
        let mut b = b"ab".to_vec();
        push_fixed_bytes(&mut b, x, w, d);
        assert_eq!(
            into_text(b),
            format!("ab{reference}"),
            "x = {x:e} ({:#x}) w {w} d {d}",
            x.to_bits()
        );
    }

    #[test]
    fn equals_core_fmt_on_random_values() {
        // xorshift64*: deterministic pseudo-random values over many magnitudes
        let mut st = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            st ^= st >> 12;
            st ^= st << 25;
            st ^= st >> 27;
            st.wrapping_mul(0x2545_F491_4F6C_DD1D)
        };
        for _ in 0..400_000 {
            let r = next();
            let mant = (r >> 11) as f64 / (1u64 << 53) as f64;
            let exp = ((r & 0x3f) as i32) - 20; // 1e-6 .. 1e13 roughly
            let sign = if r & 0x40 != 0 { -1.0 } else { 1.0 };
            let x = sign * mant * 2f64.powi(exp);
            for (w, d) in [(9, 4), (9, 3), (10, 3), (0, 0), (5, 9), (12, 6)] {
                check(x, w, d);
            }
        }
        // random bit patterns: NaN, infinities, subnormals, huge values
        for _ in 0..100_000 {
            let x = f64::from_bits(next());
            check(x, 9, 4);
            check(x, 10, 3);
        }
    }

    #[test]
    fn equals_core_fmt_at_ties_zeros_and_limits() {
        // m / 16 and m / 32 have exact decimal ties at 3 and 4 decimals
        for m in -20_000..20_000 {
            for x in [
                m as f64 / 16.0,
                m as f64 / 32.0,
                m as f64 / 2048.0,
                m as f64 * 0.0005,
            ] {
                for d in [0, 1, 3, 4] {
                    check(x, 9, d);
                }
            }
        }
        for x in [
            0.0,
            -0.0,
            -1e-9,
            1e-9,
            -0.0004,
            0.0005,
            -0.0005,
            0.00049999999999999,
            999_999.999_5,
            999_999_999.9,
            1e9,
            -1e9,
            1e12,
            -3e15,
            1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            123.4565,
            1280.00005,
        ] {
            for (w, d) in [
                (9, 4),
                (10, 3),
                (0, 0),
                (1, 9),
                (30, 2),
                (32, 3),
                (33, 3),
                (40, 1),
            ] {
                check(x, w, d);
            }
        }
    }

    #[test]
    fn integers_equal_core_fmt() {
        for v in [
            0,
            1,
            -1,
            9,
            10,
            -10,
            9999,
            10000,
            -99999,
            i64::MAX,
            i64::MIN,
            1 << 40,
        ] {
            for w in [0, 1, 4, 5, 25, 32, 33] {
                let mut b = Vec::new();
                push_int_bytes(&mut b, v, w);
                assert_eq!(into_text(b), format!("{v:w$}"));
            }
        }
    }
}
