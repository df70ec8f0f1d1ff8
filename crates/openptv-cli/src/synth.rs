//! `openptv synth OUT_DIR`: a synthetic experiment folder with ground truth.
//!
//! Cameras and parameters come from an existing experiment (`--cameras`, default
//! `data/test_cavity`: its `parameters/*.par` and calibration files are copied verbatim,
//! then `sequence.par` and `ptv.par` are rewritten for the new images) or are generated
//! (`--rig ring4|plane3`). The folder receives `img/camN.FRAME` (8-bit TIFF), `truth/
//! truth.FRAME` (see `docs/formats.md`, "ground truth") and `truth/synth.json` (the run's
//! settings).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use openptv::camera::{AddedPar, Calibration, Exterior, Interior};
use openptv::formats::atomic::write_atomic;
use openptv::formats::experiment::{format_frame_name, Experiment};
use openptv::formats::ori::write_calibration;
use openptv::formats::truth::{truth_path, write_truth};
use openptv::params::{
    Chfield, ControlParams, MultimediaParams, SequenceParams, TargetParams, TrackParams,
    VolumeParams,
};
use openptv::synth::{self, render::GreyImage, SynthParams};
use rayon::prelude::*;

/// Generated camera rigs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Rig {
    /// 4 cameras, 1280x1024 px, on a ring above a water tank seen through a glass window
    /// (refraction), looking at an 80 x 80 x 45 mm volume.
    Ring4,
    /// 3 cameras in one plane (y = 0) in air, 256x256 px, a 30 x 30 x 20 mm volume: the
    /// hard case of parallel epipolar lines.
    Plane3,
}

/// Arguments of `openptv synth`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output experiment folder (created; must be absent or empty).
    pub out_dir: PathBuf,
    /// Number of particles.
    #[arg(long, default_value_t = 1500)]
    pub particles: usize,
    /// Number of frames.
    #[arg(long, default_value_t = 5)]
    pub frames: usize,
    /// Seed of all random choices (positions, appearance, noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Experiment folder whose cameras and parameters are used.
    #[arg(long, default_value = "data/test_cavity", conflicts_with = "rig")]
    pub cameras: PathBuf,
    /// Generate the cameras instead of taking them from an experiment.
    #[arg(long, value_enum)]
    pub rig: Option<Rig>,
    /// Largest particle speed, mm/frame [default: 2 % of the volume's largest extent].
    #[arg(long)]
    pub speed: Option<f64>,
    /// Number of the first frame.
    #[arg(long, default_value_t = 10000)]
    pub first_frame: i32,
    /// Camera-like images instead of round Gaussians on a flat background: the static
    /// background of a real experiment's images (--background-from), per-camera focus and
    /// depth of field, log-normal brightness, elliptic spots (openptv::synth::realistic).
    #[arg(long)]
    pub realistic: bool,
    /// With --realistic: the experiment whose images give the static backgrounds (the
    /// per-pixel minimum over up to 10 frames of its sequence, per camera, shrunk by an
    /// integer factor, centre-cropped or mirror-tiled to the image size) [default: the --cameras experiment, or
    /// data/test_cavity with --rig].
    #[arg(long, value_name = "DIR", requires = "realistic")]
    pub background_from: Option<PathBuf>,
}

/// Frames of the background source read for the static background.
const BACKGROUND_FRAMES: i32 = 10;

/// The static background of each of `n` cameras of `imx x imy` pixels from the images of
/// experiment `src` (camera `k` uses the source's camera `k mod m`).
fn backgrounds(src: &Path, n: usize, imx: usize, imy: usize) -> anyhow::Result<Vec<Vec<f32>>> {
    let exp = Experiment::load(src)
        .with_context(|| format!("{}: loading the background source", src.display()))?;
    let (w, h) = (exp.control.imx, exp.control.imy);
    let m = exp.control.num_cams;
    let seq = &exp.sequence;
    let last = seq
        .last
        .min(seq.first.saturating_add(BACKGROUND_FRAMES - 1));
    let mut per_src = Vec::with_capacity(m);
    for cam in 0..m.min(n) {
        let mut frames = Vec::new();
        for f in seq.first..=last {
            let img = exp.read_camera_image(cam, f).with_context(|| {
                format!(
                    "{}: reading a background frame",
                    exp.image_path(cam, f).display()
                )
            })?;
            frames.push(img.into_u8_pyptv().into_data());
        }
        let refs: Vec<&[u8]> = frames.iter().map(|f| f.as_slice()).collect();
        let bg = synth::realistic::static_background(&refs, w, h).with_context(|| {
            format!(
                "{}: no frames in sequence.par to take a background from",
                src.display()
            )
        })?;
        per_src.push(synth::realistic::fit_background(&bg, w, h, imx, imy));
    }
    Ok((0..n).map(|k| per_src[k % per_src.len()].clone()).collect())
}

