//! `openptv calibrate EXP_DIR [--cam K]`: target-plate calibration of the cameras from the
//! targets detected on their calibration images (`cal_ori.par`, `detect_plate.par`; or the
//! `<image>_targets` files with `--use-targets`), the calibration body, and the
//! current `.ori` (or a raw orientation from `man_ori.par`/`man_ori.dat`); writes the
//! `.ori`/`.addpar` (old ones kept as `.bck`), reports RMS residuals and standard errors,
//! and writes a residual-vector SVG per camera. Nothing is written unless every selected
//! camera calibrates.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use openptv::calibration::plate::rms;
use openptv::calibration::report::residual_svg;
use openptv::calibration::{
    calibrate_plate, calibrate_plate_robust, click_residuals_px, pose_from_points, raw_orient,
    OrientOptions, PlateResult, RobustOptions,
};
use openptv::camera::Calibration;
use openptv::formats::calblock::{
    man_ori_fix, parse_man_ori_dat, parse_man_ori_par, read_cal_ori_par, read_calblock,
    read_sortgrid_par,
};
use openptv::formats::experiment::read_view;
use openptv::formats::ori::{read_calibration, write_calibration};
use openptv::formats::par::{read_control_par, read_orient_par, read_target_par};
use openptv::formats::targets::read_targets;
use openptv::formats::tokens::read_text;
use openptv::image_processing::{prepare_image, HighpassFilter, PYPTV_HIGHPASS_SIZE};
use openptv::params::{ControlParams, OrientParams, TargetParams};
use openptv::pipeline::detect::{detect_in_image, DetectOptions};
use openptv::target::Target;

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

/// How the calibration images are read and detected.
#[derive(Debug, Clone, Copy)]
struct DetectHow {
    /// Read `<image>_targets` files.
    use_targets: bool,
    /// Image splitter: camera `cam`'s view of the first calibration image.
    splitter: bool,
    /// PyPTV's calibration window: the 3x3 lowpass after the highpass.
    lowpass: bool,
}

/// Detections on calibration image `img` of camera `cam`: the `<image>_targets` file with
/// `use_targets`, else PyPTV's detection (highpass when ptv.par's hp_flag, then targ_rec
/// with detect_plate.par) on the image (with an image splitter: on the camera's view of
/// it, cut as PyPTV's `image_split`).
fn detections(
    exp: &Path,
    img: &str,
    cam: usize,
    cpar: &ControlParams,
    tpar: &TargetParams,
    how: DetectHow,
) -> anyhow::Result<Vec<Target>> {
    let use_targets = how.use_targets;
    if use_targets {
        let p = exp.join(format!("{img}_targets"));
        if !p.exists() {
            bail!(
                "{}: no detections for calibration image {img} (drop --use-targets to detect \
                 on the image with detect_plate.par)",
                p.display()
            );
        }
        return Ok(read_targets(&p)?);
    }
    let path = exp.join(img);
    let image = read_view(&path, cam, how.splitter, cpar.imx, cpar.imy)?.into_u8_pyptv();
    let what = || {
        if how.splitter {
            format!(
                "detecting targets on view {} of {}",
                cam + 1,
                path.display()
            )
        } else {
            format!("detecting targets on {}", path.display())
        }
    };
    if how.lowpass && cpar.hp_flag {
        let hp = prepare_image(
            &image,
            PYPTV_HIGHPASS_SIZE,
            &HighpassFilter::Lowpass3,
            cpar.chfield,
        )
        .with_context(what)?;
        let plain = ControlParams {
            hp_flag: false,
            ..cpar.clone()
        };
        return detect_in_image(&hp, None, &plain, tpar, cam, &DetectOptions::default())
            .with_context(what);
    }
    detect_in_image(&image, None, cpar, tpar, cam, &DetectOptions::default()).with_context(what)
}

fn man_ori_file(exp: &Path, params: &Path, name: &str) -> PathBuf {
    let p = params.join(name);
    if p.exists() {
        p
    } else {
        exp.join(name)
    }
}

/// The sortgrid radius PyPTV 0.4.3's calibration window uses (optv's
/// `match_detection_to_ref` default), pixels.
const PYPTV_GUI_SORTGRID_EPS: f64 = 25.0;

const NAMES: [(&str, &str); 16] = [
    ("x0", "mm"),
    ("y0", "mm"),
    ("z0", "mm"),
    ("omega", "rad"),
    ("phi", "rad"),
    ("kappa", "rad"),
    ("cc", "mm"),
    ("xh", "mm"),
    ("yh", "mm"),
    ("k1", ""),
    ("k2", ""),
    ("k3", ""),
    ("p1", ""),
    ("p2", ""),
    ("scx", ""),
    ("she", "rad"),
];

