//! A whole parameter set ("run"): every parameter file of a `parameters/` folder, or the
//! single YAML file of PyPTV 0.4 ([`super::yaml`]), loaded and saved either way, losslessly.
//!
//! Files liboptv needs for a sequence (`ptv.par`, `sequence.par`, `criteria.par`,
//! `targ_rec.par`, `track.par`) are required; the others are `Option`s (absent file or YAML
//! section). Values PyPTV 0.4's YAML holds but no legacy file can (`plugins`, `ptv.splitter`,
//! `ptv.negative`, `cal_ori.cal_splitter`, `dumbbell.dumbbell_fixed_camera`,
//! `unsharp_mask.flag/strength`) are written to a side file [`EXTRA_FILE`] in the folder,
//! and only when they differ from PyPTV's defaults, so `par -> yaml -> par` and
//! `yaml -> par -> yaml` both give back identical values.
//!
//! Normalisations (values unchanged): numbers are written in their shortest round-trip form;
//! a YAML `targ_rec.gvthres` / per-camera list shorter than 4 thresholds is padded with 0
//! (the `.par` file always holds 4); trailing values that liboptv's readers ignore are not
//! kept; flags are 0/1 (liboptv reads any non-zero integer as 1).

use std::path::{Path, PathBuf};

use super::par;
use super::pyptv_par::{
    CalOriParams, DumbbellParams, ExamineParams, ManOriCoordinates, ManOriParams, MaskingParams,
    MultiPlanesParams, PftVersionParams, ShakingParams, SortgridParams, UnsharpMaskParams,
};
use super::tokens::read_text;
use super::yaml;
use crate::error::{Error, Result};
use crate::params::{
    ControlParams, OrientParams, SequenceParams, TargetParams, TrackParams, VolumeParams,
};

/// Side file of a `.par` folder holding the YAML-only values (PyPTV 0.4 YAML syntax).
pub const EXTRA_FILE: &str = "pyptv_extra.yaml";

/// The optional files of a parameter folder, in the order they are written.
pub const OPTIONAL_FILES: [&str; 13] = [
    "cal_ori.par",
    "detect_plate.par",
    "orient.par",
    "man_ori.par",
    "man_ori.dat",
    "sortgrid.par",
    "dumbbell.par",
    "shaking.par",
    "examine.par",
    "multi_planes.par",
    "unsharp_mask.par",
    "pft_version.par",
    "masking.json",
];

/// The required files of a parameter folder.
pub const REQUIRED_FILES: [&str; 5] = [
    "ptv.par",
    "sequence.par",
    "criteria.par",
    "targ_rec.par",
    "track.par",
];

/// PyPTV's plugin selection (YAML `plugins:`; no legacy file).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PluginsParams {
    /// Tracking plugins offered.
    pub available_tracking: Vec<String>,
    /// Sequence plugins offered.
    pub available_sequence: Vec<String>,
    /// Selected tracking plugin.
    pub selected_tracking: String,
    /// Selected sequence plugin.
    pub selected_sequence: String,
}

/// Every parameter of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterSet {
    /// `ptv.par` / YAML `ptv` (+ `num_cams`).
    pub control: ControlParams,
    /// YAML `ptv.splitter`: 4 views on one sensor (default false).
    pub splitter: bool,
    /// YAML `ptv.negative`: invert 8-bit images (optional key).
    pub negative: Option<bool>,
    /// `sequence.par`.
    pub sequence: SequenceParams,
    /// `criteria.par`.
    pub criteria: VolumeParams,
    /// `targ_rec.par` (sequence detection).
    pub targ_rec: TargetParams,
    /// `track.par`.
    pub track: TrackParams,
    /// `cal_ori.par`.
    pub cal_ori: Option<CalOriParams>,
    /// `detect_plate.par` (calibration-image detection).
    pub detect_plate: Option<TargetParams>,
    /// `orient.par`.
    pub orient: Option<OrientParams>,
    /// `man_ori.par`.
    pub man_ori: Option<ManOriParams>,
    /// `man_ori.dat` / YAML `man_ori_coordinates`.
    pub man_ori_coordinates: Option<ManOriCoordinates>,
    /// `sortgrid.par`.
    pub sortgrid: Option<SortgridParams>,
    /// `dumbbell.par`.
    pub dumbbell: Option<DumbbellParams>,
    /// `shaking.par`.
    pub shaking: Option<ShakingParams>,
    /// `examine.par`.
    pub examine: Option<ExamineParams>,
    /// `multi_planes.par`.
    pub multi_planes: Option<MultiPlanesParams>,
    /// `unsharp_mask.par`.
    pub unsharp_mask: Option<UnsharpMaskParams>,
    /// `pft_version.par`.
    pub pft_version: Option<PftVersionParams>,
    /// `masking.json` / YAML `masking`.
    pub masking: Option<MaskingParams>,
    /// YAML `plugins` (side file in a `.par` folder).
    pub plugins: Option<PluginsParams>,
}

