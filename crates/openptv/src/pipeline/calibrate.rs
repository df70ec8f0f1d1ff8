//! Target-plate calibration over an experiment folder: the inputs of `openptv calibrate`
//! and of the GUI's calibration workspace read once ([`CalibSetup`]: `ptv.par`,
//! `cal_ori.par`, `orient.par`, `sortgrid.par`, `detect_plate.par`, the calibration body,
//! `man_ori.par`/`man_ori.dat`, from a `.par` folder or a PyPTV 0.4 YAML file), the steps
//! (detection on the calibration image, raw orientation from the 4 manual points,
//! sortgrid + orient, liboptv's or the robust one) and the writes (`.ori`/`.addpar` with
//! `.bck` backups, the residual plot, `man_ori.dat` / YAML `man_ori_coordinates`, restore
//! from the backups). Both front ends call these, so there is one implementation.
//!
//! Units: image positions in pixels, world positions in mm, angles in radians.

use std::path::{Path, PathBuf};

use crate::calibration::plate::rms;
use crate::calibration::report::residual_svg;
use crate::calibration::{
    calibrate_plate, calibrate_plate_robust, raw_orient, CalibError, OrientOptions, PlateResult,
    RobustOptions,
};
use crate::camera::Calibration;
use crate::error::Error;
use crate::formats::atomic::{backup_path, write_atomic, write_atomic_with_backup};
use crate::formats::calblock::{
    man_ori_fix, parse_man_ori_dat, parse_man_ori_par, read_cal_ori_par, read_calblock,
    read_sortgrid_par, CalOriParams, CalPoint,
};
use crate::formats::experiment::read_view;
use crate::formats::ori::{read_calibration, write_calibration};
use crate::formats::par::{read_control_par, read_orient_par, read_target_par};
use crate::formats::parameter_set::ParameterSet;
use crate::formats::pyptv_par::ManOriCoordinates;
use crate::formats::targets::read_targets;
use crate::formats::tokens::read_text;
use crate::image_processing::{prepare_image, GreyImage, HighpassFilter, PYPTV_HIGHPASS_SIZE};
use crate::params::{ControlParams, OrientParams, TargetParams};
use crate::pipeline::detect::{detect_in_image, DetectOptions};
use crate::target::Target;
use crate::vec3::Vec3;

/// Why a calibration step failed.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// A file is missing, unreadable or malformed.
    #[error("{0}")]
    File(#[from] Error),
    /// The adjustment failed (too few points, degenerate, ...).
    #[error("{0}")]
    Fit(#[from] CalibError),
    /// The raw orientation from the 4 manual points failed.
    #[error("raw orientation from man_ori.par/man_ori.dat: {0}")]
    RawOrient(CalibError),
    /// The initial pose from the 4 manual points failed.
    #[error("pose from the clicks of man_ori.par/man_ori.dat: {0}")]
    Pose(CalibError),
    /// The raw orientation did not converge.
    #[error("raw orientation from man_ori.par/man_ori.dat did not converge in {0} iterations")]
    RawNotConverged(usize),
    /// The detection on a calibration image failed.
    #[error("detecting targets on {}: {source}", path.display())]
    Detect {
        /// The calibration image.
        path: PathBuf,
        /// Why.
        source: Error,
    },
    /// `use_targets` but no `<image>_targets` file.
    #[error("{}: no detections for calibration image {image} (drop --use-targets to detect on the image with detect_plate.par)", path.display())]
    NoTargets {
        /// The `_targets` file looked for.
        path: PathBuf,
        /// The calibration image's name in `cal_ori.par`.
        image: String,
    },
    /// A parameter the calibration needs is not in the set.
    #[error("{}: {what} missing (the calibration needs it)", path.display())]
    Missing {
        /// The parameter source.
        path: PathBuf,
        /// The file or YAML section.
        what: String,
    },
    /// A name in `cal_ori.par` that the caller does not allow (e.g. outside the experiment
    /// folder).
    #[error("cal_ori.par names {name:?}, outside the experiment folder: refused")]
    Refused {
        /// The name.
        name: String,
    },
    /// No backup to restore.
    #[error("{}: no backup to restore", path.display())]
    NoBackup {
        /// The backup looked for.
        path: PathBuf,
    },
}

/// Result alias of this module.
pub type Result<T> = std::result::Result<T, CalibrateError>;

/// Everything a target-plate calibration of an experiment reads, loaded once.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibSetup {
    /// The experiment folder (relative names are relative to it).
    pub exp_dir: PathBuf,
    /// The parameter source: a `.par` folder or a PyPTV 0.4 YAML file.
    pub params: PathBuf,
    /// `ptv.par`.
    pub control: ControlParams,
    /// `cal_ori.par`: body file, calibration image and `.ori` per camera.
    pub cal_ori: CalOriParams,
    /// `orient.par`: the parameters freed in the adjustment.
    pub orient: OrientParams,
    /// `sortgrid.par`: search radius, pixels.
    pub sortgrid_eps: f64,
    /// `detect_plate.par`: detection parameters of the calibration images.
    pub detect_plate: TargetParams,
    /// The calibration body (`cal_ori.par`'s `fixp_name`), world mm.
    pub body: Vec<CalPoint>,
    /// Image splitter: every camera is a view of the first calibration image, cut as
    /// PyPTV's `image_split` (PyPTV's YAML `cal_ori.cal_splitter`; a front end's
    /// `--splitter` for `.par` folders). Needs 4 cameras.
    pub splitter: bool,
    /// Detect as PyPTV 0.4.3's calibration window does: liboptv's 3x3 lowpass after the
    /// highpass (`preprocess_image(img, 1, cpar, 25)`); default PyPTV's batch highpass.
    pub gui_lowpass: bool,
}