fn values(c: &Calibration) -> [f64; 16] {
    let (e, a) = (&c.ext, &c.added);
    [
        e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa, c.int.cc, c.int.xh, c.int.yh, a.k1, a.k2, a.k3,
        a.p1, a.p2, a.scx, a.she,
    ]
}

fn free(f: &OrientParams) -> [bool; 16] {
    [
        true, true, true, true, true, true, f.ccflag, f.xhflag, f.yhflag, f.k1flag, f.k2flag,
        f.k3flag, f.p1flag, f.p2flag, f.scxflag, f.sheflag,
    ]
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
    let cpar = read_control_par(&params.join("ptv.par"))?;
    let n = cpar.num_cams;
    let calori = read_cal_ori_par(&params.join("cal_ori.par"), n)?;
    let flags = read_orient_par(&params.join("orient.par"))?;
    let eps = if args.as_pyptv_gui {
        PYPTV_GUI_SORTGRID_EPS
    } else {
        read_sortgrid_par(&params.join("sortgrid.par"))?
    };
    let splitter = crate::ctx::global().splitter;
    if splitter && n != 4 {
        bail!("--splitter: an image splitter has 4 views, ptv.par has {n} cameras");
    }
    let tpar = read_target_par(&params.join("detect_plate.par"))?;
    let body = read_calblock(&exp.join(&calori.fixp_name))?;
    let fix: Vec<_> = body.iter().map(|p| p.pos).collect();
    if args.dumbbell {
        return run_dumbbell(&args, exp, &params, &cpar, &calori);
    }
    let cams: Vec<usize> = match args.cam {
        Some(k) if (1..=n).contains(&k) => vec![k - 1],
        Some(k) => bail!("--cam {k}: the experiment has cameras 1..{n}"),
        None => (0..n).collect(),
    };
    let man = if args.init != Init::Ori {
        let pp = man_ori_file(exp, &params, "man_ori.par");
        let dp = man_ori_file(exp, &params, "man_ori.dat");
        Some((
            parse_man_ori_par(&pp, &read_text(&pp)?, n)?,
            parse_man_ori_dat(&dp, &read_text(&dp)?, n)?,
        ))
    } else {
        None
    };

    let mut done: Vec<(usize, PlateResult, Calibration)> = Vec::new();
    let mut failures = Vec::new();
    for &cam in &cams {
        let ori = exp.join(&calori.ori_names[cam]);
        let add = exp.join(calori.addpar_name(cam));
        let res = (|| -> anyhow::Result<(PlateResult, Calibration)> {
            let old = read_calibration(&ori, Some(&add))?;
            let mut start = old;
            if let Some((rows, clicks)) = &man {
                let fix4 = man_ori_fix(&body, &rows[cam])?;
                if args.init == Init::Clicks {
                    start = pose_from_points(&start, &cpar, &fix4, &clicks[cam])
                        .context("pose from the clicks of man_ori.par/man_ori.dat")?;
                    let res = click_residuals_px(&start, &cpar, &fix4, &clicks[cam]);
                    println!(
                        "cam{}: pose from 4 clicks, click residuals {} px",
                        cam + 1,
                        res.iter()
                            .map(|r| format!("{r:.2}"))
                            .collect::<Vec<_>>()
                            .join(" ")
                    );
                } else {
                    let r = raw_orient(&start, &cpar, &fix4, &clicks[cam])
                        .context("raw orientation from man_ori.par/man_ori.dat")?;
                    if !r.converged {
                        bail!("raw orientation from man_ori.par/man_ori.dat did not converge in {} iterations", r.iterations);
                    }
                    start = r.cal;
                }
            }
            let how = DetectHow {
                use_targets: args.use_targets,
                splitter,
                lowpass: args.as_pyptv_gui,
            };
            // With a splitter the first calibration image holds every view.
            let img = &calori.img_names[if splitter { 0 } else { cam }];
            let det = detections(exp, img, cam, &cpar, &tpar, how)?;
            let r = if args.robust {
                let opts = RobustOptions {
                    eps,
                    final_reject_k: args.reject_outliers,
                    free_prior_weight: args.free_prior_weight,
                    ..RobustOptions::default()
                };
                calibrate_plate_robust(&start, &cpar, &fix, &det, &flags, &opts)?
            } else {
                let o = OrientOptions {
                    free_prior_weight: args.free_prior_weight,
                    ..OrientOptions::default()
                };
                calibrate_plate(&start, &cpar, &fix, &det, eps, &flags, &o)?
            };
            Ok((r, old))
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
        let (v, v0, fr) = (values(c), values(old), free(&flags));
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
        let ori = exp.join(&calori.ori_names[*cam]);
        let add = exp.join(calori.addpar_name(*cam));
        let backups = write_calibration(&r.orient.cal, &ori, &add)?;
        let svg_name = match calori.ori_names[*cam].strip_suffix(".ori") {
            Some(stem) => format!("{stem}.residuals.svg"),
            None => format!("{}.residuals.svg", calori.ori_names[*cam]),
        };
        let svg = exp.join(svg_name);
        let rejected: Vec<(f64, f64)> = r.rejected.iter().map(|&(_, x, y)| (x, y)).collect();
        let text = residual_svg(
            cpar.imx,
            cpar.imy,
            &format!("cam{}", cam + 1),
            &r.pixel_residuals(&cpar, &fix),
            &rejected,
            args.plot_scale,
        );
        openptv::formats::atomic::write_atomic(&svg, text.as_bytes())?;
        println!(
            "cam{}: wrote {}, {} (backups: {}), plot {}",
            cam + 1,
            ori.display(),
            add.display(),
            if backups.is_empty() {
                "none".to_string()
            } else {
                backups
                    .iter()
                    .map(|b| b.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            svg.display()
        );
    }
    Ok(())
}

/// `openptv calibrate --dumbbell`.
fn run_dumbbell(
    args: &Args,
    exp: &Path,
    params: &Path,
    cpar: &ControlParams,
    calori: &openptv::formats::calblock::CalOriParams,
) -> anyhow::Result<()> {
    use openptv::calibration::{calibrate_dumbbell, pair_dumbbell_ends, DumbbellOptions};
    use openptv::formats::experiment::{short_base, splitter_target_bases};
    use openptv::formats::targets::targets_path;
    use openptv::reconstruction::point_position;
    use openptv::transforms::pixel_to_flat;

    let n = cpar.num_cams;
    if !(1..=n).contains(&args.fixed_cam) {
        bail!(
            "--fixed-cam {}: the experiment has cameras 1..{n}",
            args.fixed_cam
        );
    }
    let seq = openptv::formats::par::read_sequence_par(&params.join("sequence.par"), n)?;
    let dp = params.join("dumbbell.par");
    let db = openptv::formats::calblock::parse_dumbbell_par(&dp, &read_text(&dp)?)?;
    let mut cals = Vec::with_capacity(n);
    for cam in 0..n {
        let ori = exp.join(&calori.ori_names[cam]);
        let add = exp.join(calori.addpar_name(cam));
        cals.push(read_calibration(&ori, Some(&add))?);
    }
    let bases: Vec<String> = if crate::ctx::global().splitter {
        splitter_target_bases(&seq.img_base_names[0], n)
    } else {
        seq.img_base_names.iter().map(|b| short_base(b)).collect()
    };
    let mut frames = Vec::new();
    let (mut two, mut dropped) = (0usize, 0usize);
    let mut frame = seq.first;
    while frame <= seq.last {
        let mut per_cam = Vec::with_capacity(n);
        for cam in 0..n {
            let p = targets_path(exp, &bases[cam], frame);
            if !p.exists() {
                bail!(
                    "{}: missing targets of frame {frame} (run `openptv detect` first)",
                    p.display()
                );
            }
            per_cam.push(
                read_targets(&p)?
                    .iter()
                    .map(|t| (t.x, t.y))
                    .collect::<Vec<_>>(),
            );
        }
        if per_cam.iter().all(|t| t.len() == 2) {
            two += 1;
            if let Some(f) = pair_dumbbell_ends(&cals, cpar, &per_cam) {
                let tri = |end: &[Option<(f64, f64)>]| {
                    let flat: Vec<_> = end
                        .iter()
                        .zip(&cals)
                        .map(|(p, c)| p.map(|(x, y)| pixel_to_flat(x, y, cpar, c, 1e-5)))
                        .collect();
                    point_position(&flat, &cals, &cpar.mm).map(|r| r.0)
                };
                match (tri(&f.a), tri(&f.b)) {
                    (Some(a), Some(b))
                        if (openptv::vec3::norm(openptv::vec3::sub(a, b)) - db.scale).abs()
                            <= db.eps =>
                    {
                        frames.push(f)
                    }
                    _ => dropped += 1,
                }
            }
        }
        frame += db.step as i32;
    }
    println!(
        "dumbbell: {two} frames with 2 targets in every camera, {} used, {dropped} dropped (length off by more than {} mm)",
        frames.len(),
        db.eps
    );
    let opts = DumbbellOptions {
        length: db.scale,
        fixed_cam: args.fixed_cam - 1,
        max_iter: db.niter.max(1),
        ..DumbbellOptions::default()
    };
    let r = calibrate_dumbbell(&cals, cpar, &frames, &opts)
        .context("dumbbell calibration failed, no .ori/.addpar written")?;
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
        let ori = exp.join(&calori.ori_names[cam]);
        let add = exp.join(calori.addpar_name(cam));
        write_calibration(&r.cals[cam], &ori, &add)?;
        println!("cam{}: wrote {}", cam + 1, ori.display());
    }
    Ok(())
}
