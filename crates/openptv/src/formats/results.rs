//! Result files of the sequence and tracking steps, named `BASE.FRAME` (unpadded frame):
//!
//! * `rt_is` (correspondences + 3D): `N`, then `nr x y z p0 p1 p2 p3` written
//!   `"%4d %9.3f %9.3f %9.3f %4d %4d %4d %4d"`; `nr` is 1-based; `p_cam` is the target's `pnr`
//!   in that camera's `_targets` file or -1. Always at least four camera columns (more only
//!   with more than four cameras).
//! * `ptv_is` (links): `N`, then `prev next x y z` written `"%4d %4d %10.3f %10.3f %10.3f"`;
//!   `prev` indexes the previous frame's rows (-1 none), `next` the next frame's (-2 none).
//! * `added` (priorities): like `ptv_is` plus an integer `prio` column.
//!
//! liboptv writes `-1` as the header of a frame it could not read (an empty `rt_is`); such a
//! file parses as zero records here.

use std::path::Path;

use super::atomic::write_atomic;
use super::fast_table;
use super::fixed::{into_text, push_fixed_bytes, push_int_bytes};
use super::tokens::read_text;
use crate::error::{Error, Result};
use crate::vec3::Vec3;

/// One `rt_is` row: a 3D particle (world mm) and its target per camera.
#[derive(Debug, Clone, PartialEq)]
pub struct RtIsRecord {
    /// Position, world mm.
    pub pos: Vec3,
    /// Per camera: the target's `pnr`, or -1.
    pub p: Vec<i32>,
}

/// One `ptv_is` / `added` row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkRecord {
    /// Row of the linked particle in the previous frame, or -1.
    pub prev: i32,
    /// Row of the linked particle in the next frame, or -2.
    pub next: i32,
    /// Position, world mm (as written: 3 decimals).
    pub pos: Vec3,
    /// Priority (`added` files only; 4 when read from a `ptv_is`).
    pub prio: i32,
}

/// `BASE.FRAME`, liboptv's result-file naming (`res/rt_is.10001`).
pub fn result_name(base: &str, frame: i32) -> String {
    format!("{base}.{frame}")
}

fn perr(path: &Path, line: usize, expected: &str, found: &str) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        line,
        expected: expected.to_string(),
        found: found.to_string(),
    }
}

/// Record lines of a result file: (1-based line number, fields).
type Rows<'a> = Vec<(usize, Vec<&'a str>)>;

/// Splits a result file into its header count and numbered record lines.
fn records<'a>(path: &Path, text: &'a str) -> Result<(i64, Rows<'a>)> {
    let mut it = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((i, head)) = it.next() else {
        return Err(perr(path, 1, "the number of records", "an empty file"));
    };
    let n: i64 = head.trim().parse().map_err(|_| {
        perr(
            path,
            i + 1,
            "the number of records (an integer)",
            head.trim(),
        )
    })?;
    let rows = it
        .map(|(i, l)| (i + 1, l.split_ascii_whitespace().collect()))
        .collect();
    Ok((n, rows))
}

fn int(path: &Path, line: usize, s: &str, what: &str) -> Result<i32> {
    s.parse()
        .map_err(|_| perr(path, line, &format!("{what} (an integer)"), s))
}

fn float(path: &Path, line: usize, s: &str, what: &str) -> Result<f64> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(perr(
            path,
            line,
            &format!("{what} (a finite number, mm)"),
            s,
        )),
    }
}

/// Parses `rt_is` content. Like liboptv, records are read to the end of the file (the header
/// count is checked: a file whose header promises more records than it holds is an error,
/// except the `-1` / `0` headers of empty frames).
pub fn parse_rt_is(path: &Path, text: &str) -> Result<Vec<RtIsRecord>> {
    parse_rt_is_rows(path, text, |pos, p| RtIsRecord { pos, p: p.to_vec() })
}

