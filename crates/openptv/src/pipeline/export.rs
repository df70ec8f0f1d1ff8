//! Trajectories of a tracked experiment: reads `ptv_is.FRAME` of a frame range from a result
//! folder and joins them ([`crate::trajectories::build_trajectories`]); the exports'
//! formats are in [`crate::formats::export`].

use std::path::Path;

use crate::error::{Error, Result};
use crate::formats::results::{parse_links, result_name};
use crate::formats::tokens::read_text;
use crate::trajectories::{build_trajectories, FrameLinks, Trajectory};

/// Reads `res_dir/ptv_is.FIRST ..= ptv_is.LAST` and builds their trajectories, keeping those
/// of at least `min_len` points (ids are not renumbered: they stay flowtracks' ids over the
/// whole range). An inconsistent link is reported naming both files and the 1-based lines.
pub fn load_trajectories(
    res_dir: &Path,
    first: i32,
    last: i32,
    min_len: usize,
) -> Result<Vec<Trajectory>> {
    if last < first {
        return Err(Error::invalid(
            "frame range",
            format!("first {first} is after last {last}"),
        ));
    }
    // Grown as the files are read: a range of a million frames without files fails at its
    // first missing file without allocating for all of them.
    let mut frames = Vec::new();
    for frame in first..=last {
        let path = res_dir.join(result_name("ptv_is", frame));
        let rows = parse_links(&path, &read_text(&path)?, false)?;
        frames.push(FrameLinks { frame, rows });
    }
    let trajs = build_trajectories(&frames).map_err(|e| match e {
        // The links name frames and 0-based rows; the row's line is row + 2 (after the count).
        Error::Invalid { message, .. } => Error::invalid(
            "ptv_is links",
            format!(
                "{message} (in {}; row r is line r + 2 of its ptv_is file)",
                res_dir.display()
            ),
        ),
        e => e,
    })?;
    Ok(trajs.into_iter().filter(|t| t.len() >= min_len).collect())
}
