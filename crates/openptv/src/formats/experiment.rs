//! An experiment folder as liboptv and PyPTV lay it out: `parameters/*.par`, `cal/*.ori`,
//! images named by `sequence.par`.

use std::path::{Path, PathBuf};

use super::parameter_set::ParameterSet;
use super::{ori, par};
use crate::camera::Calibration;
use crate::error::Result;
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
        let cals = read_cals(dir, &control)?;
        Ok(Experiment {
            dir: dir.to_path_buf(),
            params_dir: params_dir.to_path_buf(),
            control,
            sequence,
            volume,
            targets,
            track,
            cals,
        })
    }

    /// An experiment in `dir` with the parameters `ps` (loaded from `params_source`, a folder
    /// or a YAML file, kept as [`Experiment::params_dir`]); reads the calibrations.
    pub fn from_parameter_set(
        dir: &Path,
        params_source: &Path,
        ps: &ParameterSet,
    ) -> Result<Experiment> {
        Ok(Experiment {
            dir: dir.to_path_buf(),
            params_dir: params_source.to_path_buf(),
            control: ps.control.clone(),
            sequence: ps.sequence.clone(),
            volume: ps.criteria,
            targets: ps.targ_rec.clone(),
            track: ps.track,
            cals: read_cals(dir, &ps.control)?,
        })
    }

    /// Image file of camera `cam` (0-based) at `frame`: `sequence.par`'s base name formatted
    /// as PyPTV does (`%d`, `%05d`, ... patterns) or, for a plain prefix, prefix + frame.
    pub fn image_path(&self, cam: usize, frame: i32) -> PathBuf {
        self.dir
            .join(format_frame_name(&self.sequence.img_base_names[cam], frame))
    }
}

/// One calibration per camera: `dir/<cal base>.ori` and `.addpar`.
fn read_cals(dir: &Path, control: &ControlParams) -> Result<Vec<Calibration>> {
    let mut cals = Vec::with_capacity(control.num_cams);
    for base in &control.cal_img_base_names {
        let ori_path = dir.join(format!("{base}.ori"));
        let add_path = dir.join(format!("{base}.addpar"));
        // liboptv falls back to no distortion when the .addpar cannot be opened
        let add = add_path.exists().then_some(add_path.as_path());
        cals.push(ori::read_calibration(&ori_path, add)?);
    }
    Ok(cals)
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
    }
}