/// Runs `openptv synth`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let out = &args.out_dir;
    if out.exists()
        && std::fs::read_dir(out)
            .with_context(|| format!("{}: cannot list the folder", out.display()))?
            .next()
            .is_some()
    {
        bail!(
            "{}: the output folder exists and is not empty (nothing was written)",
            out.display()
        );
    }
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let last = args
        .first_frame
        .checked_add(args.frames as i32 - 1)
        .context("--first-frame + --frames overflows")?;
    let source = match args.rig {
        Some(rig) => format!("generated rig {rig:?}"),
        None => args.cameras.display().to_string(),
    };
    // 1. Parameters and calibrations.
    match args.rig {
        None => copy_experiment(&args.cameras, out, args.first_frame, last)?,
        Some(rig) => write_generated(rig, out, args.first_frame, last)?,
    }
    // Everything below uses the files as written (the calibration read back), so the
    // truth is exactly what the folder's own camera model predicts.
    let exp = Experiment::load(out)
        .with_context(|| format!("{}: reading back the written experiment", out.display()))?;
    let cpar = &exp.control;
    let bounds = synth::observation_box(&exp.volume, &exp.cals, cpar)?;
    let size = bounds.size();
    let mut p = SynthParams::new(args.particles, args.frames, args.seed);
    p.max_speed = args
        .speed
        .unwrap_or(0.02 * size[0].max(size[1]).max(size[2]));
    let realism = if args.realistic {
        let src = match (&args.background_from, args.rig) {
            (Some(d), _) => d.clone(),
            (None, None) => args.cameras.clone(),
            (None, Some(_)) => PathBuf::from("data/test_cavity"),
        };
        Some((
            synth::realistic::Realism {
                backgrounds: backgrounds(&src, cpar.num_cams, cpar.imx, cpar.imy)?,
                focus: synth::realistic::focus_planes(&bounds, &exp.cals),
                ..Default::default()
            },
            src,
        ))
    } else {
        None
    };
    let mut particles = synth::Particles::new(&p, &bounds)?;
    // 2. Images and truth, frame by frame.
    for k in 0..args.frames {
        if k > 0 {
            particles.step();
        }
        let frame = args.first_frame + k as i32;
        let truth = synth::truth_frame(particles.positions(), &exp.cals, cpar);
        write_truth(&truth_path(&out.join("truth"), frame), &truth)?;
        let images: Vec<GreyImage> = (0..cpar.num_cams)
            .into_par_iter()
            .map(|cam| match &realism {
                Some((r, _)) => synth::realistic::render_camera_realistic(
                    &truth,
                    cam,
                    k,
                    &exp.cals[cam],
                    cpar,
                    &p,
                    r,
                ),
                None => synth::render_camera(&truth, cam, k, cpar, &p),
            })
            .collect();
        for (cam, img) in images.iter().enumerate() {
            let path = exp.image_path(cam, frame);
            write_atomic(&path, &encode_tiff(img)?)?;
        }
    }
    let realistic = realism.as_ref().map(|(r, src)| {
        serde_json::json!({
            "background_from": src.display().to_string(),
            "focus_sigma_px": r.focus_sigma_px,
            "depth_of_field_mm": r.focus.iter().map(|f| f.dof).collect::<Vec<_>>(),
            "size_log_sigma": r.size_log_sigma,
            "peak_median_grey": r.peak_median,
            "peak_log_sigma": r.peak_log_sigma,
            "peak_per_camera_jitter": r.peak_cam_jitter,
            "max_aspect": r.max_aspect,
        })
    });
    let meta = serde_json::json!({
        "realistic": realistic,
        "generator": concat!("openptv synth ", env!("CARGO_PKG_VERSION")),
        "cameras": source,
        "particles": p.particles,
        "frames": [args.first_frame, last],
        "seed": p.seed,
        "flow": "Taylor-Green cell filling the volume (openptv::synth::flow)",
        "max_speed_mm_per_frame": p.max_speed,
        "rk4_substeps": p.substeps,
        "volume_mm": {"lo": bounds.lo, "hi": bounds.hi},
        "peak_grey": [p.appearance.peak_min, p.appearance.peak_max],
        "sigma_px": [p.appearance.sigma_min, p.appearance.sigma_max],
        "per_camera_jitter": p.appearance.cam_jitter,
        "background_grey": p.noise.background,
        "noise_sigma_grey": p.noise.sigma,
    });
    write_atomic(
        &out.join("truth/synth.json"),
        serde_json::to_string_pretty(&meta)?.as_bytes(),
    )?;
    println!(
        "synthetic experiment {}: {} cameras ({}), {} particles, frames {}..{}",
        out.display(),
        cpar.num_cams,
        source,
        p.particles,
        args.first_frame,
        last
    );
    println!(
        "volume x {:.1}..{:.1}, y {:.1}..{:.1}, z {:.1}..{:.1} mm; max speed {:.3} mm/frame",
        bounds.lo[0],
        bounds.hi[0],
        bounds.lo[1],
        bounds.hi[1],
        bounds.lo[2],
        bounds.hi[2],
        p.max_speed
    );
    Ok(())
}

