//! `_targets` files: the detections of one camera in one frame (liboptv's `read_targets` /
//! `write_targets`).
//!
//! Content: a line `N`, then N lines `pnr x y n nx ny sumg tnr` (pixel coordinates), written
//! as `"%4d %9.4f %9.4f %5d %5d %5d %5d %5d"`.

use std::path::{Path, PathBuf};

use super::atomic::write_atomic;
use super::fast_table;
use super::fixed::{into_text, push_fixed_bytes, push_int_bytes};
use super::tokens::read_text;
use crate::error::{Error, Result};
use crate::target::Target;

/// Name of the targets file liboptv **reads** for `base` and `frame`:
/// `base%04d_targets` for `frame > 0`, else `base_targets`.
pub fn targets_read_name(base: &str, frame: i32) -> String {
    if frame > 0 {
        format!("{base}{frame:04}_targets")
    } else {
        format!("{base}_targets")
    }
}

/// Name of the targets file liboptv **writes** for `base` and `frame`:
/// `base_targets` for `frame == 0`, else `base%04d_targets` (so a negative frame writes
/// `base-001_targets`, which liboptv then cannot read back: its asymmetry, kept).
pub fn targets_write_name(base: &str, frame: i32) -> String {
    if frame == 0 {
        format!("{base}_targets")
    } else {
        format!("{base}{frame:04}_targets")
    }
}

/// Parses `_targets` content.
pub fn parse_targets(path: &Path, text: &str) -> Result<Vec<Target>> {
    match fast_targets(text) {
        Some(t) => Ok(t),
        None => general_targets(path, text),
    }
}

/// [`parse_targets`] for any content, with the error messages.
fn general_targets(path: &Path, text: &str) -> Result<Vec<Target>> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let err = |line: usize, expected: &str, found: &str| Error::Parse {
        path: path.to_path_buf(),
        line,
        expected: expected.to_string(),
        found: found.to_string(),
    };
    let Some((i, head)) = lines.next() else {
        return Err(err(1, "the number of targets", "an empty file"));
    };
    let n: usize = head.trim().parse().map_err(|_| {
        err(
            i + 1,
            "the number of targets (an integer >= 0)",
            head.trim(),
        )
    })?;
    // A record takes at least 16 bytes: no huge allocation for a lying header.
    let mut out = Vec::with_capacity(n.min(text.len() / 16));
    for k in 0..n {
        let Some((i, line)) = lines.next() else {
            return Err(err(
                text.lines().count() + 1,
                &format!("target {} of {n}", k + 1),
                "end of file",
            ));
        };
        let f: Vec<&str> = line.split_ascii_whitespace().collect();
        let expected = "8 values: pnr x y n nx ny sumg tnr";
        if f.len() < 8 {
            return Err(err(i + 1, expected, line.trim()));
        }
        let int = |s: &str, what: &str| -> Result<i32> {
            s.parse()
                .map_err(|_| err(i + 1, &format!("{what} (an integer)"), s))
        };
        let float = |s: &str, what: &str| -> Result<f64> {
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(err(i + 1, &format!("{what} (a finite number, pixels)"), s)),
            }
        };
        out.push(Target {
            pnr: int(f[0], "pnr")?,
            x: float(f[1], "x")?,
            y: float(f[2], "y")?,
            n: int(f[3], "n")?,
            nx: int(f[4], "nx")?,
            ny: int(f[5], "ny")?,
            sumg: int(f[6], "sumg")?,
            tnr: int(f[7], "tnr")?,
        });
    }
    Ok(out)
}

/// [`parse_targets`] for plain content (see [`fast_table`]): the same targets, or `None`
/// (then the general reader decides, and reports any error).
fn fast_targets(text: &str) -> Option<Vec<Target>> {
    let mut lines = fast_table::Lines::new(text);
    let head = lines.next_row()??;
    let h = head.field(0);
    if head.len != 1 || !h.iter().all(u8::is_ascii_digit) {
        return None;
    }
    let n = fast_table::int(h)? as usize;
    let mut out = Vec::with_capacity(n.min(text.len() / 16));
    let mut r = fast_table::Row::new();
    for _ in 0..n {
        if !lines.fill(&mut r)? {
            return None;
        }
        if r.len < 8 {
            return None;
        }
        out.push(Target {
            pnr: r.int(0)?,
            x: r.float(1)?,
            y: r.float(2)?,
            n: r.int(3)?,
            nx: r.int(4)?,
            ny: r.int(5)?,
            sumg: r.int(6)?,
            tnr: r.int(7)?,
        });
    }
    // Like the general reader, whatever follows the n records is not read.
    Some(out)
}

