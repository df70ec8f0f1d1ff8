//! `openptv score EXP_DIR`: a reconstruction and its tracks against the ground truth of a
//! synthetic experiment (`openptv synth`).
//!
//! Reads `truth/truth.FRAME` from EXP_DIR and, from the results folder (`EXP_DIR/res` or
//! `--results DIR`), `rt_is.FRAME` (required) and `ptv_is.FRAME` (links, when present), for
//! the frames of `sequence.par` or `--first`/`--last`.

use std::path::PathBuf;

use anyhow::Context;
use openptv::formats::atomic::write_atomic;
use openptv::formats::par::{read_control_par, read_sequence_par};
use openptv::formats::results::{parse_links, read_rt_is, result_name};
use openptv::formats::tokens::read_text;
use openptv::formats::truth::{read_truth, truth_path};
use openptv::score::{score, FrameInput, LinkFrame, DEFAULT_TOLERANCE_MM};

/// Arguments of `openptv score`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Synthetic experiment folder (holds `parameters/` and `truth/`).
    pub exp_dir: PathBuf,
    /// Folder with `rt_is.FRAME` and optionally `ptv_is.FRAME` [default: EXP_DIR/res].
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Matching tolerance between a reconstructed point and a true particle, mm.
    #[arg(long, default_value_t = DEFAULT_TOLERANCE_MM)]
    pub tol: f64,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Also write the scores as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `openptv score`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let exp = &args.exp_dir;
    let pdir = exp.join("parameters");
    let cpar = read_control_par(&pdir.join("ptv.par"))?;
    let seq = read_sequence_par(&pdir.join("sequence.par"), cpar.num_cams)?;
    let (first, last) = args.frames.resolve(&seq, &pdir)?;
    let res = args.results.clone().unwrap_or_else(|| exp.join("res"));
    let tdir = exp.join("truth");
    let mut truth = Vec::new();
    let mut points = Vec::new();
    let mut links = Vec::new();
    for frame in first..=last {
        truth.push(read_truth(&truth_path(&tdir, frame)).context("reading the ground truth")?);
        let rt = read_rt_is(&res.join(result_name("rt_is", frame)))?;
        points.push(rt.iter().map(|r| r.pos).collect::<Vec<_>>());
        let ptv = res.join(result_name("ptv_is", frame));
        links.push(if ptv.exists() {
            let l = parse_links(&ptv, &read_text(&ptv)?, false)?;
            Some(LinkFrame {
                pos: l.iter().map(|r| r.pos).collect(),
                prev: l.iter().map(|r| r.prev).collect(),
                next: l.iter().map(|r| r.next).collect(),
            })
        } else {
            None
        });
    }
    let inputs: Vec<FrameInput> = (0..truth.len())
        .map(|k| FrameInput {
            frame: first + k as i32,
            truth: &truth[k],
            points: &points[k],
            links: links[k].as_ref(),
        })
        .collect();
    let s = score(&inputs, args.tol)?;
    println!(
        "scored frames {first}..{last} of {} against {} (tolerance {} mm)",
        exp.display(),
        res.display(),
        s.tolerance_mm
    );
    println!(
        "3D positions: truth {}, points {}, matched {}",
        s.truth, s.points, s.matched
    );
    println!(
        "  recall {:.4}  ghost fraction {:.4}  RMS error {:.4} mm (x {:.4}, y {:.4}, z {:.4})",
        s.recall, s.ghost_fraction, s.rms_mm, s.rms_xyz_mm[0], s.rms_xyz_mm[1], s.rms_xyz_mm[2]
    );
    match &s.links {
        Some(l) => {
            println!(
                "links ({} frame pairs): links {}, correct {}, true {}",
                l.frame_pairs, l.links, l.correct, l.true_links
            );
            println!("  precision {:.4}  recall {:.4}", l.precision, l.recall);
        }
        None => println!("links: no ptv_is files in consecutive frames, not scored"),
    }
    if let Some(path) = &args.json {
        let v = serde_json::json!({
            "experiment": exp.display().to_string(),
            "results": res.display().to_string(),
            "frames": [first, last],
            "scores": s,
        });
        write_atomic(path, serde_json::to_string_pretty(&v)?.as_bytes())?;
    }
    Ok(())
}