/// An 8-bit grey image as an uncompressed TIFF file's bytes.
fn encode_tiff(img: &GreyImage) -> anyhow::Result<Vec<u8>> {
    use image::ImageEncoder;
    let mut buf = std::io::Cursor::new(Vec::new());
    image::codecs::tiff::TiffEncoder::new(&mut buf).write_image(
        &img.pixels,
        img.width as u32,
        img.height as u32,
        image::ExtendedColorType::L8,
    )?;
    Ok(buf.into_inner())
}

/// Image base names of the synthetic images: `img/camN.%d`.
fn image_bases(n: usize) -> Vec<String> {
    (1..=n).map(|c| format!("img/cam{c}.%d")).collect()
}

/// Copies `src`'s `parameters/` files and calibration files verbatim, then rewrites
/// `sequence.par` (the new frames and image names) and `ptv.par` (the image names).
fn copy_experiment(src: &Path, out: &Path, first: i32, last: i32) -> anyhow::Result<()> {
    let exp = Experiment::load(src)
        .with_context(|| format!("{}: loading the camera source", src.display()))?;
    let pdir = out.join("parameters");
    std::fs::create_dir_all(&pdir).with_context(|| format!("{}", pdir.display()))?;
    for e in std::fs::read_dir(&exp.params_dir)
        .with_context(|| format!("{}", exp.params_dir.display()))?
    {
        let e = e?;
        if e.file_type()?.is_file() {
            let bytes =
                std::fs::read(e.path()).with_context(|| format!("{}", e.path().display()))?;
            write_atomic(&pdir.join(e.file_name()), &bytes)?;
        }
    }
    for base in &exp.control.cal_img_base_names {
        for ext in ["ori", "addpar"] {
            let rel = format!("{base}.{ext}");
            let from = src.join(&rel);
            if from.exists() {
                let bytes = std::fs::read(&from).with_context(|| format!("{}", from.display()))?;
                write_atomic(&out.join(&rel), &bytes)?;
            }
        }
    }
    let n = exp.control.num_cams;
    let mut cpar = exp.control.clone();
    let seq = SequenceParams {
        img_base_names: image_bases(n),
        first,
        last,
    };
    cpar.img_base_names = (0..n)
        .map(|c| format_frame_name(&seq.img_base_names[c], first))
        .collect();
    write_atomic(&pdir.join("ptv.par"), legacy::ptv_par(&cpar).as_bytes())?;
    write_atomic(
        &pdir.join("sequence.par"),
        legacy::sequence_par(&seq).as_bytes(),
    )?;
    Ok(())
}