/// The sortgrid radius PyPTV 0.4.3's calibration window uses (optv's
/// `match_detection_to_ref` default, it ignores `sortgrid.par`), pixels.
pub const PYPTV_GUI_SORTGRID_EPS: f64 = 25.0;

/// The 4 manual points of every camera: calibration-body rows (`man_ori.par`, 1-based) and
/// their clicked pixel positions (`man_ori.dat`, `None` when there is no such file).
#[derive(Debug, Clone, PartialEq)]
pub struct ManualPoints {
    /// Per camera, 4 one-based rows of the calibration body.
    pub rows: Vec<[usize; 4]>,
    /// Per camera, the 4 pixel positions, in `rows` order.
    pub clicks: Option<Vec<[(f64, f64); 4]>>,
}

/// How the adjustment is run ([`CalibSetup::calibrate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateOptions {
    /// Robust mode ([`calibrate_plate_robust`]) instead of liboptv's sortgrid + orient.
    pub robust: bool,
    /// Robust mode: drop points beyond K robust standard deviations after the final fit.
    pub reject_outliers: Option<f64>,
    /// Weight of the pseudo-observations tying the freed parameters to their start (1:
    /// liboptv's).
    pub free_prior_weight: f64,
}

impl Default for PlateOptions {
    fn default() -> Self {
        PlateOptions {
            robust: false,
            reject_outliers: None,
            free_prior_weight: 1.0,
        }
    }
}

/// What [`CalibSetup::write_camera`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// The `.ori` file.
    pub ori: PathBuf,
    /// The `.addpar` file.
    pub addpar: PathBuf,
    /// The residual plot, when a result was given.
    pub svg: Option<PathBuf>,
    /// Backups made of the files replaced.
    pub backups: Vec<PathBuf>,
}

