//! Dense seeding over an experiment folder: the image reading and the result files of IPR
//! ([`crate::ipr`]) and Shake-The-Box ([`crate::stb`]), shared by `openptv ipr` /
//! `openptv stb` and the Python package (`openptv.ipr`, `openptv.stb`).
//!
//! Files written (in the output folder):
//! * `rt_is.FRAME`: the particles (world mm; every camera column -1, IPR does not use
//!   `_targets`);
//! * STB only: `ptv_is.FRAME` (the same rows with liboptv's prev/next links, -1 / -2 =
//!   none), `trajectories.csv` (`track,frame,x,y,z`, world mm, 4 decimals, one line per
//!   track point) and `stb_frames.csv` (per frame of the forward pass what it did, wall
//!   seconds, the rows written and the shift tolerance's half axes in mm).

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::formats::atomic::write_atomic;
use crate::formats::experiment::Experiment;
use crate::formats::image::{read_image_sized, Image};
use crate::formats::results::{format_links, result_name, write_rt_is, LinkRecord, RtIsRecord};
use crate::ipr::IprParticle;
use crate::stb::{frame_rows, StbResult};

/// One camera image as grey values (`imx * imy`, row-major) and the sensor's largest
/// value (255 for 8-bit, 65535 for 16-bit images); the size is checked against `ptv.par`.
pub fn read_grey(path: &Path, imx: usize, imy: usize) -> Result<(Vec<f32>, f32)> {
    Ok(match read_image_sized(path, imx, imy)? {
        Image::U8(g) => (g.data().iter().map(|&v| f32::from(v)).collect(), 255.0),
        Image::U16(g) => (g.data().iter().map(|&v| f32::from(v)).collect(), 65535.0),
    })
}

/// Every camera's image of `frame` (`sequence.par`'s names) and the largest sensor value
/// of the images.
pub fn read_frame(exp: &Experiment, frame: i32) -> Result<(Vec<Vec<f32>>, f32)> {
    let (imx, imy) = (exp.control.imx, exp.control.imy);
    let mut sat: f32 = 0.0;
    let mut images = Vec::with_capacity(exp.cals.len());
    for cam in 0..exp.cals.len() {
        let (px, s) = read_grey(&exp.image_path(cam, frame), imx, imy)?;
        sat = sat.max(s);
        images.push(px);
    }
    Ok((images, sat))
}

/// The frames `first..=last` ([`read_frame`] each), indexed `[frame - first][camera]`, and
/// the largest sensor value.
pub fn read_frames(exp: &Experiment, first: i32, last: i32) -> Result<(Vec<Vec<Vec<f32>>>, f32)> {
    if last < first {
        return Err(Error::invalid(
            "frames",
            format!("last frame {last} is before first frame {first}"),
        ));
    }
    let mut sat: f32 = 0.0;
    let mut frames = Vec::with_capacity((last - first + 1) as usize);
    for frame in first..=last {
        let (images, s) = read_frame(exp, frame)?;
        sat = sat.max(s);
        frames.push(images);
    }
    Ok((frames, sat))
}

/// `rt_is` rows of positions (world mm) without camera targets: the camera columns
/// (liboptv writes at least 4) are -1.
fn rt_is_rows(positions: impl Iterator<Item = [f64; 3]>, ncams: usize) -> Vec<RtIsRecord> {
    positions
        .map(|pos| RtIsRecord {
            pos,
            p: vec![-1; ncams.max(4)],
        })
        .collect()
}

/// Writes `out/rt_is.FRAME` with the particles' positions (camera columns -1).
pub fn write_ipr_frame(
    out: &Path,
    frame: i32,
    particles: &[IprParticle],
    ncams: usize,
) -> Result<()> {
    let recs = rt_is_rows(particles.iter().map(|p| p.pos), ncams);
    write_rt_is(&out.join(result_name("rt_is", frame)), &recs)
}

