//! `openptv stb EXP_DIR`: Shake-The-Box tracking over an image sequence (dense seeding).
//!
//! Reads every frame's images (`sequence.par` names, 8 or 16 bit grey) of `--first`..
//! `--last`, runs `openptv::stb::run_stb` with the experiment's calibrations, `ptv.par` and
//! `criteria.par`, and writes into `--out` (default `EXP_DIR/res`):
//! * `rt_is.FRAME`: the particles of the output tracks (every camera column -1);
//! * `ptv_is.FRAME`: the same rows with prev/next links (liboptv's format; -1 / -2 for
//!   no link), so `openptv score` computes link precision and recall;
//! * `trajectories.csv`: `track,frame,x,y,z` (world mm), one line per track point;
//! * `stb_frames.csv`: per frame of the forward pass what it did and its wall time.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::bail;
use openptv::formats::atomic::write_atomic;
use openptv::formats::results::{format_links, result_name, write_rt_is, LinkRecord, RtIsRecord};
use openptv::stb::{frame_rows, run_stb_with, FrameStats, StbParams};

/// Arguments of `openptv stb`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (parameters/, cal/, images).
    pub exp_dir: PathBuf,
    /// First frame [default: sequence.par's].
    #[arg(long)]
    pub first: Option<i32>,
    /// Last frame [default: sequence.par's].
    #[arg(long)]
    pub last: Option<i32>,
    /// Output folder [default: EXP_DIR/res].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Gaussian sigma of the particle images, pixels (all cameras).
    #[arg(long, default_value_t = 1.2)]
    pub sigma: f64,
    /// 2D peak threshold of IPR, grey values above the background.
    #[arg(long, default_value_t = 15.0)]
    pub threshold: f32,
    /// Search radius of the first link of a new track, object-space pixels (must exceed
    /// the largest displacement per frame).
    #[arg(long, default_value_t = 8.0)]
    pub search_px: f64,
    /// Link radius around a track's prediction, object-space pixels.
    #[arg(long, default_value_t = 2.0)]
    pub link_px: f64,
    /// Largest distance of a shaken prediction from the prediction, object-space pixels.
    #[arg(long, default_value_t = 2.0)]
    pub max_shift_px: f64,
    /// Points from which a track is predicted and shaken (shorter ones are linked to the
    /// new IPR particles).
    #[arg(long, default_value_t = 3)]
    pub long_len: usize,
    /// Shortest track written, frames.
    #[arg(long, default_value_t = 4)]
    pub min_len: usize,
    /// Skip the backward pass.
    #[arg(long)]
    pub no_backward: bool,
}

/// Camera image as grey values (f32) and the sensor's largest value.
fn read_grey(path: &std::path::Path, imx: usize, imy: usize) -> anyhow::Result<(Vec<f32>, f32)> {
    use openptv::formats::image::{read_image_sized, Image};
    Ok(match read_image_sized(path, imx, imy)? {
        Image::U8(g) => (g.data().iter().map(|&v| f32::from(v)).collect(), 255.0),
        Image::U16(g) => (g.data().iter().map(|&v| f32::from(v)).collect(), 65535.0),
    })
}

/// Runs `openptv stb`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let exp = crate::ctx::load_experiment(&args.exp_dir)?;
    let first = args.first.unwrap_or(exp.sequence.first);
    let last = args.last.unwrap_or(exp.sequence.last);
    if last < first {
        bail!("last frame {last} is before first frame {first}");
    }
    let out = args.out.clone().unwrap_or_else(|| exp.dir.join("res"));
    let (imx, imy) = (exp.control.imx, exp.control.imy);
    let mut prm = StbParams {
        search_px: args.search_px,
        link_px: args.link_px,
        max_shift_px: args.max_shift_px,
        min_len: args.min_len.max(1),
        long_len: args.long_len,
        backward: !args.no_backward,
        ..StbParams::default()
    };
    let mut sat = 255.0;
    let mut frames = Vec::new();
    for frame in first..=last {
        let mut images = Vec::with_capacity(exp.cals.len());
        for cam in 0..exp.cals.len() {
            let (px, s) = read_grey(&exp.image_path(cam, frame), imx, imy)?;
            sat = s;
            images.push(px);
        }
        frames.push(images);
    }
    for ipr in [&mut prm.ipr, &mut prm.residual_ipr] {
        ipr.sigma_px = vec![args.sigma];
        ipr.peak_threshold = args.threshold;
        ipr.saturation = sat;
    }
    let t0 = std::time::Instant::now();
    let quiet = crate::ctx::global().quiet;
    let progress = |s: &FrameStats| {
        if quiet {
            return;
        }
        eprintln!(
            "forward frame {}: {} predicted, {} lost, {} new, {} tracked, {} in {:.2} s",
            first + s.frame as i32,
            s.predicted,
            s.lost,
            s.new_particles,
            s.tracked,
            if s.full_ipr {
                "full IPR"
            } else {
                "residual IPR"
            },
            s.wall_s
        );
    };
    let res = run_stb_with(
        &frames,
        &exp.cals,
        &exp.control,
        &exp.volume,
        &prm,
        &progress,
    )?;
    let total = t0.elapsed().as_secs_f64();
    let rows = frame_rows(&res.tracks, frames.len());
    let ncols = exp.cals.len().max(4);
    for (k, r) in rows.iter().enumerate() {
        let frame = first + k as i32;
        let recs: Vec<RtIsRecord> = r
            .iter()
            .map(|x| RtIsRecord {
                pos: x.pos,
                p: vec![-1; ncols],
            })
            .collect();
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
        "frame,predicted,lost,new_particles,linked,started,tracked,full_ipr,shake_s,ipr_s,wall_s,output\n",
    );
    for s in &res.frames {
        let frame = first + s.frame as i32;
        let _ = writeln!(
            fcsv,
            "{frame},{},{},{},{},{},{},{},{:.3},{:.3},{:.3},{}",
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
            rows[s.frame].len()
        );
        if quiet {
            continue;
        }
        println!(
            "frame {frame}: {} predicted, {} lost, {} new, {} output, {} in {:.2} s",
            s.predicted,
            s.lost,
            s.new_particles,
            rows[s.frame].len(),
            if s.full_ipr {
                "full IPR"
            } else {
                "residual IPR"
            },
            s.wall_s
        );
    }
    write_atomic(&out.join("stb_frames.csv"), fcsv.as_bytes())?;
    let back: f64 = res.backward.iter().map(|b| b.wall_s).sum();
    let ext: usize = res.backward.iter().map(|b| b.extended).sum();
    let merged: usize = res.backward.iter().map(|b| b.merged).sum();
    if quiet {
        return Ok(());
    }
    println!(
        "stb: {} tracks over {} frames in {:.2} s (backward pass {:.2} s: {} points added, {} merges) -> {}",
        res.tracks.len(),
        frames.len(),
        total,
        back,
        ext,
        merged,
        out.display()
    );
    Ok(())
}
