//! An experiment folder as liboptv and PyPTV lay it out: `parameters/*.par`, `cal/*.ori`,
//! images named by `sequence.par`.

use std::fmt;
use std::path::{Path, PathBuf};

use super::parameter_set::ParameterSet;
use super::{ori, par};
use crate::camera::Calibration;
use crate::error::Result;
use crate::formats::image::{read_image_sized, read_split_view, Image};
use crate::params::{ControlParams, SequenceParams, TargetParams, TrackParams, VolumeParams};

/// The parameters and calibrations of an experiment, loaded from its folder.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// The experiment folder; relative names in the parameter files are relative to it.
    pub dir: PathBuf,
    /// The parameter source: a folder (`parameters/` by default) or a PyPTV 0.4 YAML file.
    pub params_dir: PathBuf,
    /// `ptv.par`.
    pub control: ControlParams,
    /// `sequence.par`.
    pub sequence: SequenceParams,
    /// `criteria.par`.
    pub volume: VolumeParams,
    /// `targ_rec.par`.
    pub targets: TargetParams,
    /// `track.par`.
    pub track: TrackParams,
    /// One calibration per camera, from `ptv.par`'s calibration base names + `.ori`/`.addpar`.
    pub cals: Vec<Calibration>,
    /// Image splitter (PyPTV's YAML `ptv.splitter`; `--splitter` for `.par` folders): one
    /// sensor behind a four-view splitter. Each image (camera 1's name in `sequence.par`)
    /// holds the four views, each `ptv.par`'s `imx` x `imy`, cut as PyPTV's
    /// `image_split(img, order=[0, 1, 3, 2])`: cameras 1..4 are the top-left, top-right,
    /// bottom-right and bottom-left quadrants ([`crate::formats::image::split_view`]).
    /// The `_targets` of camera K are `<folder of camera 1's image name>/camK.` (PyPTV's
    /// `ParameterManager.get_target_filenames`).
    pub splitter: bool,
    /// Calibration splitter (PyPTV's YAML `cal_ori.cal_splitter`; `--splitter` for `.par`
    /// folders): the four views are cut the same way from the first calibration image of
    /// `cal_ori.par`.
    pub cal_splitter: bool,
    /// What the loader went on past as liboptv does (which prints a line and goes on), in
    /// camera order; the library prints nothing, front ends show these.
    pub warnings: Vec<LoadWarning>,
}

/// Something an experiment folder lacks that liboptv goes on without (printing a line): the
/// experiment loads as liboptv loads it, and front ends show the warning.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LoadWarning {
    /// Camera `cam`'s (0-based) `.addpar` does not exist: the camera is used without
    /// distortion (k1..k3, p1, p2 = 0, scx = 1, she = 0), as liboptv's `read_calibration`.
    MissingAddpar {
        /// The camera, 0-based.
        cam: usize,
        /// The `.addpar` file looked for.
        path: PathBuf,
    },
}

impl fmt::Display for LoadWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LoadWarning::MissingAddpar { cam, path } => write!(
                f,
                "{}: not found; camera {} is used without distortion (as liboptv)",
                path.display(),
                cam + 1
            ),
        }
    }
}

impl Experiment {
    /// Loads `dir` with the parameter folder `dir/parameters`.
    pub fn load(dir: &Path) -> Result<Experiment> {
        Self::load_with_params(dir, &dir.join("parameters"))
    }

    /// Loads `dir` with an explicit parameter source: a folder (PyPTV's `parametersRun1`,
    /// ...) or a PyPTV 0.4 YAML file (`parameters_Run1.yaml`). A folder is read as before
    /// (only the five files a sequence needs); see [`Experiment::from_parameter_set`].
    pub fn load_with_params(dir: &Path, params_dir: &Path) -> Result<Experiment> {
        if params_dir.is_file() {
            let ps = ParameterSet::load(params_dir)?;
            return Self::from_parameter_set(dir, params_dir, &ps);
        }
        let control = par::read_control_par(&params_dir.join("ptv.par"))?;
        let n = control.num_cams;
        let sequence = par::read_sequence_par(&params_dir.join("sequence.par"), n)?;
        let volume = par::read_volume_par(&params_dir.join("criteria.par"))?;
        let targets = par::read_target_par(&params_dir.join("targ_rec.par"))?;
        let track = par::read_track_par(&params_dir.join("track.par"))?;
        let (cals, warnings) = read_cals(dir, &control)?;
        Ok(Experiment {
            dir: dir.to_path_buf(),
            params_dir: params_dir.to_path_buf(),
            control,
            sequence,
            volume,
            targets,
            track,
            cals,
            splitter: false,
            cal_splitter: false,
            warnings,
        })
    }