/// Writes STB's result files (module documentation) for a run over `nframes` frames whose
/// first frame number is `first`. Returns the rows written per frame.
pub fn write_stb(
    out: &Path,
    first: i32,
    nframes: usize,
    ncams: usize,
    res: &StbResult,
) -> Result<Vec<usize>> {
    let rows = frame_rows(&res.tracks, nframes);
    for (k, r) in rows.iter().enumerate() {
        let frame = first + k as i32;
        let recs = rt_is_rows(r.iter().map(|x| x.pos), ncams);
        write_rt_is(&out.join(result_name("rt_is", frame)), &recs)?;
        let links: Vec<LinkRecord> = r
            .iter()
            .map(|x| LinkRecord {
                prev: x.prev,
                next: x.next,
                pos: x.pos,
                prio: 4,
            })
            .collect();
        write_atomic(
            &out.join(result_name("ptv_is", frame)),
            format_links(links.len() as i64, &links, false).as_bytes(),
        )?;
    }
    let mut csv = String::from("track,frame,x,y,z\n");
    for (i, tr) in res.tracks.iter().enumerate() {
        for (j, p) in tr.particles.iter().enumerate() {
            let _ = writeln!(
                csv,
                "{i},{},{:.4},{:.4},{:.4}",
                first + (tr.start + j) as i32,
                p.pos[0],
                p.pos[1],
                p.pos[2]
            );
        }
    }
    write_atomic(&out.join("trajectories.csv"), csv.as_bytes())?;
    let mut fcsv = String::from(
        "frame,predicted,lost,new_particles,linked,started,tracked,full_ipr,shake_s,ipr_s,wall_s,output,tol_x_mm,tol_y_mm,tol_z_mm\n",
    );
    for s in &res.frames {
        let frame = first + s.frame as i32;
        let _ = writeln!(
            fcsv,
            "{frame},{},{},{},{},{},{},{},{:.3},{:.3},{:.3},{},{:.4},{:.4},{:.4}",
            s.predicted,
            s.lost,
            s.new_particles,
            s.linked,
            s.started,
            s.tracked,
            u8::from(s.full_ipr),
            s.shake_s,
            s.ipr_s,
            s.wall_s,
            rows.get(s.frame).map_or(0, Vec::len),
            s.shift_tol_mm[0],
            s.shift_tol_mm[1],
            s.shift_tol_mm[2]
        );
    }
    write_atomic(&out.join("stb_frames.csv"), fcsv.as_bytes())?;
    if !res.passes.is_empty() {
        let mut pcsv = String::from(
            "pass,frame,predicted,lost,new_particles,linked,started,tracked,ipr_s,wall_s\n",
        );
        for (p, pass) in res.passes.iter().enumerate() {
            for s in pass {
                let _ = writeln!(
                    pcsv,
                    "{},{},{},{},{},{},{},{},{:.3},{:.3}",
                    p + 2,
                    first + s.frame as i32,
                    s.predicted,
                    s.lost,
                    s.new_particles,
                    s.linked,
                    s.started,
                    s.tracked,
                    s.ipr_s,
                    s.wall_s
                );
            }
        }
        write_atomic(&out.join("stb_passes.csv"), pcsv.as_bytes())?;
    }
    Ok(rows.iter().map(Vec::len).collect())
}

/// Writes `stb_points.csv` (diagnostics): per output track point `track,frame,intensity,
/// width,amp_1..amp_N` (the shake's intensity and per-camera peak amplitudes, grey values
/// above the background, 0 where a camera does not see it; width relative to the
/// camera's sigma), tracks as in `trajectories.csv`.
pub fn write_stb_points(out: &Path, first: i32, ncams: usize, res: &StbResult) -> Result<()> {
    let mut csv = String::from("track,frame,intensity,width");
    for k in 1..=ncams {
        let _ = write!(csv, ",amp_{k}");
    }
    csv.push('\n');
    for (i, tr) in res.tracks.iter().enumerate() {
        for (j, p) in tr.particles.iter().enumerate() {
            let _ = write!(
                csv,
                "{i},{},{:.2},{:.3}",
                first + (tr.start + j) as i32,
                p.intensity,
                p.width
            );
            for k in 0..ncams {
                let _ = write!(csv, ",{:.2}", p.amp.get(k).copied().unwrap_or(0.0));
            }
            csv.push('\n');
        }
    }
    write_atomic(&out.join("stb_points.csv"), csv.as_bytes())
}
