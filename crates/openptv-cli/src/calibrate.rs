//! `openptv calibrate EXP_DIR [--cam K]`: target-plate calibration of the cameras from the
//! targets detected on their calibration images (`cal_ori.par`, `detect_plate.par`; or the
//! `<image>_targets` files with `--use-targets`), the calibration body, and the
//! current `.ori` (or a raw orientation from `man_ori.par`/`man_ori.dat`); writes the
//! `.ori`/`.addpar` (old ones kept as `.bck`), reports RMS residuals and standard errors,
//! and writes a residual-vector SVG per camera. Nothing is written unless every selected
//! camera calibrates.

use std::path::PathBuf;

use anyhow::{bail, Context};
use openptv::calibration::plate::rms;
use openptv::calibration::PlateResult;
use openptv::camera::Calibration;
use openptv::formats::ori::write_calibration;
use openptv::pipeline::calibrate::{freed, values, CalibSetup, PlateOptions, PARAM_NAMES as NAMES};

/// How the start orientation is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Init {
    /// The current `.ori`/`.addpar` files.
    Ori,
    /// liboptv's raw orientation from the 4 points of `man_ori.par` clicked at the pixel
    /// positions of `man_ori.dat`, starting from the current `.ori`.
    Man,
    /// A pose from the clicks of `man_ori.par`/`man_ori.dat` alone (perspective-n-point,
    /// then refraction): the current `.ori`'s exterior is ignored, so a default one (camera
    /// at the origin, no rotation) works; its interior orientation and glass vector are used.
    Clicks,
}

/// Arguments of `openptv calibrate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `parameters/`, `cal/`).
    pub exp_dir: PathBuf,
    /// Calibrate only camera K (1-based); default all.
    #[arg(long, value_name = "K")]
    pub cam: Option<usize>,
    /// Start orientation.
    #[arg(long, value_enum, default_value_t = Init::Ori)]
    pub init: Init,
    /// Robust mode: image-shift vote, mutual matching, Huber-weighted fit with outlier
    /// rejection, iterated with the refined orientation, then liboptv's sortgrid + orient.
    /// Recovers from starts a few mm / ~0.01 rad off, where liboptv mismatches points.
    #[arg(long)]
    pub robust: bool,
    /// With --robust: after the final fit drop points beyond K robust standard deviations
    /// and refit (default: keep liboptv's final step unchanged).
    #[arg(long, value_name = "K", requires = "robust")]
    pub reject_outliers: Option<f64>,
    /// Weight of the pseudo-observation tying each parameter freed in orient.par to its
    /// start value. 1 is liboptv's (a strong pull: a freed cc hardly moves); 0 lets the
    /// points alone determine the freed parameters.
    #[arg(long, value_name = "W", default_value_t = 1.0)]
    pub free_prior_weight: f64,
    /// Magnification of the residual vectors in the SVG plots.
    #[arg(long, default_value_t = 20.0)]
    pub plot_scale: f64,
    /// Read the detections from `<calibration image>_targets` files instead of detecting
    /// them on the images.
    #[arg(long)]
    pub use_targets: bool,
    /// Dumbbell calibration instead of the target plate: the frames of sequence.par whose
    /// `_targets` files hold exactly 2 targets in every camera, dumbbell.par's length and
    /// accepted deviation; refines all cameras but --fixed-cam.
    #[arg(long, conflicts_with_all = ["robust", "init"])]
    pub dumbbell: bool,
    /// With --dumbbell: the camera (1-based) whose orientation stays fixed.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub fixed_cam: usize,
    /// Detect and sort as PyPTV 0.4.3's calibration window does (Detection, Sort grid): the
    /// highpass with liboptv's 3x3 lowpass after it (`preprocess_image(img, 1, cpar, 25)`)
    /// and optv's default sortgrid radius of 25 pixels (the window ignores sortgrid.par).
    /// Default: PyPTV's batch highpass (no 3x3 lowpass) and sortgrid.par's radius.
    #[arg(long, conflicts_with = "use_targets")]
    pub as_pyptv_gui: bool,
    /// Compute and report only; write no files.
    #[arg(long)]
    pub dry_run: bool,
}