/// The names of the 16 calibration parameters in [`values`] order, with their units.
pub const PARAM_NAMES: [(&str, &str); 16] = [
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

/// The 16 calibration parameters of `c` in [`PARAM_NAMES`] order.
pub fn values(c: &Calibration) -> [f64; 16] {
    let (e, a) = (&c.ext, &c.added);
    [
        e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa, c.int.cc, c.int.xh, c.int.yh, a.k1, a.k2, a.k3,
        a.p1, a.p2, a.scx, a.she,
    ]
}

/// `c` with the 16 parameters set from `v` ([`PARAM_NAMES`] order), the rotation matrix
/// recomputed.
pub fn with_values(c: &Calibration, v: &[f64; 16]) -> Calibration {
    let mut c = *c;
    (c.ext.x0, c.ext.y0, c.ext.z0) = (v[0], v[1], v[2]);
    (c.ext.omega, c.ext.phi, c.ext.kappa) = (v[3], v[4], v[5]);
    (c.int.cc, c.int.xh, c.int.yh) = (v[6], v[7], v[8]);
    let a = &mut c.added;
    (a.k1, a.k2, a.k3, a.p1, a.p2, a.scx, a.she) = (v[9], v[10], v[11], v[12], v[13], v[14], v[15]);
    c.ext.update_rotation();
    c
}

/// Which of the 16 parameters `flags` frees (the exterior six always).
pub fn freed(f: &OrientParams) -> [bool; 16] {
    [
        true, true, true, true, true, true, f.ccflag, f.xhflag, f.yhflag, f.k1flag, f.k2flag,
        f.k3flag, f.p1flag, f.p2flag, f.scxflag, f.sheflag,
    ]
}

/// `name` in the parameter folder when it is there, else in the experiment folder (where
/// older experiments keep `man_ori.par`/`man_ori.dat`).
fn man_ori_file(exp: &Path, params: &Path, name: &str) -> PathBuf {
    let p = params.join(name);
    if p.exists() {
        p
    } else {
        exp.join(name)
    }
}

/// The names of the files written for camera `cam`: `.ori`, `.addpar`, residual plot.
fn written_names(co: &CalOriParams, cam: usize) -> Vec<String> {
    let o = &co.ori_names[cam];
    let svg = match o.strip_suffix(".ori") {
        Some(stem) => format!("{stem}.residuals.svg"),
        None => format!("{o}.residuals.svg"),
    };
    vec![o.clone(), co.addpar_name(cam), svg]
}

fn missing(path: &Path, what: &str) -> CalibrateError {
    CalibrateError::Missing {
        path: path.to_path_buf(),
        what: what.to_string(),
    }
}

impl CalibSetup {
    /// Reads the calibration inputs of the experiment `exp_dir` from `params` (a `.par`
    /// folder or a PyPTV 0.4 YAML file).
    pub fn load(exp_dir: &Path, params: &Path) -> Result<CalibSetup> {
        Self::load_checked(exp_dir, params, &|_| true)
    }

    /// As [`CalibSetup::load`], but every file name of `cal_ori.par` (the body, the
    /// calibration images, the `.ori` files, and the `.addpar` and residual-plot names made
    /// from them) must pass `allow` before any of them is read
    /// ([`CalibrateError::Refused`]).
    pub fn load_checked(
        exp_dir: &Path,
        params: &Path,
        allow: &dyn Fn(&str) -> bool,
    ) -> Result<CalibSetup> {
        let mut splitter = false;
        let (control, cal_ori, orient, sortgrid_eps, detect_plate) = if params.is_file() {
            let ps = ParameterSet::load(params)?;
            splitter = ps.cal_ori.as_ref().is_some_and(|c| c.cal_splitter);
            let n = ps.control.num_cams;
            let co = ps
                .cal_ori
                .as_ref()
                .ok_or_else(|| missing(params, "cal_ori"))?;
            if co.img_cal_name.len() < n || co.img_ori.len() < n {
                return Err(Error::invalid(
                    "cal_ori",
                    format!(
                        "{}: fewer than {n} calibration images / .ori names",
                        params.display()
                    ),
                )
                .into());
            }
            let cal_ori = CalOriParams {
                fixp_name: co.fixp_name.clone(),
                img_names: co.img_cal_name[..n].to_vec(),
                ori_names: co.img_ori[..n].to_vec(),
                tiff_flag: co.tiff_flag,
                pair_flag: co.pair_flag,
                chfield: co.chfield,
            };
            let orient = ps.orient.ok_or_else(|| missing(params, "orient"))?;
            let sg = ps
                .sortgrid
                .as_ref()
                .ok_or_else(|| missing(params, "sortgrid"))?;
            if sg.radius <= 0 {
                return Err(Error::invalid(
                    "sortgrid.radius",
                    format!(
                        "{}: must be a positive number of pixels, is {}",
                        params.display(),
                        sg.radius
                    ),
                )
                .into());
            }
            let tpar = ps
                .detect_plate
                .clone()
                .ok_or_else(|| missing(params, "detect_plate"))?;
            (
                ps.control.clone(),
                cal_ori,
                orient,
                f64::from(sg.radius),
                tpar,
            )
        } else {
            let control = read_control_par(&params.join("ptv.par"))?;
            let n = control.num_cams;
            (
                control,
                read_cal_ori_par(&params.join("cal_ori.par"), n)?,
                read_orient_par(&params.join("orient.par"))?,
                read_sortgrid_par(&params.join("sortgrid.par"))?,
                read_target_par(&params.join("detect_plate.par"))?,
            )
        };
        let derived: Vec<String> = (0..cal_ori.ori_names.len())
            .flat_map(|k| written_names(&cal_ori, k))
            .collect();
        let names = std::iter::once(&cal_ori.fixp_name)
            .chain(&cal_ori.img_names)
            .chain(&derived);
        for n in names {
            if !allow(n) {
                return Err(CalibrateError::Refused { name: n.clone() });
            }
        }
        let body = read_calblock(&exp_dir.join(&cal_ori.fixp_name))?;
        Ok(CalibSetup {
            exp_dir: exp_dir.to_path_buf(),
            params: params.to_path_buf(),
            control,
            cal_ori,
            orient,
            sortgrid_eps,
            detect_plate,
            body,
            splitter,
            gui_lowpass: false,
        })
    }

    /// Number of cameras.
    pub fn num_cams(&self) -> usize {
        self.control.num_cams
    }

    /// The calibration body's positions, world mm.
    pub fn fix(&self) -> Vec<Vec3> {
        self.body.iter().map(|p| p.pos).collect()
    }

    /// Camera `cam`'s `.ori` file.
    pub fn ori_path(&self, cam: usize) -> PathBuf {
        self.exp_dir.join(&self.cal_ori.ori_names[cam])
    }

    /// Camera `cam`'s `.addpar` file.
    pub fn addpar_path(&self, cam: usize) -> PathBuf {
        self.exp_dir.join(self.cal_ori.addpar_name(cam))
    }

    /// Camera `cam`'s calibration image (with a splitter: the first camera's, which holds
    /// every view).
    pub fn image_path(&self, cam: usize) -> PathBuf {
        self.exp_dir
            .join(&self.cal_ori.img_names[if self.splitter { 0 } else { cam }])
    }

    /// Camera `cam`'s residual plot: the `.ori` name with `.residuals.svg` for `.ori`.
    pub fn svg_path(&self, cam: usize) -> PathBuf {
        let o = &self.cal_ori.ori_names[cam];
        self.exp_dir.join(match o.strip_suffix(".ori") {
            Some(stem) => format!("{stem}.residuals.svg"),
            None => format!("{o}.residuals.svg"),
        })
    }

    /// The files [`CalibSetup::write_camera`] may write for camera `cam`, as names relative
    /// to the experiment folder (for a front end's checks).
    pub fn written_names(&self, cam: usize) -> Vec<String> {
        written_names(&self.cal_ori, cam)
    }

    /// Camera `cam`'s current calibration (`.ori` + `.addpar`).
    pub fn read_calibration(&self, cam: usize) -> Result<Calibration> {
        Ok(read_calibration(
            &self.ori_path(cam),
            Some(&self.addpar_path(cam)),
        )?)
    }

    /// Camera `cam`'s calibration image as 8-bit grey values (16-bit images scaled as
    /// PyPTV does).
    pub fn image(&self, cam: usize) -> Result<GreyImage<u8>> {
        if self.splitter && self.num_cams() != 4 {
            return Err(Error::invalid(
                "splitter",
                format!(
                    "an image splitter has 4 views, ptv.par has {} cameras",
                    self.num_cams()
                ),
            )
            .into());
        }
        Ok(read_view(
            &self.image_path(cam),
            cam,
            self.splitter,
            self.control.imx,
            self.control.imy,
        )?
        .into_u8_pyptv())
    }

    /// The detections on camera `cam`'s calibration image with `tpar` (`detect_plate.par`
    /// or values tried in its place), highpassed when `highpass` (`None`: as `ptv.par`'s
    /// `hp_flag`), y-sorted; or with `use_targets` the `<image>_targets` file.
    pub fn detect(
        &self,
        cam: usize,
        tpar: &TargetParams,
        highpass: Option<bool>,
        use_targets: bool,
    ) -> Result<Vec<Target>> {
        let img = &self.cal_ori.img_names[if self.splitter { 0 } else { cam }];
        if use_targets {
            let p = self.exp_dir.join(format!("{img}_targets"));
            if !p.exists() {
                return Err(CalibrateError::NoTargets {
                    path: p,
                    image: img.clone(),
                });
            }
            return Ok(read_targets(&p)?);
        }
        let image = self.image(cam)?;
        let mut cpar = self.control.clone();
        if let Some(hp) = highpass {
            cpar.hp_flag = hp;
        }
        if self.gui_lowpass && cpar.hp_flag {
            let hp = prepare_image(
                &image,
                PYPTV_HIGHPASS_SIZE,
                &HighpassFilter::Lowpass3,
                cpar.chfield,
            )
            .map_err(|source| CalibrateError::Detect {
                path: self.image_path(cam),
                source,
            })?;
            cpar.hp_flag = false;
            return detect_in_image(&hp, None, &cpar, tpar, cam, &DetectOptions::default())
                .map_err(|source| CalibrateError::Detect {
                    path: self.image_path(cam),
                    source,
                });
        }
        detect_in_image(&image, None, &cpar, tpar, cam, &DetectOptions::default()).map_err(
            |source| CalibrateError::Detect {
                path: self.image_path(cam),
                source,
            },
        )
    }

    /// The rows of `man_ori.par`, and the clicks of `man_ori.dat` / YAML
    /// `man_ori_coordinates` when there are any.
    pub fn manual_points(&self) -> Result<ManualPoints> {
        let n = self.num_cams();
        if self.params.is_file() {
            let ps = ParameterSet::load(&self.params)?;
            let nr = ps
                .man_ori
                .as_ref()
                .ok_or_else(|| missing(&self.params, "man_ori"))?;
            if nr.nr.len() < 4 * n {
                return Err(Error::invalid(
                    "man_ori.nr",
                    format!("4 point numbers per camera, {n} cameras"),
                )
                .into());
            }
            let mut rows = Vec::with_capacity(n);
            for cam in 0..n {
                let mut r = [0usize; 4];
                for (k, v) in r.iter_mut().enumerate() {
                    let x = nr.nr[4 * cam + k];
                    if x < 1 {
                        return Err(Error::invalid(
                            "man_ori.nr",
                            format!(
                                "camera {}: {x} is not a 1-based row of the calibration body",
                                cam + 1
                            ),
                        )
                        .into());
                    }
                    *v = x as usize;
                }
                rows.push(r);
            }
            let clicks = ps.man_ori_coordinates.as_ref().and_then(|m| {
                (m.cameras.len() >= n).then(|| {
                    m.cameras[..n]
                        .iter()
                        .map(|c| c.map(|[x, y]| (x, y)))
                        .collect()
                })
            });
            return Ok(ManualPoints { rows, clicks });
        }
        let pp = man_ori_file(&self.exp_dir, &self.params, "man_ori.par");
        let dp = man_ori_file(&self.exp_dir, &self.params, "man_ori.dat");
        let rows = parse_man_ori_par(&pp, &read_text(&pp)?, n)?;
        let clicks = if dp.exists() {
            Some(parse_man_ori_dat(&dp, &read_text(&dp)?, n)?)
        } else {
            None
        };
        Ok(ManualPoints { rows, clicks })
    }

    /// Where [`CalibSetup::save_clicks`] writes: `man_ori.dat` where it is read from (the
    /// parameter folder, else the experiment folder when it is there, else the parameter
    /// folder), or the YAML file.
    pub fn clicks_path(&self) -> PathBuf {
        if self.params.is_file() {
            self.params.clone()
        } else {
            let p = self.params.join("man_ori.dat");
            let e = self.exp_dir.join("man_ori.dat");
            if !p.exists() && e.exists() {
                e
            } else {
                p
            }
        }
    }

    /// Writes the 4 clicked points of every camera (`man_ori.par` order, pixels) to
    /// `man_ori.dat` or the YAML's `man_ori_coordinates`, atomically, the old file kept as
    /// `.bck`. Returns the file written and its backup.
    pub fn save_clicks(&self, clicks: &[[(f64, f64); 4]]) -> Result<(PathBuf, Option<PathBuf>)> {
        let n = self.num_cams();
        if clicks.len() != n
            || clicks
                .iter()
                .flatten()
                .any(|p| !(p.0.is_finite() && p.1.is_finite()))
        {
            return Err(Error::invalid(
                "clicks",
                format!("4 finite pixel positions for each of the {n} cameras"),
            )
            .into());
        }
        let path = self.clicks_path();
        let bytes = if self.params.is_file() {
            let mut ps = ParameterSet::load(&self.params)?;
            let mut cams: Vec<[[f64; 2]; 4]> =
                clicks.iter().map(|c| c.map(|(x, y)| [x, y])).collect();
            // PyPTV keeps 4 camera slots: slots past num_cams stay as they were.
            if let Some(old) = &ps.man_ori_coordinates {
                cams.extend(old.cameras.iter().skip(n).copied());
            }
            ps.man_ori_coordinates = Some(ManOriCoordinates { cameras: cams });
            ps.to_yaml()?.into_bytes()
        } else {
            let mut s = String::new();
            for p in clicks.iter().flatten() {
                s.push_str(&format!("{:.6} {:.6}\n", p.0, p.1));
            }
            s.into_bytes()
        };
        let backup = write_atomic_with_backup(&path, &bytes)?;
        Ok((path, backup))
    }

    /// The calibration-body points of camera `cam`'s manual rows.
    pub fn manual_fix(&self, rows: &[usize; 4]) -> Result<[Vec3; 4]> {
        Ok(man_ori_fix(&self.body, rows)?)
    }

    /// liboptv's raw orientation of `start` from the 4 manual points (`rows` of the body
    /// seen at `clicks`, pixels).
    pub fn raw_orientation(
        &self,
        start: &Calibration,
        rows: &[usize; 4],
        clicks: &[(f64, f64); 4],
    ) -> Result<Calibration> {
        let fix4 = self.manual_fix(rows)?;
        let r =
            raw_orient(start, &self.control, &fix4, clicks).map_err(CalibrateError::RawOrient)?;
        if !r.converged {
            return Err(CalibrateError::RawNotConverged(r.iterations));
        }
        Ok(r.cal)
    }

    /// The initial pose from the 4 manual points alone
    /// ([`pose_from_points`](crate::calibration::pose_from_points): perspective-n-point, then
    /// refraction): `start`'s exterior is ignored (a default `.ori` works), its interior
    /// orientation and glass vector are used.
    pub fn pose_from_clicks(
        &self,
        start: &Calibration,
        rows: &[usize; 4],
        clicks: &[(f64, f64); 4],
    ) -> Result<Calibration> {
        let fix4 = self.manual_fix(rows)?;
        crate::calibration::pose_from_points(start, &self.control, &fix4, clicks)
            .map_err(CalibrateError::Pose)
    }

    /// The distance of each click from the projection of its point (`man_ori.par` rows)
    /// with `cal`, pixels.
    pub fn click_residuals(
        &self,
        cal: &Calibration,
        rows: &[usize; 4],
        clicks: &[(f64, f64); 4],
    ) -> Result<Vec<f64>> {
        let fix4 = self.manual_fix(rows)?;
        Ok(crate::calibration::click_residuals_px(
            cal,
            &self.control,
            &fix4,
            clicks,
        ))
    }

    /// sortgrid + orient (liboptv's, or the robust mode) of camera `start` against the
    /// detections `det`, with the parameters freed by `flags` (`orient.par` or others).
    pub fn calibrate(
        &self,
        start: &Calibration,
        det: &[Target],
        flags: &OrientParams,
        opts: &PlateOptions,
    ) -> Result<PlateResult> {
        let fix = self.fix();
        Ok(if opts.robust {
            let o = RobustOptions {
                eps: self.sortgrid_eps,
                final_reject_k: opts.reject_outliers,
                free_prior_weight: opts.free_prior_weight,
                ..RobustOptions::default()
            };
            calibrate_plate_robust(start, &self.control, &fix, det, flags, &o)?
        } else {
            let o = OrientOptions {
                free_prior_weight: opts.free_prior_weight,
                ..OrientOptions::default()
            };
            calibrate_plate(
                start,
                &self.control,
                &fix,
                det,
                self.sortgrid_eps,
                flags,
                &o,
            )?
        })
    }

    /// RMS of the result's pixel residuals.
    pub fn rms_px(&self, r: &PlateResult) -> f64 {
        rms(&r.pixel_residuals(&self.control, &self.fix()))
    }

    /// Writes camera `cam`'s calibration `cal` (`.ori`/`.addpar`, the old ones kept as
    /// `.bck`, atomically) and, with a `result`, its residual plot (vectors magnified
    /// `plot_scale` times).
    pub fn write_camera(
        &self,
        cam: usize,
        cal: &Calibration,
        result: Option<&PlateResult>,
        plot_scale: f64,
    ) -> Result<Written> {
        let (ori, addpar) = (self.ori_path(cam), self.addpar_path(cam));
        let backups = write_calibration(cal, &ori, &addpar)?;
        let svg = match result {
            None => None,
            Some(r) => {
                let svg = self.svg_path(cam);
                let rejected: Vec<(f64, f64)> =
                    r.rejected.iter().map(|&(_, x, y)| (x, y)).collect();
                let text = residual_svg(
                    self.control.imx,
                    self.control.imy,
                    &format!("cam{}", cam + 1),
                    &r.pixel_residuals(&self.control, &self.fix()),
                    &rejected,
                    plot_scale,
                );
                write_atomic(&svg, text.as_bytes())?;
                Some(svg)
            }
        };
        Ok(Written {
            ori,
            addpar,
            svg,
            backups,
        })
    }

    /// Whether camera `cam` has a `.ori` backup to restore.
    pub fn has_backup(&self, cam: usize) -> bool {
        backup_path(&self.ori_path(cam)).exists()
    }

    /// Puts camera `cam`'s backups (`.ori.bck`, and `.addpar.bck` when there is one) back in
    /// place, atomically; the replaced files become the new backups, so a second restore
    /// undoes the first. Returns the files restored.
    pub fn restore_backup(&self, cam: usize) -> Result<Vec<PathBuf>> {
        let ori = self.ori_path(cam);
        let ob = backup_path(&ori);
        if !ob.exists() {
            return Err(CalibrateError::NoBackup { path: ob });
        }
        let add = self.addpar_path(cam);
        let ab = backup_path(&add);
        // Check the backups parse before anything is replaced.
        read_calibration(&ob, ab.exists().then_some(ab.as_path()))?;
        let mut done = Vec::new();
        for (file, bck) in [(&ori, &ob), (&add, &ab)] {
            if !bck.exists() {
                continue;
            }
            let old = std::fs::read(bck).map_err(|e| Error::io(bck, e))?;
            if file.exists() {
                let cur = std::fs::read(file).map_err(|e| Error::io(file, e))?;
                write_atomic(bck, &cur)?;
            }
            write_atomic(file, &old)?;
            done.push(file.clone());
        }
        Ok(done)
    }
}

/// What [`CalibSetup::dumbbell`] found and computed.
#[derive(Debug, Clone, PartialEq)]
pub struct DumbbellRun {
    /// Frames with exactly 2 targets in every camera.
    pub two_target_frames: usize,
    /// Frames used (ends paired, length within `dumbbell.par`'s accepted deviation).
    pub used: usize,
    /// Frames dropped for their length.
    pub dropped: usize,
    /// `dumbbell.par`.
    pub par: crate::formats::calblock::DumbbellPar,
    /// The calibrations before (the current `.ori`/`.addpar`).
    pub before: Vec<Calibration>,
    /// The adjustment.
    pub result: crate::calibration::DumbbellResult,
}

impl CalibSetup {
    /// Dumbbell calibration (`openptv calibrate --dumbbell`) from `cals` (one per camera):
    /// the frames of `sequence.par` (every `dumbbell.par` step-th) whose `_targets` files
    /// hold exactly 2 targets in every camera, ends paired, kept when the reconstructed
    /// length is within `dumbbell.par`'s deviation of its length; refines every camera but
    /// `fixed_cam` (0-based). Needs a `.par` folder (`sequence.par`, `dumbbell.par`).
    pub fn dumbbell(&self, cals: &[Calibration], fixed_cam: usize) -> Result<DumbbellRun> {
        use crate::calibration::{calibrate_dumbbell, pair_dumbbell_ends, DumbbellOptions};
        use crate::formats::experiment::{short_base, splitter_target_bases};
        use crate::formats::targets::targets_path;
        use crate::reconstruction::point_position;
        use crate::transforms::pixel_to_flat;

        let (n, cpar, exp) = (self.num_cams(), &self.control, &self.exp_dir);
        if self.params.is_file() {
            return Err(missing(
                &self.params,
                "dumbbell.par and sequence.par in a .par folder",
            ));
        }
        let seq = crate::formats::par::read_sequence_par(&self.params.join("sequence.par"), n)?;
        let dp = self.params.join("dumbbell.par");
        let db = crate::formats::calblock::parse_dumbbell_par(&dp, &read_text(&dp)?)?;
        let bases: Vec<String> = if self.splitter {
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
                    return Err(Error::invalid(
                        "dumbbell frames",
                        format!(
                            "{}: missing targets of frame {frame} (run `openptv detect` first)",
                            p.display()
                        ),
                    )
                    .into());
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
                if let Some(f) = pair_dumbbell_ends(cals, cpar, &per_cam) {
                    let tri = |end: &[Option<(f64, f64)>]| {
                        let flat: Vec<_> = end
                            .iter()
                            .zip(cals)
                            .map(|(p, c)| p.map(|(x, y)| pixel_to_flat(x, y, cpar, c, 1e-5)))
                            .collect();
                        point_position(&flat, cals, &cpar.mm).map(|r| r.0)
                    };
                    match (tri(&f.a), tri(&f.b)) {
                        (Some(a), Some(b))
                            if (crate::vec3::norm(crate::vec3::sub(a, b)) - db.scale).abs()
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
        let opts = DumbbellOptions {
            length: db.scale,
            fixed_cam,
            max_iter: db.niter.max(1),
            ..DumbbellOptions::default()
        };
        let result = calibrate_dumbbell(cals, cpar, &frames, &opts)?;
        Ok(DumbbellRun {
            two_target_frames: two,
            used: frames.len(),
            dropped,
            par: db,
            before: cals.to_vec(),
            result,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cavity_copy() -> tempfile::TempDir {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
        let d = tempfile::tempdir().unwrap();
        for sub in ["parameters", "cal"] {
            std::fs::create_dir_all(d.path().join(sub)).unwrap();
            for e in std::fs::read_dir(src.join(sub)).unwrap() {
                let e = e.unwrap();
                if e.file_type().unwrap().is_file() {
                    std::fs::copy(e.path(), d.path().join(sub).join(e.file_name())).unwrap();
                }
            }
        }
        let yaml = "parameters_Run1.yaml";
        std::fs::copy(src.join(yaml), d.path().join(yaml)).unwrap();
        d
    }

    #[test]
    fn par_and_yaml_setups_agree_on_test_cavity() {
        let d = cavity_copy();
        let a = CalibSetup::load(d.path(), &d.path().join("parameters")).unwrap();
        let b = CalibSetup::load(d.path(), &d.path().join("parameters_Run1.yaml")).unwrap();
        assert_eq!(a.num_cams(), 4);
        assert_eq!(a.body.len(), 73);
        assert_eq!(a.cal_ori, b.cal_ori);
        assert_eq!(a.orient, b.orient);
        assert_eq!(a.sortgrid_eps, b.sortgrid_eps);
        assert_eq!(a.detect_plate, b.detect_plate);
        let (ma, mb) = (a.manual_points().unwrap(), b.manual_points().unwrap());
        assert_eq!(ma.rows, mb.rows);
        assert_eq!(ma.rows[0], [3, 5, 72, 73]);
        assert!(ma.clicks.is_some());
    }

    #[test]
    fn clicks_round_trip_with_backup_in_both_formats() {
        let d = cavity_copy();
        for params in ["parameters", "parameters_Run1.yaml"] {
            let s = CalibSetup::load(d.path(), &d.path().join(params)).unwrap();
            let old = s.manual_points().unwrap().clicks.unwrap();
            let mut new = old.clone();
            new[1][2] = (123.25, 456.5);
            let (path, bck) = s.save_clicks(&new).unwrap();
            assert_eq!(path, s.clicks_path());
            assert!(bck.unwrap().exists());
            assert_eq!(s.manual_points().unwrap().clicks.unwrap(), new);
            assert!(s.save_clicks(&new[..3]).is_err());
        }
    }

    #[test]
    fn restore_swaps_the_backups() {
        let d = cavity_copy();
        let s = CalibSetup::load(d.path(), &d.path().join("parameters")).unwrap();
        assert!(!s.has_backup(0));
        assert!(matches!(
            s.restore_backup(0),
            Err(CalibrateError::NoBackup { .. })
        ));
        let old = std::fs::read(s.ori_path(0)).unwrap();
        let mut c = s.read_calibration(0).unwrap();
        c.ext.x0 += 1.0;
        s.write_camera(0, &c, None, 20.0).unwrap();
        assert!(s.has_backup(0));
        assert_ne!(std::fs::read(s.ori_path(0)).unwrap(), old);
        s.restore_backup(0).unwrap();
        assert_eq!(std::fs::read(s.ori_path(0)).unwrap(), old);
        assert!((s.read_calibration(0).unwrap().ext.x0 - (c.ext.x0 - 1.0)).abs() < 1e-6);
    }
}