/// A camera at `pos` (mm) looking at the world origin, principal distance `cc` mm.
fn looking_at_origin(pos: [f64; 3], cc: f64, glass: [f64; 3]) -> anyhow::Result<Calibration> {
    let r = (pos[0] * pos[0] + pos[1] * pos[1] + pos[2] * pos[2]).sqrt();
    // The local z axis (third column of dm: sin phi, -sin omega cos phi, cos omega cos
    // phi) points from the origin to the camera, which looks along local -z.
    let phi = (pos[0] / r).asin();
    let omega = (-pos[1]).atan2(pos[2]);
    Ok(Calibration::new(
        Exterior::new(pos, omega, phi, 0.0),
        Interior {
            xh: 0.0,
            yh: 0.0,
            cc,
        },
        glass,
        AddedPar::default(),
    )?)
}

/// Writes the parameters and calibrations of a generated rig.
fn write_generated(rig: Rig, out: &Path, first: i32, last: i32) -> anyhow::Result<()> {
    let (n, imx, imy, mm, cams, volume, track) = match rig {
        Rig::Ring4 => {
            let glass = [0.0, 0.0, 50.0];
            let cams = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .iter()
                .map(|&(sx, sy)| looking_at_origin([200.0 * sx, 200.0 * sy, 550.0], 85.0, glass))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let mm = MultimediaParams {
                n1: 1.0,
                n2: 1.46,
                n3: 1.33,
                d: 6.0,
            };
            let vol = volume_par([-40.0, 40.0], [-20.0, 25.0], 0.05);
            (4, 1280, 1024, mm, cams, vol, track_par(4.0))
        }
        Rig::Plane3 => {
            let glass = [0.0, 0.0, 100.0];
            let cams = [-120.0, 0.0, 120.0]
                .iter()
                .map(|&x| looking_at_origin([x, 0.0, 400.0], 30.0, glass))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let vol = volume_par([-15.0, 15.0], [-10.0, 10.0], 0.05);
            (
                3,
                256,
                256,
                MultimediaParams::AIR,
                cams,
                vol,
                track_par(1.5),
            )
        }
    };
    let seq = SequenceParams {
        img_base_names: image_bases(n),
        first,
        last,
    };
    let cpar = ControlParams {
        num_cams: n,
        img_base_names: (0..n)
            .map(|c| format_frame_name(&seq.img_base_names[c], first))
            .collect(),
        cal_img_base_names: (1..=n).map(|c| format!("cal/cam{c}.tif")).collect(),
        hp_flag: true,
        all_cam_flag: false,
        tiff_flag: true,
        imx,
        imy,
        pix_x: 0.012,
        pix_y: 0.012,
        chfield: Chfield::Frame,
        mm,
    };
    let targ = TargetParams {
        gvthres: vec![9; 4],
        discont: 100,
        nnmin: 4,
        nnmax: 500,
        nxmin: 2,
        nxmax: 100,
        nymin: 2,
        nymax: 100,
        sumg_min: 150,
        cr_sz: 2,
    };
    let p = out.join("parameters");
    write_atomic(&p.join("ptv.par"), legacy::ptv_par(&cpar).as_bytes())?;
    write_atomic(
        &p.join("sequence.par"),
        legacy::sequence_par(&seq).as_bytes(),
    )?;
    write_atomic(
        &p.join("criteria.par"),
        legacy::criteria_par(&volume).as_bytes(),
    )?;
    write_atomic(
        &p.join("targ_rec.par"),
        legacy::targ_rec_par(&targ).as_bytes(),
    )?;
    write_atomic(
        &p.join("detect_plate.par"),
        legacy::detect_plate_par(&targ).as_bytes(),
    )?;
    write_atomic(&p.join("track.par"), legacy::track_par(&track).as_bytes())?;
    for (c, cal) in cams.iter().enumerate() {
        let base = out.join(&cpar.cal_img_base_names[c]);
        let ori = PathBuf::from(format!("{}.ori", base.display()));
        let add = PathBuf::from(format!("{}.addpar", base.display()));
        write_calibration(cal, &ori, &add)?;
    }
    Ok(())
}