/// [`parse_rt_is`] with each record handed to `row` as its position (world mm) and camera
/// columns (`pnr` or -1), in file order; the results collected. The same records and
/// errors as [`parse_rt_is`], without a `Vec` per record for callers that keep other
/// types (the tracker's particles).
pub fn parse_rt_is_rows<T>(
    path: &Path,
    text: &str,
    mut row: impl FnMut(Vec3, &[i32]) -> T,
) -> Result<Vec<T>> {
    match fast_rt_is(text, &mut row) {
        Some(r) => Ok(r),
        None => Ok(general_rt_is(path, text)?
            .iter()
            .map(|r| row(r.pos, &r.p))
            .collect()),
    }
}

/// [`parse_rt_is`] for any content, with the error messages.
fn general_rt_is(path: &Path, text: &str) -> Result<Vec<RtIsRecord>> {
    let (n, rows) = records(path, text)?;
    let mut out = Vec::with_capacity(rows.len());
    for (line, f) in rows {
        if f.len() < 5 {
            return Err(perr(
                path,
                line,
                "nr x y z and at least one camera column",
                &f.join(" "),
            ));
        }
        int(path, line, f[0], "nr")?;
        let pos = [
            float(path, line, f[1], "x")?,
            float(path, line, f[2], "y")?,
            float(path, line, f[3], "z")?,
        ];
        let p = f[4..]
            .iter()
            .map(|s| int(path, line, s, "target index"))
            .collect::<Result<Vec<_>>>()?;
        out.push(RtIsRecord { pos, p });
    }
    if n > 0 && (out.len() as i64) < n {
        return Err(perr(
            path,
            text.lines().count() + 1,
            &format!("{n} records as the header says"),
            &format!("{} records", out.len()),
        ));
    }
    Ok(out)
}

/// The header of a result file for the fast readers: one plain integer alone on the
/// first non-empty line.
fn fast_header(lines: &mut fast_table::Lines<'_>) -> Option<i64> {
    let head = lines.next_row()??;
    if head.len != 1 {
        return None;
    }
    head.int(0).map(i64::from)
}

/// [`parse_rt_is`] for plain content (see [`fast_table`]): the same records, or `None`
/// (then the general reader decides, and reports any error).
fn fast_rt_is<T>(text: &str, row: &mut impl FnMut(Vec3, &[i32]) -> T) -> Option<Vec<T>> {
    let mut lines = fast_table::Lines::new(text);
    let n = fast_header(&mut lines)?;
    let mut out = Vec::with_capacity(text.len() / 48);
    let mut r = fast_table::Row::new();
    let mut p = [0i32; fast_table::MAX_FIELDS];
    while lines.fill(&mut r)? {
        if r.len < 5 || r.len > fast_table::MAX_FIELDS {
            return None;
        }
        r.int(0)?;
        let pos = [r.float(1)?, r.float(2)?, r.float(3)?];
        for i in 4..r.len {
            p[i - 4] = r.int(i)?;
        }
        out.push(row(pos, &p[..r.len - 4]));
    }
    if n > 0 && (out.len() as i64) < n {
        return None;
    }
    Some(out)
}

/// [`parse_links`] for plain content (see [`fast_table`]): the same records, or `None`.
fn fast_links(text: &str, with_prio: bool) -> Option<Vec<LinkRecord>> {
    let mut lines = fast_table::Lines::new(text);
    fast_header(&mut lines)?;
    let need = if with_prio { 6 } else { 5 };
    let mut out = Vec::with_capacity(text.len() / 40);
    let mut r = fast_table::Row::new();
    while lines.fill(&mut r)? {
        if r.len < need {
            return None;
        }
        out.push(LinkRecord {
            prev: r.int(0)?,
            next: r.int(1)?,
            pos: [r.float(2)?, r.float(3)?, r.float(4)?],
            prio: if with_prio { r.int(5)? } else { 4 },
        });
    }
    Some(out)
}

/// Reads an `rt_is` file.
pub fn read_rt_is(path: &Path) -> Result<Vec<RtIsRecord>> {
    parse_rt_is(path, &read_text(path)?)
}

/// Formats `rt_is` as liboptv writes it (at least 4 camera columns, padded with -1).
pub fn format_rt_is(recs: &[RtIsRecord]) -> String {
    format_rt_is_rows(recs.iter().map(|r| (r.pos, &r.p[..])))
}