/// Reads a `_targets` file.
pub fn read_targets(path: &Path) -> Result<Vec<Target>> {
    parse_targets(path, &read_text(path)?)
}

/// Formats targets exactly as liboptv's `write_targets`.
pub fn format_targets(targets: &[Target]) -> String {
    let mut s = Vec::with_capacity(16 + 56 * targets.len());
    s.extend_from_slice(format!("{}\n", targets.len()).as_bytes());
    for t in targets {
        // "{:4} {:9.4} {:9.4} {:5} {:5} {:5} {:5} {:5}"
        push_int_bytes(&mut s, t.pnr.into(), 4);
        s.push(b' ');
        push_fixed_bytes(&mut s, t.x, 9, 4);
        s.push(b' ');
        push_fixed_bytes(&mut s, t.y, 9, 4);
        for v in [t.n, t.nx, t.ny, t.sumg, t.tnr] {
            s.push(b' ');
            push_int_bytes(&mut s, v.into(), 5);
        }
        s.push(b'\n');
    }
    into_text(s)
}

/// Writes a `_targets` file atomically.
pub fn write_targets(path: &Path, targets: &[Target]) -> Result<()> {
    write_atomic(path, format_targets(targets).as_bytes())
}

/// Path of the targets file for an image base under `dir` (liboptv's write naming).
pub fn targets_path(dir: &Path, short_base: &str, frame: i32) -> PathBuf {
    dir.join(targets_write_name(short_base, frame))
}

#[cfg(test)]
mod tests {
    use super::*;

    // liboptv/tests/testing_fodder/sample_0042_targets (spec §4.4), byte for byte.
    const SAMPLE: &str = "2\n   0 1127.0000  796.0000 13320   111   120 828903     1\n   1  796.0000  809.0000 13108   113   116 658928     0\n";

    #[test]
    fn round_trips_liboptv_sample_byte_exact() {
        let t = parse_targets(Path::new("sample_0042_targets"), SAMPLE).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].sumg, 828903);
        assert_eq!(t[1].x, 796.0);
        assert_eq!(format_targets(&t), SAMPLE);
    }

    #[test]
    fn fast_reader_equals_the_general_one_on_test_cavity() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/test_cavity/reference_liboptv/detect");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.to_string_lossy().ends_with("_targets") {
                let text = std::fs::read_to_string(&p).unwrap();
                let fast = fast_targets(&text).expect("plain content takes the fast path");
                assert_eq!(fast, general_targets(&p, &text).unwrap(), "{}", p.display());
                n += 1;
            }
        }
        assert_eq!(n, 20);
    }

    proptest::proptest! {
        #[test]
        fn fast_reader_equals_the_general_one_or_declines(
            text in crate::formats::fast_table::gen::table(6..11)
        ) {
            if let Some(fast) = fast_targets(&text) {
                proptest::prop_assert_eq!(Some(fast), general_targets(Path::new("t"), &text).ok());
            }
        }

        #[test]
        fn fast_reader_takes_plain_tables(
            text in crate::formats::fast_table::gen::plain_table("iffiiiii")
        ) {
            let fast = fast_targets(&text);
            proptest::prop_assert!(fast.is_some());
            proptest::prop_assert_eq!(fast, general_targets(Path::new("t"), &text).ok());
        }
    }

    #[test]
    fn names_follow_liboptv() {
        assert_eq!(targets_read_name("cam1.", 10001), "cam1.10001_targets");
        assert_eq!(targets_read_name("cam1.", 333), "cam1.0333_targets");
        assert_eq!(targets_read_name("cal/cam1.tif", 0), "cal/cam1.tif_targets");
        assert_eq!(targets_write_name("base", -1), "base-001_targets");
        assert_eq!(targets_read_name("base", -1), "base_targets");
    }

    #[test]
    fn truncated_file_is_an_error_with_line() {
        let text = "3\n   0 1.0 2.0 3 4 5 6 -1\n";
        let e = parse_targets(Path::new("t"), text).unwrap_err().to_string();
        assert_eq!(e, "t:3: expected target 2 of 3, found end of file");
        let e = parse_targets(Path::new("t"), "1\n 0 1.0 x 3 4 5 6 -1\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t:2: expected y (a finite number"), "{e}");
    }
}