/// Runs `openptv calibrate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let exp = &args.exp_dir;
    let params = crate::ctx::params_source(exp);
    if !params.is_dir() {
        anyhow::bail!(
            "calibrate reads a folder of .par files; {} is not one (convert a YAML set with \
             `openptv convert EXP_DIR --to par`)",
            params.display()
        );
    }
    let mut setup = CalibSetup::load(exp, &params)?;
    setup.splitter |= crate::ctx::global().splitter;
    if setup.splitter && setup.num_cams() != 4 {
        bail!(
            "--splitter: an image splitter has 4 views, ptv.par has {} cameras",
            setup.num_cams()
        );
    }
    if args.as_pyptv_gui {
        setup.gui_lowpass = true;
        setup.sortgrid_eps = openptv::pipeline::calibrate::PYPTV_GUI_SORTGRID_EPS;
    }
    let cpar = setup.control.clone();
    let n = cpar.num_cams;
    let flags = setup.orient;
    let fix = setup.fix();
    if args.dumbbell {
        return run_dumbbell(&args, &setup);
    }
    let cams: Vec<usize> = match args.cam {
        Some(k) if (1..=n).contains(&k) => vec![k - 1],
        Some(k) => bail!("--cam {k}: the experiment has cameras 1..{n}"),
        None => (0..n).collect(),
    };
    let man = if args.init != Init::Ori {
        let m = setup.manual_points()?;
        let clicks = m.clicks.with_context(|| {
            format!(
                "--init man/clicks: no man_ori.dat in {} or {}",
                params.display(),
                exp.display()
            )
        })?;
        Some((m.rows, clicks))
    } else {
        None
    };
    let opts = PlateOptions {
        robust: args.robust,
        reject_outliers: args.reject_outliers,
        free_prior_weight: args.free_prior_weight,
    };

    let mut done: Vec<(usize, PlateResult, Calibration)> = Vec::new();
    let mut failures = Vec::new();
    for &cam in &cams {
        let res = (|| -> anyhow::Result<(PlateResult, Calibration)> {
            let old = setup.read_calibration(cam)?;
            let mut start = old;
            if let Some((rows, clicks)) = &man {
                if args.init == Init::Clicks {
                    start = setup.pose_from_clicks(&start, &rows[cam], &clicks[cam])?;
                    let res = setup.click_residuals(&start, &rows[cam], &clicks[cam])?;
                    println!(
                        "cam{}: pose from 4 clicks, click residuals {} px",
                        cam + 1,
                        res.iter()
                            .map(|r| format!("{r:.2}"))
                            .collect::<Vec<_>>()
                            .join(" ")
                    );
                } else {
                    start = setup.raw_orientation(&start, &rows[cam], &clicks[cam])?;
                }
            }
            let det = setup.detect(cam, &setup.detect_plate, None, args.use_targets)?;
            Ok((setup.calibrate(&start, &det, &flags, &opts)?, old))
        })();
        match res {
            Ok((r, old)) => done.push((cam, r, old)),
            Err(e) => failures.push(format!("cam{}: {e:#}", cam + 1)),
        }
    }

    for (cam, r, old) in &done {
        let c = &r.orient.cal;
        let px = r.pixel_residuals(&cpar, &fix);
        println!(
            "cam{}: {} points used{}, RMS residual {:.3} px, sigma0 {:.3} px, {} iterations{}",
            cam + 1,
            r.orient.used.len(),
            if r.rejected.is_empty() {
                String::new()
            } else {
                format!(" ({} rejected as outliers)", r.rejected.len())
            },
            rms(&px),
            r.orient.sigma0() / cpar.pix_x,
            r.orient.iterations,
            if args.robust {
                format!(", {} matching rounds", r.rounds)
            } else {
                String::new()
            }
        );
        let (v, v0, fr) = (values(c), values(old), freed(&flags));
        for i in 0..16 {
            if fr[i] {
                let (name, unit) = NAMES[i];
                println!(
                    "  {name:>5} = {:>14.8} +/- {:.2e} {unit:<3} (change {:+.3e})",
                    v[i],
                    r.orient.sigmabeta[i],
                    v[i] - v0[i]
                );
            }
        }
    }
    if !failures.is_empty() {
        bail!(
            "calibration failed, no .ori/.addpar written:\n  {}",
            failures.join("\n  ")
        );
    }
    if args.dry_run {
        return Ok(());
    }
    for (cam, r, _) in &done {
        let w = setup.write_camera(*cam, &r.orient.cal, Some(r), args.plot_scale)?;
        println!(
            "cam{}: wrote {}, {} (backups: {}), plot {}",
            cam + 1,
            w.ori.display(),
            w.addpar.display(),
            if w.backups.is_empty() {
                "none".to_string()
            } else {
                w.backups
                    .iter()
                    .map(|b| b.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            w.svg
                .as_ref()
                .map_or(String::new(), |p| p.display().to_string())
        );
    }
    Ok(())
}

/// `openptv calibrate --dumbbell`.
fn run_dumbbell(args: &Args, setup: &CalibSetup) -> anyhow::Result<()> {
    let n = setup.num_cams();
    if !(1..=n).contains(&args.fixed_cam) {
        bail!(
            "--fixed-cam {}: the experiment has cameras 1..{n}",
            args.fixed_cam
        );
    }
    let cals = (0..n)
        .map(|cam| setup.read_calibration(cam))
        .collect::<Result<Vec<_>, _>>()?;
    let d = setup
        .dumbbell(&cals, args.fixed_cam - 1)
        .context("dumbbell calibration failed, no .ori/.addpar written")?;
    println!(
        "dumbbell: {} frames with 2 targets in every camera, {} used, {} dropped (length off by more than {} mm)",
        d.two_target_frames, d.used, d.dropped, d.par.eps
    );
    let r = &d.result;
    println!(
        "dumbbell: {} iterations, length RMS {:.4} mm",
        r.iterations, r.length_rms_mm
    );
    for (cam, old) in cals.iter().enumerate() {
        let (c, o) = (&r.cals[cam].ext, &old.ext);
        println!(
            "cam{}: RMS residual {:.3} px{}, position change ({:+.4}, {:+.4}, {:+.4}) mm",
            cam + 1,
            r.rms_px[cam],
            if cam + 1 == args.fixed_cam {
                " (fixed)"
            } else {
                ""
            },
            c.x0 - o.x0,
            c.y0 - o.y0,
            c.z0 - o.z0
        );
    }
    if args.dry_run {
        return Ok(());
    }
    for cam in (0..n).filter(|&c| c + 1 != args.fixed_cam) {
        let ori = setup.ori_path(cam);
        write_calibration(&r.cals[cam], &ori, &setup.addpar_path(cam))?;
        println!("cam{}: wrote {}", cam + 1, ori.display());
    }
    Ok(())
}