    /// An experiment in `dir` with the parameters `ps` (loaded from `params_source`, a folder
    /// or a YAML file, kept as [`Experiment::params_dir`]); reads the calibrations.
    pub fn from_parameter_set(
        dir: &Path,
        params_source: &Path,
        ps: &ParameterSet,
    ) -> Result<Experiment> {
        let (cals, warnings) = read_cals(dir, &ps.control)?;
        Ok(Experiment {
            dir: dir.to_path_buf(),
            params_dir: params_source.to_path_buf(),
            control: ps.control.clone(),
            sequence: ps.sequence.clone(),
            volume: ps.criteria,
            targets: ps.targ_rec.clone(),
            track: ps.track,
            cals,
            splitter: ps.splitter,
            cal_splitter: ps.cal_ori.as_ref().is_some_and(|c| c.cal_splitter),
            warnings,
        })
    }

    /// Image file of camera `cam` (0-based) at `frame`: `sequence.par`'s base name formatted
    /// as PyPTV does (`%d`, `%05d`, ... patterns) or, for a plain prefix, prefix + frame.
    /// With [`Experiment::splitter`] every camera's image is camera 1's (it holds the views).
    pub fn image_path(&self, cam: usize, frame: i32) -> PathBuf {
        let cam = if self.splitter { 0 } else { cam };
        self.dir
            .join(format_frame_name(&self.sequence.img_base_names[cam], frame))
    }

    /// Camera `cam`'s (0-based) image of `frame`, `imx` x `imy` pixels: the file
    /// [`Experiment::image_path`] names, or with [`Experiment::splitter`] the camera's view
    /// cut from it (the file must then be `2 imx` x `2 imy`). Errors name the file.
    pub fn read_camera_image(&self, cam: usize, frame: i32) -> Result<Image> {
        let path = self.image_path(cam, frame);
        read_view(
            &path,
            cam,
            self.splitter,
            self.control.imx,
            self.control.imy,
        )
    }

    /// The `_targets` base of every camera, relative to the experiment folder: PyPTV's short
    /// base of the image name (`img/cam1.` for `img/cam1.%d`), or with
    /// [`Experiment::splitter`] `<folder of camera 1's image name>/camK.` as PyPTV 0.4.3
    /// names the views' targets (`img/cam1.1000001_targets`, ...).
    pub fn target_bases(&self) -> Vec<String> {
        if self.splitter {
            return splitter_target_bases(&self.sequence.img_base_names[0], self.control.num_cams);
        }
        self.sequence
            .img_base_names
            .iter()
            .map(|b| short_base(b))
            .collect()
    }
}

/// The image of camera `cam` (0-based) in `path`, `imx` x `imy`: the whole file, or with
/// `splitter` the camera's view of a `2 imx` x `2 imy` file
/// ([`crate::formats::image::split_view`]).
pub fn read_view(path: &Path, cam: usize, splitter: bool, imx: usize, imy: usize) -> Result<Image> {
    if splitter {
        read_split_view(path, cam, imx, imy)
    } else {
        read_image_sized(path, imx, imy)
    }
}

/// PyPTV 0.4.3's `_targets` bases of the `n` views of a splitter experiment whose image
/// name is `base` (`img/C001H001S000%d.tif` -> `img/cam1.`, `img/cam2.`, ...): the folder of
/// the image name joined with `camK`, plus the `.` PyPTV's `write_targets` puts before the
/// frame number.
pub fn splitter_target_bases(base: &str, n: usize) -> Vec<String> {
    let parent = Path::new(base)
        .parent()
        .map(|p| p.to_string_lossy().into_owned())
        .unwrap_or_default();
    (1..=n)
        .map(|k| {
            if parent.is_empty() {
                format!("cam{k}.")
            } else {
                format!("{parent}/cam{k}.")
            }
        })
        .collect()
}

/// One calibration per camera: `dir/<cal base>.ori` and `.addpar`.
fn read_cals(dir: &Path, control: &ControlParams) -> Result<(Vec<Calibration>, Vec<LoadWarning>)> {
    let mut cals = Vec::with_capacity(control.num_cams);
    let mut warnings = Vec::new();
    for (cam, base) in control.cal_img_base_names.iter().enumerate() {
        let (cal, warning) = read_camera_calibration(dir, base, cam)?;
        cals.push(cal);
        warnings.extend(warning);
    }
    Ok((cals, warnings))
}

/// Camera `cam`'s calibration as liboptv reads it: `dir/<base>.ori` (required) and
/// `dir/<base>.addpar`; a missing `.addpar` means no distortion and comes back as a
/// [`LoadWarning::MissingAddpar`] (a malformed one is an error).
pub fn read_camera_calibration(
    dir: &Path,
    base: &str,
    cam: usize,
) -> Result<(Calibration, Option<LoadWarning>)> {
    let ori_path = dir.join(format!("{base}.ori"));
    let add_path = dir.join(format!("{base}.addpar"));
    if add_path.exists() {
        return Ok((ori::read_calibration(&ori_path, Some(&add_path))?, None));
    }
    let cal = ori::read_calibration(&ori_path, None)?;
    Ok((
        cal,
        Some(LoadWarning::MissingAddpar {
            cam,
            path: add_path,
        }),
    ))
}