/// Reads `dir/name` with `read` when the file exists.
fn optional<T>(
    dir: &Path,
    name: &str,
    errors: &mut Vec<Error>,
    read: impl FnOnce(&Path) -> Result<T>,
) -> Option<T> {
    let path = dir.join(name);
    if !path.exists() {
        return None;
    }
    match read(&path) {
        Ok(v) => Some(v),
        Err(e) => {
            errors.push(e);
            None
        }
    }
}

fn required<T>(
    dir: &Path,
    name: &str,
    errors: &mut Vec<Error>,
    read: impl FnOnce(&Path) -> Result<T>,
) -> Option<T> {
    match read(&dir.join(name)) {
        Ok(v) => Some(v),
        Err(e) => {
            errors.push(e);
            None
        }
    }
}

impl ParameterSet {
    /// Loads a parameter folder (`parameters/`, `parametersRun1`, ...) or a PyPTV 0.4 YAML
    /// file, whichever `path` is.
    pub fn load(path: &Path) -> Result<ParameterSet> {
        if path.is_file() {
            yaml::read_yaml(path)
        } else {
            Self::load_dir(path)
        }
    }

    /// Loads a `.par` folder; the first problem is the error.
    pub fn load_dir(dir: &Path) -> Result<ParameterSet> {
        Self::load_dir_collect(dir).map_err(|mut v| v.remove(0))
    }

    /// Loads a `.par` folder, reading every file even after a failure, and returns all the
    /// problems found (missing required files, malformed files with file:line).
    pub fn load_dir_collect(dir: &Path) -> std::result::Result<ParameterSet, Vec<Error>> {
        let mut errs = Vec::new();
        if !dir.is_dir() {
            return Err(vec![Error::io(
                dir,
                std::io::Error::new(std::io::ErrorKind::NotFound, "parameter folder not found"),
            )]);
        }
        let control = required(dir, "ptv.par", &mut errs, par::read_control_par);
        let sequence = control.as_ref().and_then(|c| {
            required(dir, "sequence.par", &mut errs, |p| {
                par::read_sequence_par(p, c.num_cams)
            })
        });
        let criteria = required(dir, "criteria.par", &mut errs, par::read_volume_par);
        let targ_rec = required(dir, "targ_rec.par", &mut errs, par::read_target_par);
        let track = required(dir, "track.par", &mut errs, par::read_track_par);
        let e = &mut errs;
        let cal_ori = optional(dir, "cal_ori.par", e, par::read_cal_ori_par);
        let detect_plate = optional(dir, "detect_plate.par", e, par::read_target_par);
        let orient = optional(dir, "orient.par", e, par::read_orient_par);
        let man_ori = optional(dir, "man_ori.par", e, par::read_man_ori_par);
        let man_ori_coordinates = optional(dir, "man_ori.dat", e, par::read_man_ori_dat);
        let sortgrid = optional(dir, "sortgrid.par", e, par::read_sortgrid_par);
        let dumbbell = optional(dir, "dumbbell.par", e, par::read_dumbbell_par);
        let shaking = optional(dir, "shaking.par", e, par::read_shaking_par);
        let examine = optional(dir, "examine.par", e, par::read_examine_par);
        let multi_planes = optional(dir, "multi_planes.par", e, par::read_multi_planes_par);
        let unsharp_mask = optional(dir, "unsharp_mask.par", e, par::read_unsharp_mask_par);
        let pft_version = optional(dir, "pft_version.par", e, par::read_pft_version_par);
        let masking = optional(dir, "masking.json", e, par::read_masking_json);
        let (Some(control), Some(sequence), Some(criteria), Some(targ_rec), Some(track)) =
            (control, sequence, criteria, targ_rec, track)
        else {
            return Err(errs);
        };
        let mut ps = ParameterSet {
            control,
            splitter: false,
            negative: None,
            sequence,
            criteria,
            targ_rec,
            track,
            cal_ori,
            detect_plate,
            orient,
            man_ori,
            man_ori_coordinates,
            sortgrid,
            dumbbell,
            shaking,
            examine,
            multi_planes,
            unsharp_mask,
            pft_version,
            masking,
            plugins: None,
        };
        let extra = dir.join(EXTRA_FILE);
        if extra.exists() {
            if let Err(e) = read_text(&extra).and_then(|t| yaml::apply_extra(&extra, &t, &mut ps)) {
                errs.push(e);
            }
        }
        if errs.is_empty() {
            Ok(ps)
        } else {
            Err(errs)
        }
    }

    /// Number of cameras (`ptv.par`'s first value, YAML `num_cams`).
    pub fn num_cams(&self) -> usize {
        self.control.num_cams
    }