/// [`format_rt_is`] of rows given as position (world mm) and camera columns: the same
/// text, without building [`RtIsRecord`]s.
pub fn format_rt_is_rows<'a>(rows: impl ExactSizeIterator<Item = (Vec3, &'a [i32])>) -> String {
    let mut s = Vec::with_capacity(16 + 50 * rows.len());
    s.extend_from_slice(format!("{}\n", rows.len()).as_bytes());
    for (i, (pos, p)) in rows.enumerate() {
        // "{:4} {:9.3} {:9.3} {:9.3}" then " {:4}" per camera
        push_int_bytes(&mut s, i as i64 + 1, 4);
        for x in pos {
            s.push(b' ');
            push_fixed_bytes(&mut s, x, 9, 3);
        }
        let ncol = p.len().max(4);
        for c in 0..ncol {
            s.push(b' ');
            push_int_bytes(&mut s, p.get(c).copied().unwrap_or(-1).into(), 4);
        }
        s.push(b'\n');
    }
    into_text(s)
}

/// Writes an `rt_is` file atomically.
pub fn write_rt_is(path: &Path, recs: &[RtIsRecord]) -> Result<()> {
    write_atomic(path, format_rt_is(recs).as_bytes())
}

/// Parses `ptv_is` (`with_prio == false`) or `added` (`with_prio == true`) content.
pub fn parse_links(path: &Path, text: &str, with_prio: bool) -> Result<Vec<LinkRecord>> {
    match fast_links(text, with_prio) {
        Some(r) => Ok(r),
        None => general_links(path, text, with_prio),
    }
}

/// [`parse_links`] for any content, with the error messages.
fn general_links(path: &Path, text: &str, with_prio: bool) -> Result<Vec<LinkRecord>> {
    let (_, rows) = records(path, text)?;
    let need = if with_prio { 6 } else { 5 };
    rows.into_iter()
        .map(|(line, f)| {
            if f.len() < need {
                let what = if with_prio {
                    "prev next x y z prio"
                } else {
                    "prev next x y z"
                };
                return Err(perr(path, line, what, &f.join(" ")));
            }
            Ok(LinkRecord {
                prev: int(path, line, f[0], "prev")?,
                next: int(path, line, f[1], "next")?,
                pos: [
                    float(path, line, f[2], "x")?,
                    float(path, line, f[3], "y")?,
                    float(path, line, f[4], "z")?,
                ],
                prio: if with_prio {
                    int(path, line, f[5], "prio")?
                } else {
                    4
                },
            })
        })
        .collect()
}