/// Formats an image base name with a frame number: a printf integer pattern (`%d`, `%5d`,
/// `%05d`) is replaced by the number; without a pattern the number is appended.
pub fn format_frame_name(base: &str, frame: i32) -> String {
    if let Some(start) = base.find('%') {
        let rest = &base[start + 1..];
        if let Some(dpos) = rest.find('d') {
            let spec = &rest[..dpos];
            if spec.chars().all(|c| c.is_ascii_digit()) {
                let zero = spec.starts_with('0');
                let width: usize = spec.trim_start_matches('0').parse().unwrap_or(0);
                let num = if zero {
                    format!("{frame:0width$}")
                } else {
                    format!("{frame:width$}")
                };
                return format!("{}{}{}", &base[..start], num, &rest[dpos + 1..]);
            }
        }
    }
    format!("{base}{frame}")
}

/// PyPTV's short base of a sequence name: the printf pattern removed (`img/cam1.%d` ->
/// `img/cam1.`); used to name `_targets` files.
pub fn short_base(base: &str) -> String {
    if base.contains('%') {
        base.replace("%05d", "")
            .replace("%04d", "")
            .replace("%d", "")
    } else {
        base.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_names() {
        assert_eq!(format_frame_name("img/cam1.%d", 10001), "img/cam1.10001");
        assert_eq!(
            format_frame_name("img/cam1_%05d.tif", 42),
            "img/cam1_00042.tif"
        );
        assert_eq!(format_frame_name("img/cam1.", 7), "img/cam1.7");
        assert_eq!(short_base("img/cam1.%d"), "img/cam1.");
    }

    #[test]
    fn yaml_parameters_give_the_same_experiment() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
        let a = Experiment::load(&dir).unwrap();
        let b = Experiment::load_with_params(&dir, &dir.join("parameters_Run1.yaml")).unwrap();
        assert_eq!(a.control, b.control);
        assert_eq!(a.sequence, b.sequence);
        assert_eq!(a.volume, b.volume);
        assert_eq!(a.targets, b.targets);
        assert_eq!(a.track, b.track);
        assert_eq!(a.cals.len(), b.cals.len());
        assert_eq!(a.warnings, []);
        assert_eq!(b.warnings, []);
    }

    /// A copy of test_cavity's parameters and calibrations (no images) in a temp folder.
    fn cavity_params_copy() -> tempfile::TempDir {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
        let tmp = tempfile::tempdir().unwrap();
        for sub in ["parameters", "cal"] {
            std::fs::create_dir_all(tmp.path().join(sub)).unwrap();
            for e in std::fs::read_dir(src.join(sub)).unwrap() {
                let e = e.unwrap();
                if e.file_type().unwrap().is_file() {
                    std::fs::copy(e.path(), tmp.path().join(sub).join(e.file_name())).unwrap();
                }
            }
        }
        tmp
    }

    #[test]
    fn missing_addpar_loads_without_distortion_and_warns_naming_the_file() {
        let tmp = cavity_params_copy();
        // test_cavity's cameras have no distortion: give camera 3 some first.
        let add = tmp.path().join("cal/cam3.tif.addpar");
        std::fs::write(&add, "0.001 0 0 0 0 1.01 0.002").unwrap();
        let full = Experiment::load(tmp.path()).unwrap();
        assert_eq!(full.warnings, []);
        assert_eq!(full.cals[2].added.k1, 0.001);
        std::fs::remove_file(&add).unwrap();
        let exp = Experiment::load(tmp.path()).unwrap();
        assert_eq!(
            exp.warnings,
            [LoadWarning::MissingAddpar {
                cam: 2,
                path: add.clone()
            }]
        );
        let msg = exp.warnings[0].to_string();
        assert!(msg.starts_with(&add.display().to_string()), "{msg}");
        assert!(msg.contains("camera 3"), "{msg}");
        // Camera 3 without distortion, the others as before; same through the YAML path.
        assert_eq!(exp.cals[2].added, crate::camera::AddedPar::default());
        assert_eq!(exp.cals[2].ext, full.cals[2].ext);
        assert_eq!(exp.cals[1], full.cals[1]);
        let ps = ParameterSet::load_dir(&tmp.path().join("parameters")).unwrap();
        let y = Experiment::from_parameter_set(tmp.path(), tmp.path(), &ps).unwrap();
        assert_eq!(y.warnings, exp.warnings);
        // A missing .ori stays an error.
        std::fs::remove_file(tmp.path().join("cal/cam3.tif.ori")).unwrap();
        let e = Experiment::load(tmp.path()).unwrap_err().to_string();
        assert!(e.contains("cam3.tif.ori"), "{e}");
    }
}