    /// The files [`ParameterSet::save_dir`] writes, with their contents.
    pub fn par_files(&self) -> Result<Vec<(&'static str, String)>> {
        let mut files = vec![
            ("ptv.par", par::format_control_par(&self.control)),
            ("sequence.par", par::format_sequence_par(&self.sequence)),
            ("criteria.par", par::format_volume_par(&self.criteria)),
            ("targ_rec.par", par::format_target_par(&self.targ_rec)?),
            ("track.par", par::format_track_par(&self.track)),
        ];
        if let Some(c) = &self.cal_ori {
            if c.img_cal_name.len() != c.img_ori.len() {
                return Err(Error::invalid(
                    "cal_ori",
                    "as many img_ori names as img_cal_name entries are required",
                ));
            }
            files.push(("cal_ori.par", par::format_cal_ori_par(c)));
        }
        if let Some(d) = &self.detect_plate {
            files.push(("detect_plate.par", par::format_target_par(d)?));
        }
        if let Some(o) = &self.orient {
            files.push(("orient.par", par::format_orient_par(o)));
        }
        if let Some(m) = &self.man_ori {
            files.push(("man_ori.par", par::format_man_ori_par(m)));
        }
        if let Some(m) = &self.man_ori_coordinates {
            files.push(("man_ori.dat", par::format_man_ori_dat(m)));
        }
        if let Some(s) = &self.sortgrid {
            files.push(("sortgrid.par", par::format_sortgrid_par(s)));
        }
        if let Some(d) = &self.dumbbell {
            files.push(("dumbbell.par", par::format_dumbbell_par(d)));
        }
        if let Some(s) = &self.shaking {
            files.push(("shaking.par", par::format_shaking_par(s)));
        }
        if let Some(e) = &self.examine {
            files.push(("examine.par", par::format_examine_par(e)));
        }
        if let Some(m) = &self.multi_planes {
            files.push(("multi_planes.par", par::format_multi_planes_par(m)));
        }
        if let Some(u) = &self.unsharp_mask {
            files.push(("unsharp_mask.par", par::format_unsharp_mask_par(u)));
        }
        if let Some(p) = &self.pft_version {
            files.push(("pft_version.par", par::format_pft_version_par(p)));
        }
        if let Some(m) = &self.masking {
            files.push(("masking.json", par::format_masking_json(m)));
        }
        if let Some(extra) = yaml::format_extra(self)? {
            files.push((EXTRA_FILE, extra));
        }
        Ok(files)
    }

    /// Writes the set as a `.par` folder (created if needed), each file atomically.
    /// Returns the paths written.
    pub fn save_dir(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let files = self.par_files()?;
        let mut written = Vec::with_capacity(files.len());
        for (name, text) in files {
            let path = dir.join(name);
            super::atomic::write_atomic(&path, text.as_bytes())?;
            written.push(path);
        }
        Ok(written)
    }

    /// PyPTV 0.4 YAML text of the set.
    pub fn to_yaml(&self) -> Result<String> {
        yaml::format_yaml(self)
    }

    /// Writes the set as a PyPTV 0.4 YAML file, atomically.
    pub fn save_yaml(&self, path: &Path) -> Result<()> {
        super::atomic::write_atomic(path, self.to_yaml()?.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cavity() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
    }

    #[test]
    fn loads_test_cavity_folder_with_every_file() {
        let ps = ParameterSet::load_dir(&cavity().join("parameters")).unwrap();
        assert_eq!(ps.num_cams(), 4);
        assert_eq!(ps.sequence.first, 10001);
        assert_eq!(ps.cal_ori.as_ref().unwrap().img_ori.len(), 4);
        assert_eq!(ps.man_ori_coordinates.as_ref().unwrap().cameras.len(), 4);
        assert_eq!(ps.unsharp_mask.unwrap().size, 12);
        assert_eq!(ps.dumbbell.unwrap().niter, 500);
        assert!(ps.masking.is_none() && ps.plugins.is_none());
    }

    #[test]
    fn folder_round_trip_keeps_every_value() {
        let ps = ParameterSet::load_dir(&cavity().join("parameters")).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        ps.save_dir(tmp.path()).unwrap();
        assert!(!tmp.path().join(EXTRA_FILE).exists());
        assert_eq!(ParameterSet::load_dir(tmp.path()).unwrap(), ps);
    }

    #[test]
    fn collects_every_problem() {
        let tmp = tempfile::tempdir().unwrap();
        let src = cavity().join("parameters");
        for f in ["ptv.par", "sequence.par", "criteria.par", "dumbbell.par"] {
            std::fs::copy(src.join(f), tmp.path().join(f)).unwrap();
        }
        std::fs::write(tmp.path().join("criteria.par"), "-40\n-20\nabc\n").unwrap();
        std::fs::write(tmp.path().join("dumbbell.par"), "3\n").unwrap();
        let errs = ParameterSet::load_dir_collect(tmp.path()).unwrap_err();
        let msgs: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
        assert_eq!(msgs.len(), 4, "{msgs:#?}");
        assert!(
            msgs[0].contains("criteria.par:3: expected Zmax_lay[0]"),
            "{msgs:#?}"
        );
        assert!(msgs[1].contains("targ_rec.par"), "{msgs:#?}");
        assert!(msgs[2].contains("track.par"), "{msgs:#?}");
        assert!(
            msgs[3].contains("dumbbell.par:2: expected dumbbell_scale"),
            "{msgs:#?}"
        );
    }
}
