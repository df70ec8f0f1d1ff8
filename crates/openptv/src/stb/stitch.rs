//! Tracks of a sequence run in overlapping chunks, stitched into one set of tracks.
//!
//! A long sequence is cut into chunks that overlap by a few frames; STB runs on each chunk
//! on its own ([`crate::pipeline::dense::run_dense_chunk`], e.g. on the workers of a
//! cluster). Between two consecutive chunks `k` and `k + 1` a **cut frame** `c` in their
//! overlap splits the sequence: frames up to `c` come from chunk `k`, the frames after it
//! from chunk `k + 1`. The cut is [`StitchOptions::end_margin`] frames before the end of
//! chunk `k` (but not before the first frame of chunk `k + 1`), so chunk `k + 1` has had
//! `overlap - end_margin - 1` frames to start its tracks (STB's start-up) and chunk `k`
//! still has frames after the cut to carry its tracks' fits.
//!
//! A track of chunk `k` alive at `c` and a track of chunk `k + 1` alive at `c` are the
//! same particle when their positions at `c` are closer than [`StitchOptions::tol_mm`]
//! and, where both tracks cover them, also at every other frame of the overlap up to
//! `c`; pairs are taken in order of increasing distance at `c`, each track at most once.
//! A matched pair becomes one track: chunk `k`'s points up to `c`, chunk `k + 1`'s after.
//! Unmatched tracks are cut at `c` (chunk `k`'s end there, chunk `k + 1`'s start after
//! it). Tracks shorter than [`StitchOptions::min_len`] after the cuts are dropped, as STB
//! drops them. With no overlap (`c` = the last frame of chunk `k`) no track crosses a
//! cut.

use crate::error::{Error, Result};
use crate::stb::{FrameStats, StbResult, Track};
use crate::vec3::{norm, sub};

/// One chunk's STB result: frame indices of `result` count from the chunk's first frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Chunk {
    /// Index of the chunk's first frame in the whole sequence.
    pub offset: usize,
    /// Frames in the chunk.
    pub frames: usize,
    /// STB's result on the chunk.
    pub result: StbResult,
}

/// Options of [`stitch`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StitchOptions {
    /// Largest distance between the two chunks' positions of one particle in a frame of
    /// their overlap, world mm.
    pub tol_mm: f64,
    /// Frames of a chunk after the cut frame (clamped to the overlap): 0 cuts at the
    /// chunk's last frame.
    pub end_margin: usize,
    /// Tracks shorter than this after the cuts are dropped.
    pub min_len: usize,
}

/// What [`stitch`] did at one cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CutReport {
    /// The cut frame's index in the sequence: the last frame taken from the earlier chunk.
    pub frame: usize,
    /// Tracks of the earlier chunk alive at the cut.
    pub alive_before: usize,
    /// Tracks of the later chunk alive at the cut frame.
    pub alive_after: usize,
    /// Pairs joined into one track.
    pub joined: usize,
}

/// Checks that the chunks cover `0..nframes` in order, each overlapping or touching the
/// next one, every result's tracks within its chunk.
fn check_chunks(chunks: &[Chunk], nframes: usize) -> Result<()> {
    let bad = |m: String| Err(Error::invalid("chunks", m));
    let Some(first) = chunks.first() else {
        return bad("no chunks".into());
    };
    if first.offset != 0 {
        return bad(format!(
            "the first chunk starts at frame index {}, not 0",
            first.offset
        ));
    }
    for (k, c) in chunks.iter().enumerate() {
        if c.frames == 0 {
            return bad(format!("chunk {k} has no frames"));
        }
        if let Some(t) = c.result.tracks.iter().find(|t| t.end() >= c.frames) {
            return bad(format!(
                "chunk {k} ({} frames) holds a track ending at frame index {}",
                c.frames,
                t.end()
            ));
        }
        if let Some(n) = chunks.get(k + 1) {
            if n.offset <= c.offset || n.offset > c.offset + c.frames {
                return bad(format!(
                    "chunk {} starts at frame index {}, not after chunk {k}'s start {} and within or right after its frames",
                    k + 1,
                    n.offset,
                    c.offset
                ));
            }
        }
    }
    let last = &chunks[chunks.len() - 1];
    if last.offset + last.frames != nframes {
        return bad(format!(
            "the chunks end at frame index {}, the sequence has {nframes} frames",
            last.offset + last.frames
        ));
    }
    Ok(())
}