fn volume_par(x: [f64; 2], z: [f64; 2], eps0: f64) -> VolumeParams {
    VolumeParams {
        x_lay: x,
        zmin_lay: [z[0]; 2],
        zmax_lay: [z[1]; 2],
        cn: 0.02,
        cnx: 0.02,
        cny: 0.02,
        csumg: 0.02,
        eps0,
        corrmin: 33.0,
    }
}

/// Tracking bounds: +-`dv` mm/frame, 100 gon, acceleration `dv / 5` mm/frame^2, adding on.
fn track_par(dv: f64) -> TrackParams {
    TrackParams {
        dvxmin: -dv,
        dvxmax: dv,
        dvymin: -dv,
        dvymax: dv,
        dvzmin: -dv,
        dvzmax: dv,
        dangle: 100.0,
        dacc: dv / 5.0,
        add: true,
    }
}

/// Minimal writers of the `.par` files in liboptv's layouts.
///
/// TO BE REPLACED by the `formats::par` writers (branch `cli`, `format_control_par` ...)
/// once they are on main; kept local so as not to collide with them.
mod legacy {
    use super::*;
    use std::fmt::Write as _;

    fn lines<T: std::fmt::Display>(v: &[T]) -> String {
        v.iter().fold(String::new(), |mut s, x| {
            let _ = writeln!(s, "{x}");
            s
        })
    }

    /// `ptv.par`.
    pub fn ptv_par(c: &ControlParams) -> String {
        let mut s = format!("{}\n", c.num_cams);
        for (i, cal) in c.img_base_names.iter().zip(&c.cal_img_base_names) {
            let _ = writeln!(s, "{i}\n{cal}");
        }
        let f = |b: bool| if b { "1" } else { "0" };
        let _ = write!(
            s,
            "{}\n{}\n{}\n{}\n{}\n{}\n{}\n{}\n{}\n{}\n{}\n{}\n",
            f(c.hp_flag),
            f(c.all_cam_flag),
            f(c.tiff_flag),
            c.imx,
            c.imy,
            c.pix_x,
            c.pix_y,
            c.chfield.code(),
            c.mm.n1,
            c.mm.n2,
            c.mm.n3,
            c.mm.d
        );
        s
    }

    /// `sequence.par`.
    pub fn sequence_par(q: &SequenceParams) -> String {
        let mut s = lines(&q.img_base_names);
        let _ = write!(s, "{}\n{}\n", q.first, q.last);
        s
    }

    /// `criteria.par`.
    pub fn criteria_par(v: &VolumeParams) -> String {
        lines(&[
            v.x_lay[0],
            v.zmin_lay[0],
            v.zmax_lay[0],
            v.x_lay[1],
            v.zmin_lay[1],
            v.zmax_lay[1],
            v.cnx,
            v.cny,
            v.cn,
            v.csumg,
            v.corrmin,
            v.eps0,
        ])
    }

    /// `targ_rec.par` (4 thresholds, as the file always holds).
    pub fn targ_rec_par(t: &TargetParams) -> String {
        let mut v: Vec<i32> = (0..4)
            .map(|c| t.gvthres.get(c).copied().unwrap_or(0))
            .collect();
        v.extend([
            t.discont, t.nnmin, t.nnmax, t.nxmin, t.nxmax, t.nymin, t.nymax, t.sumg_min, t.cr_sz,
        ]);
        lines(&v)
    }

    /// `detect_plate.par`: the same layout as `targ_rec.par` (used for calibration images).
    pub fn detect_plate_par(t: &TargetParams) -> String {
        targ_rec_par(t)
    }

    /// `track.par`.
    pub fn track_par(t: &TrackParams) -> String {
        let mut s = lines(&[
            t.dvxmin, t.dvxmax, t.dvymin, t.dvymax, t.dvzmin, t.dvzmax, t.dangle, t.dacc,
        ]);
        let _ = writeln!(s, "{}", if t.add { 1 } else { 0 });
        s
    }
}