/// Formats `ptv_is` (`with_prio == false`) or `added` content as liboptv writes it.
/// `header` is normally the record count; liboptv writes `-1` for an unreadable frame.
pub fn format_links(header: i64, recs: &[LinkRecord], with_prio: bool) -> String {
    let mut s = Vec::with_capacity(16 + 50 * recs.len());
    s.extend_from_slice(format!("{header}\n").as_bytes());
    for r in recs {
        // "{:4} {:4} {:10.3} {:10.3} {:10.3}" [" {prio}"]
        push_int_bytes(&mut s, r.prev.into(), 4);
        s.push(b' ');
        push_int_bytes(&mut s, r.next.into(), 4);
        for x in r.pos {
            s.push(b' ');
            push_fixed_bytes(&mut s, x, 10, 3);
        }
        if with_prio {
            s.push(b' ');
            push_int_bytes(&mut s, r.prio.into(), 0);
        }
        s.push(b'\n');
    }
    into_text(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fast reader's records (None where the general reader decides).
    fn fast_records(text: &str) -> Option<Vec<RtIsRecord>> {
        fast_rt_is(text, &mut |pos, p: &[i32]| RtIsRecord {
            pos,
            p: p.to_vec(),
        })
    }

    // First rows of liboptv/tests/testing_fodder/rt_is.818 and ptv_is.818 (spec §4.5-4.7).
    const RT: &str = "2\n   1     9.170   -20.365    20.781   57   74   32   49\n   2     6.526   -22.297    34.317  106  123   18   44\n";

    #[test]
    fn rt_is_round_trip_byte_exact() {
        let r = parse_rt_is(Path::new("rt_is.818"), RT).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[1].p, vec![106, 123, 18, 44]);
        assert_eq!(format_rt_is(&r), RT);
    }

    #[test]
    fn three_cameras_are_padded_and_negative_zero_kept() {
        let r = vec![RtIsRecord {
            pos: [-0.0001, 1.0005, 2.5e-4],
            p: vec![1, -1, 3],
        }];
        assert_eq!(
            format_rt_is(&r),
            "1\n   1    -0.000     1.000     0.000    1   -1    3   -1\n"
        );
    }

    #[test]
    fn links_round_trip() {
        let text = "1\n  -1   -2     -7.011    -21.501     12.349\n";
        let l = parse_links(Path::new("ptv_is.818"), text, false).unwrap();
        assert_eq!(l[0].next, -2);
        assert_eq!(format_links(1, &l, false), text);
        let added = "1\n   1   -2     30.712    -24.193     -2.844 0\n";
        let a = parse_links(Path::new("added.818"), added, true).unwrap();
        assert_eq!(a[0].prio, 0);
        assert_eq!(format_links(1, &a, true), added);
    }

    #[test]
    fn fast_readers_equal_the_general_ones_on_test_cavity() {
        let refd =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity/reference_liboptv");
        for dir in ["sequence", "forward", "backward"] {
            for f in 10000..=10004 {
                let p = refd.join(dir).join(format!("rt_is.{f}"));
                let text = std::fs::read_to_string(&p).unwrap();
                let fast = fast_records(&text).expect("plain content takes the fast path");
                assert_eq!(fast, general_rt_is(&p, &text).unwrap(), "{}", p.display());
                if dir == "sequence" {
                    continue;
                }
                for (kind, prio) in [("ptv_is", false), ("added", true)] {
                    let p = refd.join(dir).join(format!("{kind}.{f}"));
                    let text = std::fs::read_to_string(&p).unwrap();
                    let fast = fast_links(&text, prio).expect("plain content: fast path");
                    assert_eq!(fast, general_links(&p, &text, prio).unwrap());
                }
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn fast_readers_equal_the_general_ones_or_decline(
            text in crate::formats::fast_table::gen::table(3..10)
        ) {
            let p = Path::new("r");
            if let Some(fast) = fast_records(&text) {
                proptest::prop_assert_eq!(Some(fast), general_rt_is(p, &text).ok());
            }
            for prio in [false, true] {
                if let Some(fast) = fast_links(&text, prio) {
                    proptest::prop_assert_eq!(Some(fast), general_links(p, &text, prio).ok());
                }
            }
        }

        #[test]
        fn fast_readers_take_plain_tables(
            rt in crate::formats::fast_table::gen::plain_table("ifffiiii"),
            ptv in crate::formats::fast_table::gen::plain_table("iifff"),
            added in crate::formats::fast_table::gen::plain_table("iifffi"),
        ) {
            let p = Path::new("r");
            let fast = fast_records(&rt);
            proptest::prop_assert!(fast.is_some());
            proptest::prop_assert_eq!(fast, general_rt_is(p, &rt).ok());
            let fast = fast_links(&ptv, false);
            proptest::prop_assert!(fast.is_some());
            proptest::prop_assert_eq!(fast, general_links(p, &ptv, false).ok());
            let fast = fast_links(&added, true);
            proptest::prop_assert!(fast.is_some());
            proptest::prop_assert_eq!(fast, general_links(p, &added, true).ok());
        }
    }

    #[test]
    fn empty_frame_headers_parse_as_no_records() {
        assert!(parse_rt_is(Path::new("r"), "0\n").unwrap().is_empty());
        assert!(parse_rt_is(Path::new("r"), "-1\n").unwrap().is_empty());
        assert!(parse_rt_is(Path::new("r"), "3\n   1 1 2 3 4 5 6 7\n").is_err());
    }
}