/// `t` cut to the sequence frames `lo..=hi` (`offset`: the chunk's first frame).
fn clip(t: &Track, offset: usize, lo: usize, hi: usize) -> Option<Track> {
    let (s, e) = (offset + t.start, offset + t.end());
    let (a, b) = (s.max(lo), e.min(hi));
    (a <= b && !t.particles.is_empty()).then(|| Track {
        start: a,
        particles: t.particles[a - s..=b - s].to_vec(),
        active: false,
    })
}

/// Stats of a chunk's frames within `lo..=hi`, frame indices in the sequence.
fn clip_stats(stats: &[FrameStats], offset: usize, lo: usize, hi: usize) -> Vec<FrameStats> {
    stats
        .iter()
        .filter(|s| (lo..=hi).contains(&(offset + s.frame)))
        .map(|s| FrameStats {
            frame: offset + s.frame,
            ..s.clone()
        })
        .collect()
}

/// Stitches the chunks' tracks into one result over `nframes` frames (module
/// documentation). The result's frame statistics are each frame's from the chunk it
/// was taken from (later passes' likewise; the backward pass's are not kept); its
/// tracks are ordered by start frame, then by chunk and order within the chunk.
pub fn stitch(
    chunks: &[Chunk],
    nframes: usize,
    opts: &StitchOptions,
) -> Result<(StbResult, Vec<CutReport>)> {
    check_chunks(chunks, nframes)?;
    if !(opts.tol_mm > 0.0 && opts.tol_mm.is_finite()) {
        return Err(Error::invalid(
            "tol_mm",
            "must be a positive distance in mm",
        ));
    }
    // Cut frames: cuts[k] = the last frame taken from chunk k.
    let cuts: Vec<usize> = (0..chunks.len())
        .map(|k| {
            let end = chunks[k].offset + chunks[k].frames - 1;
            match chunks.get(k + 1) {
                Some(n) => end.saturating_sub(opts.end_margin).max(n.offset).min(end),
                None => end,
            }
        })
        .collect();
    let mut out: Vec<Track> = Vec::new();
    // Per track of the previous chunk alive at its cut: (its index there, the output track).
    let mut open: Vec<(usize, usize)> = Vec::new();
    let mut reports = Vec::new();
    let mut frames = Vec::new();
    let npasses = chunks
        .iter()
        .map(|c| c.result.passes.len())
        .max()
        .unwrap_or(0);
    let mut passes: Vec<Vec<FrameStats>> = vec![Vec::new(); npasses];
    for (k, c) in chunks.iter().enumerate() {
        let lo = if k == 0 { 0 } else { cuts[k - 1] + 1 };
        let hi = cuts[k];
        frames.extend(clip_stats(&c.result.frames, c.offset, lo, hi));
        for (p, pass) in c.result.passes.iter().enumerate() {
            passes[p].extend(clip_stats(pass, c.offset, lo, hi));
        }
        // Joins with the previous chunk's tracks alive at its cut.
        let mut joined_to: Vec<Option<usize>> = vec![None; c.result.tracks.len()];
        if k > 0 {
            let prev = &chunks[k - 1];
            let cut = cuts[k - 1];
            let overlap_lo = c.offset;
            let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
            let mut alive_after = 0;
            for (j, b) in c.result.tracks.iter().enumerate() {
                let Some(pb) = cut.checked_sub(c.offset).and_then(|t| b.at(t)) else {
                    continue;
                };
                alive_after += 1;
                for (slot, &(i, _)) in open.iter().enumerate() {
                    let a = &prev.result.tracks[i];
                    let Some(pa) = a.at(cut - prev.offset) else {
                        continue;
                    };
                    let d = norm(sub(pa.pos, pb.pos));
                    if d > opts.tol_mm {
                        continue;
                    }
                    let agree = (overlap_lo..cut).all(|f| {
                        match (a.at(f - prev.offset), b.at(f - c.offset)) {
                            (Some(x), Some(y)) => norm(sub(x.pos, y.pos)) <= opts.tol_mm,
                            _ => true,
                        }
                    });
                    if agree {
                        pairs.push((d, slot, j));
                    }
                }
            }
            pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
            let mut used_open = vec![false; open.len()];
            let mut joined = 0;
            for (_, slot, j) in pairs {
                if used_open[slot] || joined_to[j].is_some() {
                    continue;
                }
                used_open[slot] = true;
                joined_to[j] = Some(open[slot].1);
                joined += 1;
            }
            reports.push(CutReport {
                frame: cut,
                alive_before: open.len(),
                alive_after,
                joined,
            });
        }
        let mut next_open = Vec::new();
        for (j, t) in c.result.tracks.iter().enumerate() {
            let piece = clip(t, c.offset, lo, hi);
            let idx = match (joined_to[j], piece) {
                (Some(o), Some(p)) => {
                    out[o].particles.extend(p.particles);
                    Some(o)
                }
                (Some(o), None) => Some(o),
                (None, Some(p)) => {
                    out.push(p);
                    Some(out.len() - 1)
                }
                (None, None) => None,
            };
            // Alive at this chunk's cut: a candidate for the next chunk.
            if let Some(o) = idx {
                if k + 1 < chunks.len() && t.at(hi - c.offset).is_some() {
                    next_open.push((j, o));
                }
            }
        }
        open = next_open;
    }
    let mut tracks: Vec<Track> = out
        .into_iter()
        .filter(|t| t.len() >= opts.min_len)
        .collect();
    tracks.sort_by_key(|t| t.start);
    Ok((
        StbResult {
            tracks,
            frames,
            passes,
            backward: Vec::new(),
        },
        reports,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ipr::IprParticle;

    fn particle(pos: [f64; 3]) -> IprParticle {
        IprParticle {
            pos,
            pix: Vec::new(),
            amp: Vec::new(),
            intensity: 1.0,
            width: 1.0,
        }
    }

    /// A straight track along x from `x0` (1 mm per frame), chunk frames `start..start+len`.
    fn line(start: usize, len: usize, x0: f64, y: f64, jitter: f64) -> Track {
        Track {
            start,
            particles: (0..len)
                .map(|i| particle([x0 + (start + i) as f64 + jitter, y, 0.0]))
                .collect(),
            active: false,
        }
    }

    fn stats(n: usize) -> Vec<FrameStats> {
        (0..n)
            .map(|frame| FrameStats {
                frame,
                predicted: 0,
                lost: 0,
                new_particles: 0,
                linked: 0,
                started: 0,
                tracked: 0,
                full_ipr: false,
                shake_s: 0.0,
                ipr_s: 0.0,
                wall_s: 0.0,
                shift_tol_mm: [0.0; 3],
            })
            .collect()
    }

    fn chunk(offset: usize, frames: usize, tracks: Vec<Track>) -> Chunk {
        Chunk {
            offset,
            frames,
            result: StbResult {
                tracks,
                frames: stats(frames),
                passes: Vec::new(),
                backward: Vec::new(),
            },
        }
    }

    const OPTS: StitchOptions = StitchOptions {
        tol_mm: 0.1,
        end_margin: 1,
        min_len: 4,
    };

    #[test]
    fn a_particle_seen_by_two_chunks_becomes_one_track() {
        // Sequence of 20 frames: chunk 0 = 0..12, chunk 1 = 8..20 (overlap 4, cut at 10).
        // Particle A (y = 0) crosses the whole sequence; chunk 1 starts its track at its
        // frame 2 (sequence 10) with positions 0.01 mm off. Particle B (y = 5) lives in
        // chunk 0 only up to sequence frame 6.
        let c0 = chunk(
            0,
            12,
            vec![line(0, 12, 0.0, 0.0, 0.0), line(0, 7, 0.0, 5.0, 0.0)],
        );
        let c1 = chunk(8, 12, vec![line(2, 10, 8.0, 0.0, 0.01)]);
        let (r, cuts) = stitch(&[c0, c1], 20, &OPTS).unwrap();
        assert_eq!(cuts.len(), 1);
        assert_eq!(cuts[0].frame, 10);
        assert_eq!(cuts[0].joined, 1);
        assert_eq!(r.tracks.len(), 2);
        let a = r
            .tracks
            .iter()
            .find(|t| t.particles[0].pos[1] == 0.0)
            .unwrap();
        assert_eq!((a.start, a.len()), (0, 20));
        // Chunk 0's positions up to the cut, chunk 1's after.
        assert_eq!(a.particles[10].pos[0], 10.0);
        assert!((a.particles[11].pos[0] - 11.01).abs() < 1e-12);
        // One stats entry per frame, from the chunk each frame was taken from.
        assert_eq!(
            r.frames.iter().map(|s| s.frame).collect::<Vec<_>>(),
            (0..20).collect::<Vec<_>>()
        );
    }

    #[test]
    fn distant_tracks_and_disagreeing_overlaps_are_not_joined() {
        // Chunk 1's track is 0.5 mm off at the cut: no join, both cut there.
        let c0 = chunk(0, 12, vec![line(0, 12, 0.0, 0.0, 0.0)]);
        let c1 = chunk(8, 12, vec![line(0, 12, 8.0, 0.5, 0.0)]);
        let (r, cuts) = stitch(&[c0.clone(), c1], 20, &OPTS).unwrap();
        assert_eq!(cuts[0].joined, 0);
        assert_eq!(
            r.tracks
                .iter()
                .map(|t| (t.start, t.len()))
                .collect::<Vec<_>>(),
            vec![(0, 11), (11, 9)]
        );
        // Close at the cut but 1 mm off earlier in the overlap: a different particle.
        let mut b = line(0, 12, 8.0, 0.0, 0.0);
        b.particles[0].pos[1] = 1.0;
        let (_, cuts) = stitch(&[c0, chunk(8, 12, vec![b])], 20, &OPTS).unwrap();
        assert_eq!(cuts[0].joined, 0);
    }

    #[test]
    fn short_pieces_dropped_and_bad_chunks_rejected() {
        // A track of chunk 0 starting 2 frames before the cut, unmatched: 2 points left.
        let c0 = chunk(0, 12, vec![line(9, 3, 0.0, 0.0, 0.0)]);
        let c1 = chunk(8, 12, Vec::new());
        let (r, _) = stitch(&[c0.clone(), c1.clone()], 20, &OPTS).unwrap();
        assert!(r.tracks.is_empty());
        // Gaps, wrong totals, no chunks.
        assert!(stitch(&[c0.clone(), chunk(13, 7, Vec::new())], 20, &OPTS).is_err());
        assert!(stitch(&[c0.clone(), c1.clone()], 21, &OPTS).is_err());
        assert!(stitch(&[], 0, &OPTS).is_err());
        assert!(stitch(&[c1], 12, &OPTS).is_err());
    }

    #[test]
    fn touching_chunks_cut_at_the_chunk_end() {
        let c0 = chunk(0, 10, vec![line(0, 10, 0.0, 0.0, 0.0)]);
        let c1 = chunk(10, 10, vec![line(0, 10, 10.0, 0.0, 0.0)]);
        let (r, cuts) = stitch(&[c0, c1], 20, &OPTS).unwrap();
        assert_eq!(cuts[0].frame, 9);
        assert_eq!(cuts[0].joined, 0);
        assert_eq!(r.tracks.len(), 2);
    }
}
