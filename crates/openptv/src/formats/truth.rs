//! Ground-truth files of synthetic experiments (`truth/truth.FRAME`, unpadded frame), one
//! per frame (see `docs/formats.md`, section "ground truth"):
//!
//! ```text
//! N
//! id x y z x_1 y_1 x_2 y_2 ... x_K y_K
//! ```
//!
//! `N` rows follow the count line; `id` is the particle's identity (a non-negative
//! integer, the same in every frame), `x y z` its position (world mm, 6 decimals), then for
//! each of the experiment's `K` cameras its projected position (pixels, 4 decimals; it may
//! lie outside the image). Every row has the same number of columns.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::atomic::write_atomic;
use super::tokens::read_text;
use crate::error::{Error, Result};
use crate::synth::TruthParticle;

/// `DIR/truth.FRAME`.
pub fn truth_path(dir: &Path, frame: i32) -> PathBuf {
    dir.join(format!("truth.{frame}"))
}

/// Formats a truth file.
pub fn format_truth(particles: &[TruthParticle]) -> String {
    let mut s = String::with_capacity(16 + 80 * particles.len());
    let _ = writeln!(s, "{}", particles.len());
    for p in particles {
        let _ = write!(
            s,
            "{} {:.6} {:.6} {:.6}",
            p.id, p.pos[0], p.pos[1], p.pos[2]
        );
        for [x, y] in &p.pix {
            let _ = write!(s, " {x:.4} {y:.4}");
        }
        s.push('\n');
    }
    s
}

/// Writes a truth file atomically.
pub fn write_truth(path: &Path, particles: &[TruthParticle]) -> Result<()> {
    write_atomic(path, format_truth(particles).as_bytes())
}

fn perr(path: &Path, line: usize, expected: impl Into<String>, found: impl Into<String>) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        line,
        expected: expected.into(),
        found: found.into(),
    }
}

/// Parses truth-file content.
pub fn parse_truth(path: &Path, text: &str) -> Result<Vec<TruthParticle>> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((i, head)) = lines.next() else {
        return Err(perr(path, 1, "the number of particles", "an empty file"));
    };
    let n: usize = head.trim().parse().map_err(|_| {
        perr(
            path,
            i + 1,
            "the number of particles (an integer >= 0)",
            head.trim(),
        )
    })?;
    // At most one particle per line: a count larger than the file must not allocate.
    let mut out = Vec::with_capacity(n.min(text.len() / 8));
    let mut ncols = None;
    for (i, l) in lines {
        let line = i + 1;
        let f: Vec<&str> = l.split_ascii_whitespace().collect();
        if f.len() < 4 || f.len() % 2 != 0 {
            return Err(perr(
                path,
                line,
                "id x y z and an x y pixel pair per camera",
                l.trim(),
            ));
        }
        match ncols {
            None => ncols = Some(f.len()),
            Some(c) if c != f.len() => {
                return Err(perr(
                    path,
                    line,
                    format!("{c} columns like the first row"),
                    format!("{} columns", f.len()),
                ))
            }
            _ => {}
        }
        let id: u64 = f[0]
            .parse()
            .map_err(|_| perr(path, line, "particle id (an integer >= 0)", f[0]))?;
        let num = |s: &str, what: &str| -> Result<f64> {
            s.parse::<f64>()
                .map_err(|_| perr(path, line, format!("{what} (a number)"), s))
        };
        let pos = [
            num(f[1], "x, mm")?,
            num(f[2], "y, mm")?,
            num(f[3], "z, mm")?,
        ];
        if !pos.iter().all(|v| v.is_finite()) {
            return Err(perr(path, line, "a finite position (mm)", l.trim()));
        }
        let pix = f[4..]
            .chunks(2)
            .map(|c| Ok([num(c[0], "pixel x")?, num(c[1], "pixel y")?]))
            .collect::<Result<Vec<_>>>()?;
        out.push(TruthParticle { id, pos, pix });
    }
    if out.len() != n {
        return Err(perr(
            path,
            text.lines().count() + 1,
            format!("{n} particles as the first line says"),
            format!("{} rows", out.len()),
        ));
    }
    Ok(out)
}

/// Reads a truth file.
pub fn read_truth(path: &Path) -> Result<Vec<TruthParticle>> {
    parse_truth(path, &read_text(path)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let t = vec![
            TruthParticle {
                id: 0,
                pos: [1.25, -2.0, 3.0000006],
                pix: vec![[10.5, 20.25], [-3.0, 1023.999]],
            },
            TruthParticle {
                id: 17,
                pos: [0.0, 0.0, 0.0],
                pix: vec![[0.0, 0.0], [1.0, 2.0]],
            },
        ];
        let s = format_truth(&t);
        assert_eq!(
            s,
            "2\n0 1.250000 -2.000000 3.000001 10.5000 20.2500 -3.0000 1023.9990\n17 0.000000 0.000000 0.000000 0.0000 0.0000 1.0000 2.0000\n"
        );
        let back = parse_truth(Path::new("truth.1"), &s).unwrap();
        assert_eq!(back[1], t[1]);
        assert_eq!(back[0].pix, t[0].pix);
    }

    #[test]
    fn errors_name_the_line() {
        let p = Path::new("truth.5");
        let e = parse_truth(p, "2\n0 1 2 3 4 5\n1 1 2 3 4\n").unwrap_err();
        assert!(e.to_string().starts_with("truth.5:3:"), "{e}");
        let e = parse_truth(p, "2\n0 1 2 3 4 5\n").unwrap_err();
        assert!(e.to_string().contains("2 particles"), "{e}");
        let e = parse_truth(p, "1\n0 1 x 3 4 5\n").unwrap_err();
        assert!(e.to_string().contains("truth.5:2: expected y, mm"), "{e}");
        assert!(parse_truth(p, "").is_err());
    }
}
