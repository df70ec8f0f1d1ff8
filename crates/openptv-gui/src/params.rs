//! The parameter editor: every parameter of the experiment's set (the `parameters/*.par`
//! folder or PyPTV 0.4's YAML file, whichever the experiment uses), listed with its meaning
//! and unit, changed and written back in the same format.
//!
//! No parser of its own: the set is read with the library's [`ParameterSet::load`], shown as
//! the tree of its PyPTV 0.4 YAML form ([`ParameterSet::to_yaml`], every section and key of
//! `docs/formats.md`), changed in that tree, and read back with the library's YAML reader
//! ([`parse_yaml`]: types, camera counts, frame order, `ptv.par`'s invariants). A `.par`
//! folder is then written by the library's writers ([`ParameterSet::par_files`]) into a
//! scratch folder and read back with the `.par` readers, which must give the same set (a
//! name with a space, say, would not survive a `.par` file). Only then are the files whose
//! text changed written, each atomically with a `.bck` copy of the old one
//! ([`write_atomic_with_backup`]); files whose values did not change are not touched.
//!
//! Field ids are the YAML path joined with dots: `targ_rec.gvthres.0` (camera 1's grey
//! threshold), `track.dvxmin`, `num_cams`. The meanings and units are [`FIELDS`], from the
//! doc comments of `openptv::params` / `openptv::formats::pyptv_par` and `docs/formats.md`;
//! the ranges checked are the ones the library's algorithms and `openptv check` rely on.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use openptv::formats::atomic::write_atomic_with_backup;
use openptv::formats::parameter_set::{ParameterSet, EXTRA_FILE};
use openptv::formats::yaml::parse_yaml;
use serde_json::{json, Map, Value};

/// What an edit of the parameters could not do.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// Some values are not acceptable; nothing was written. Field id -> message.
    #[error("{} invalid value(s); nothing written", .0.len())]
    Invalid(BTreeMap<String, String>),
    /// The parameter set could not be read or written.
    #[error(transparent)]
    Library(#[from] openptv::Error),
    /// The set's YAML form could not be converted, or the scratch folder of the `.par`
    /// check could not be written.
    #[error("{0}")]
    Internal(String),
}

/// One row of the field table.
#[derive(Debug, Clone, Copy)]
pub struct FieldDoc {
    /// YAML section (`""` for the top-level `num_cams`).
    pub section: &'static str,
    /// Key in the section; `"*"` for every key of the section.
    pub key: &'static str,
    /// What it means.
    pub meaning: &'static str,
    /// Its unit (`""` when it has none).
    pub unit: &'static str,
    /// Smallest value accepted (numbers).
    pub min: f64,
    /// Largest value accepted (numbers).
    pub max: f64,
    /// Shown, not editable (derived from other values).
    pub readonly: bool,
}

const INF: f64 = f64::INFINITY;

const fn f(
    section: &'static str,
    key: &'static str,
    meaning: &'static str,
    unit: &'static str,
    min: f64,
    max: f64,
) -> FieldDoc {
    FieldDoc {
        section,
        key,
        meaning,
        unit,
        min,
        max,
        readonly: false,
    }
}

const fn any(
    section: &'static str,
    key: &'static str,
    meaning: &'static str,
    unit: &'static str,
) -> FieldDoc {
    f(section, key, meaning, unit, -INF, INF)
}

const fn ro(section: &'static str, key: &'static str, meaning: &'static str) -> FieldDoc {
    FieldDoc {
        section,
        key,
        meaning,
        unit: "",
        min: -INF,
        max: INF,
        readonly: true,
    }
}

/// Smallest positive value accepted where a value must be > 0.
const POS: f64 = f64::MIN_POSITIVE;
const GREY: f64 = 65535.0;

/// Meaning, unit and range of every parameter (YAML section and key).
pub const FIELDS: &[FieldDoc] = &[
    ro(
        "",
        "num_cams",
        "Number of cameras (change it with the camera lists, in a text editor)",
    ),
    // ptv.par
    any(
        "ptv",
        "img_name",
        "Per camera: a single image name (used by GUIs, not by sequences)",
        "",
    ),
    any(
        "ptv",
        "img_cal",
        "Per camera: calibration base name; .ori / .addpar are appended",
        "",
    ),
    any(
        "ptv",
        "hp_flag",
        "Apply the highpass filter before detection",
        "",
    ),
    any(
        "ptv",
        "allcam_flag",
        "Accept only cliques seen by all cameras",
        "",
    ),
    any(
        "ptv",
        "tiff_flag",
        "Images have headers (informational)",
        "",
    ),
    f("ptv", "imx", "Image width", "pixels", 1.0, INF),
    f("ptv", "imy", "Image height", "pixels", 1.0, INF),
    f("ptv", "pix_x", "Pixel pitch in x", "mm", POS, INF),
    f("ptv", "pix_y", "Pixel pitch in y", "mm", POS, INF),
    f(
        "ptv",
        "chfield",
        "Interlace: 0 full frame, 1 odd field, 2 even field",
        "",
        0.0,
        2.0,
    ),
    f(
        "ptv",
        "mmp_n1",
        "Refractive index on the camera side (air, usually 1)",
        "",
        POS,
        INF,
    ),
    f(
        "ptv",
        "mmp_n2",
        "Refractive index of the window (glass)",
        "",
        POS,
        INF,
    ),
    f(
        "ptv",
        "mmp_n3",
        "Refractive index on the object side (water)",
        "",
        POS,
        INF,
    ),
    f("ptv", "mmp_d", "Window thickness", "mm", 0.0, INF),
    any(
        "ptv",
        "splitter",
        "PyPTV YAML only: 4 views on one sensor",
        "",
    ),
    any(
        "ptv",
        "negative",
        "PyPTV YAML only: invert 8-bit images",
        "",
    ),
    // sequence.par
    any(
        "sequence",
        "base_name",
        "Per camera: image base name, a prefix (img/cam1.) or a printf pattern (img/cam1.%d)",
        "",
    ),
    any("sequence", "first", "First frame (inclusive)", "frame"),
    any("sequence", "last", "Last frame (inclusive)", "frame"),
    // criteria.par
    any(
        "criteria",
        "X_lay",
        "x of the two sides of the observation volume",
        "mm",
    ),
    any(
        "criteria",
        "Zmin_lay",
        "Minimum z at each side of the volume",
        "mm",
    ),
    any(
        "criteria",
        "Zmax_lay",
        "Maximum z at each side of the volume",
        "mm",
    ),
    f(
        "criteria",
        "cn",
        "Minimum quality ratio of pixel counts",
        "",
        0.0,
        INF,
    ),
    f(
        "criteria",
        "cnx",
        "Minimum quality ratio of x sizes",
        "",
        0.0,
        INF,
    ),
    f(
        "criteria",
        "cny",
        "Minimum quality ratio of y sizes",
        "",
        0.0,
        INF,
    ),
    f(
        "criteria",
        "csumg",
        "Minimum quality ratio of grey sums (strict >)",
        "",
        0.0,
        INF,
    ),
    f(
        "criteria",
        "eps0",
        "Half-width of the epipolar band on the flat sensor plane",
        "mm",
        0.0,
        INF,
    ),
    f(
        "criteria",
        "corrmin",
        "Minimum clique correlation score (strict >)",
        "",
        0.0,
        INF,
    ),
    // targ_rec.par
    f(
        "targ_rec",
        "gvthres",
        "Grey threshold per camera (the file holds 4)",
        "grey value",
        0.0,
        GREY,
    ),
    f(
        "targ_rec",
        "disco",
        "Maximum grey discontinuity inside a blob",
        "grey value",
        0.0,
        GREY,
    ),
    f(
        "targ_rec",
        "nnmin",
        "Minimum pixel count of a blob (inclusive)",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "targ_rec",
        "nnmax",
        "Maximum pixel count of a blob (inclusive)",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "targ_rec",
        "nxmin",
        "Minimum bounding-box width",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "targ_rec",
        "nxmax",
        "Maximum bounding-box width",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "targ_rec",
        "nymin",
        "Minimum bounding-box height",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "targ_rec",
        "nymax",
        "Maximum bounding-box height",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "targ_rec",
        "sumg_min",
        "Minimum grey sum of a blob (strict >)",
        "grey value",
        0.0,
        INF,
    ),
    f(
        "targ_rec",
        "cr_sz",
        "Cross size for drawing (unused by the algorithms)",
        "pixels",
        0.0,
        INF,
    ),
    // track.par
    any(
        "track",
        "dvxmin",
        "Minimum x displacement per frame",
        "mm/frame",
    ),
    any(
        "track",
        "dvxmax",
        "Maximum x displacement per frame",
        "mm/frame",
    ),
    any(
        "track",
        "dvymin",
        "Minimum y displacement per frame",
        "mm/frame",
    ),
    any(
        "track",
        "dvymax",
        "Maximum y displacement per frame",
        "mm/frame",
    ),
    any(
        "track",
        "dvzmin",
        "Minimum z displacement per frame",
        "mm/frame",
    ),
    any(
        "track",
        "dvzmax",
        "Maximum z displacement per frame",
        "mm/frame",
    ),
    f(
        "track",
        "angle",
        "Maximum direction change (dangle)",
        "gon (400 per turn)",
        0.0,
        400.0,
    ),
    f(
        "track",
        "dacc",
        "Maximum acceleration",
        "mm/frame²",
        0.0,
        INF,
    ),
    any(
        "track",
        "flagNewParticles",
        "Create new particles from unused targets (add)",
        "",
    ),
    // cal_ori.par
    any(
        "cal_ori",
        "fixp_name",
        "Calibration body file (id X Y Z lines, mm)",
        "",
    ),
    any(
        "cal_ori",
        "img_cal_name",
        "Per camera slot: calibration image (--- = none)",
        "",
    ),
    any(
        "cal_ori",
        "img_ori",
        "Per camera slot: .ori file the calibration writes",
        "",
    ),
    any("cal_ori", "tiff_flag", "Images have headers (unused)", ""),
    any("cal_ori", "pair_flag", "Pair flag (unused)", ""),
    f(
        "cal_ori",
        "chfield",
        "Interlace code (unused)",
        "",
        0.0,
        2.0,
    ),
    any(
        "cal_ori",
        "cal_splitter",
        "PyPTV YAML only: split the calibration image into 4 views",
        "",
    ),
    // detect_plate.par
    f(
        "detect_plate",
        "gvth_1",
        "Grey threshold, camera 1 (calibration images)",
        "grey value",
        0.0,
        GREY,
    ),
    f(
        "detect_plate",
        "gvth_2",
        "Grey threshold, camera 2",
        "grey value",
        0.0,
        GREY,
    ),
    f(
        "detect_plate",
        "gvth_3",
        "Grey threshold, camera 3",
        "grey value",
        0.0,
        GREY,
    ),
    f(
        "detect_plate",
        "gvth_4",
        "Grey threshold, camera 4",
        "grey value",
        0.0,
        GREY,
    ),
    f(
        "detect_plate",
        "tol_dis",
        "Maximum grey discontinuity inside a blob",
        "grey value",
        0.0,
        GREY,
    ),
    f(
        "detect_plate",
        "min_npix",
        "Minimum pixel count of a blob",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "detect_plate",
        "max_npix",
        "Maximum pixel count of a blob",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "detect_plate",
        "min_npix_x",
        "Minimum bounding-box width",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "detect_plate",
        "max_npix_x",
        "Maximum bounding-box width",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "detect_plate",
        "min_npix_y",
        "Minimum bounding-box height",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "detect_plate",
        "max_npix_y",
        "Maximum bounding-box height",
        "pixels",
        0.0,
        INF,
    ),
    f(
        "detect_plate",
        "sum_grey",
        "Minimum grey sum of a blob (strict >)",
        "grey value",
        0.0,
        INF,
    ),
    f(
        "detect_plate",
        "size_cross",
        "Cross size for drawing (unused)",
        "pixels",
        0.0,
        INF,
    ),
    // orient.par
    f(
        "orient",
        "pnfo",
        "Calibration points used: 0 all, 1 odd, 2 even, 3 skip multiples of 3 (useflag)",
        "",
        0.0,
        3.0,
    ),
    f(
        "orient",
        "cc",
        "Solve the principal distance (0/1)",
        "",
        0.0,
        1.0,
    ),
    f("orient", "xh", "Solve xh (0/1)", "", 0.0, 1.0),
    f("orient", "yh", "Solve yh (0/1)", "", 0.0, 1.0),
    f("orient", "k1", "Solve k1 (0/1)", "", 0.0, 1.0),
    f("orient", "k2", "Solve k2 (0/1)", "", 0.0, 1.0),
    f("orient", "k3", "Solve k3 (0/1)", "", 0.0, 1.0),
    f("orient", "p1", "Solve p1 (0/1)", "", 0.0, 1.0),
    f("orient", "p2", "Solve p2 (0/1)", "", 0.0, 1.0),
    f("orient", "scale", "Solve scx (0/1)", "", 0.0, 1.0),
    f("orient", "shear", "Solve she (0/1)", "", 0.0, 1.0),
    f(
        "orient",
        "interf",
        "Solve the glass-vector tilt (0/1)",
        "",
        0.0,
        1.0,
    ),
    // man_ori.par, man_ori.dat
    f(
        "man_ori",
        "nr",
        "Calibration point numbers for the manual orientation, 4 per camera slot",
        "",
        0.0,
        INF,
    ),
    any(
        "man_ori_coordinates",
        "*",
        "Per camera: the 4 manually picked points",
        "pixels",
    ),
    // sortgrid.par
    f("sortgrid", "radius", "Search radius", "pixels", 0.0, INF),
    // dumbbell.par
    f(
        "dumbbell",
        "dumbbell_eps",
        "Accepted length error",
        "mm",
        0.0,
        INF,
    ),
    f(
        "dumbbell",
        "dumbbell_scale",
        "True dumbbell length",
        "mm",
        POS,
        INF,
    ),
    any(
        "dumbbell",
        "dumbbell_gradient_descent",
        "Gradient step factor (legacy, unused)",
        "",
    ),
    f(
        "dumbbell",
        "dumbbell_penalty_weight",
        "Weight of the length residual",
        "",
        0.0,
        INF,
    ),
    f(
        "dumbbell",
        "dumbbell_step",
        "Frame stride",
        "frames",
        1.0,
        INF,
    ),
    f(
        "dumbbell",
        "dumbbell_niter",
        "Iterations (legacy, unused)",
        "",
        0.0,
        INF,
    ),
    f(
        "dumbbell",
        "dumbbell_fixed_camera",
        "PyPTV YAML only: 1-based camera held fixed, 0 = automatic",
        "",
        0.0,
        INF,
    ),
    // shaking.par
    any(
        "shaking",
        "shaking_first_frame",
        "First frame used",
        "frame",
    ),
    any("shaking", "shaking_last_frame", "Last frame used", "frame"),
    f(
        "shaking",
        "shaking_max_num_points",
        "Maximum number of points (unused by PyPTV)",
        "",
        0.0,
        INF,
    ),
    f(
        "shaking",
        "shaking_max_num_frames",
        "Maximum number of frames (unused by PyPTV)",
        "",
        0.0,
        INF,
    ),
    // examine.par
    any(
        "examine",
        "Examine_Flag",
        "Save .crd/.fix point sets after orientation",
        "",
    ),
    any(
        "examine",
        "Combine_Flag",
        "Combine multi-plane calibrations",
        "",
    ),
    // multi_planes.par
    ro(
        "multi_planes",
        "n_planes",
        "Number of planes (the number of plane names)",
    ),
    any(
        "multi_planes",
        "plane_name",
        "One base name per plane (<name><cam>.tif.fix / .crd)",
        "",
    ),
    // unsharp_mask.par
    f("unsharp_mask", "size", "Mask size", "pixels", 0.0, INF),
    any("unsharp_mask", "flag", "PyPTV YAML only: filter on", ""),
    any("unsharp_mask", "strength", "PyPTV YAML only: strength", ""),
    // pft_version.par
    f(
        "pft_version",
        "Existing_Target",
        "0: detect targets in the images; 1: read existing _targets files",
        "",
        0.0,
        1.0,
    ),
    // masking.json
    any("masking", "mask_flag", "Subtract a background image", ""),
    any(
        "masking",
        "mask_base_name",
        "Background image name pattern",
        "",
    ),
    // plugins (PyPTV YAML; pyptv_extra.yaml in a .par folder)
    any(
        "plugins",
        "available_tracking",
        "Tracking plugins offered",
        "",
    ),
    any(
        "plugins",
        "available_sequence",
        "Sequence plugins offered",
        "",
    ),
    any(
        "plugins",
        "selected_tracking",
        "Selected tracking plugin",
        "",
    ),
    any(
        "plugins",
        "selected_sequence",
        "Selected sequence plugin",
        "",
    ),
];

/// Pairs `(section, min key, max key)` whose first value may not exceed the second
/// (elementwise for lists).
const ORDERED: &[(&str, &str, &str)] = &[
    ("sequence", "first", "last"),
    ("criteria", "Zmin_lay", "Zmax_lay"),
    ("targ_rec", "nnmin", "nnmax"),
    ("targ_rec", "nxmin", "nxmax"),
    ("targ_rec", "nymin", "nymax"),
    ("detect_plate", "min_npix", "max_npix"),
    ("detect_plate", "min_npix_x", "max_npix_x"),
    ("detect_plate", "min_npix_y", "max_npix_y"),
    ("track", "dvxmin", "dvxmax"),
    ("track", "dvymin", "dvymax"),
    ("track", "dvzmin", "dvzmax"),
    ("shaking", "shaking_first_frame", "shaking_last_frame"),
];

/// The sections in the order of the files (`ptv.par` first), with their files in a `.par`
/// folder.
const SECTIONS: &[(&str, &str)] = &[
    ("ptv", "ptv.par"),
    ("sequence", "sequence.par"),
    ("criteria", "criteria.par"),
    ("targ_rec", "targ_rec.par"),
    ("track", "track.par"),
    ("cal_ori", "cal_ori.par"),
    ("detect_plate", "detect_plate.par"),
    ("orient", "orient.par"),
    ("man_ori", "man_ori.par"),
    ("man_ori_coordinates", "man_ori.dat"),
    ("sortgrid", "sortgrid.par"),
    ("dumbbell", "dumbbell.par"),
    ("shaking", "shaking.par"),
    ("examine", "examine.par"),
    ("multi_planes", "multi_planes.par"),
    ("unsharp_mask", "unsharp_mask.par"),
    ("pft_version", "pft_version.par"),
    ("masking", "masking.json"),
    ("plugins", EXTRA_FILE),
];

/// Keys of PyPTV's YAML that no `.par` file holds: kept in [`EXTRA_FILE`] in a folder.
const YAML_ONLY: &[(&str, &str)] = &[
    ("ptv", "splitter"),
    ("ptv", "negative"),
    ("cal_ori", "cal_splitter"),
    ("dumbbell", "dumbbell_fixed_camera"),
    ("unsharp_mask", "flag"),
    ("unsharp_mask", "strength"),
];

/// The table row of a field path (`["targ_rec", "gvthres", "0"]`).
pub fn field_doc(path: &[String]) -> Option<&'static FieldDoc> {
    let (section, key) = match path {
        [top] => ("", top.as_str()),
        [s, k, ..] => (s.as_str(), k.as_str()),
        [] => return None,
    };
    FIELDS
        .iter()
        .find(|d| d.section == section && d.key == key)
        .or_else(|| FIELDS.iter().find(|d| d.section == section && d.key == "*"))
}

/// Where a parameter set lives and in which format.
#[derive(Debug, Clone)]
pub struct Source {
    /// The `.par` folder or the YAML file.
    pub path: PathBuf,
}

impl Source {
    /// Whether the set is one PyPTV YAML file (else a `.par` folder).
    pub fn is_yaml(&self) -> bool {
        self.path.is_file()
    }

    /// The file holding field `path` (its name in the folder, or the YAML file's name).
    fn file_of(&self, path: &[String]) -> String {
        if self.is_yaml() {
            return self
                .path
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        }
        let section = if path.len() == 1 {
            "ptv"
        } else {
            path[0].as_str()
        };
        if path.len() > 1 && YAML_ONLY.contains(&(section, path[1].as_str())) {
            return EXTRA_FILE.to_string();
        }
        SECTIONS
            .iter()
            .find(|(s, _)| *s == section)
            .map_or(EXTRA_FILE, |(_, f)| f)
            .to_string()
    }
}

/// The YAML tree of `ps` as JSON (maps keep the writer's key order).
fn tree(ps: &ParameterSet) -> Result<Value, ParamsError> {
    let text = ps.to_yaml()?;
    yaml_serde::from_str(&text)
        .map_err(|e| ParamsError::Internal(format!("cannot re-read the YAML form: {e}")))
}

/// Every leaf of `v` with its path.
fn leaves(v: &Value, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, Value)>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                path.push(k.clone());
                leaves(x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(i.to_string());
                leaves(x, path, out);
                path.pop();
            }
        }
        leaf => out.push((path.clone(), leaf.clone())),
    }
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Bool(_) => "bool",
        Value::Number(n) if n.is_f64() => "float",
        Value::Number(_) => "int",
        Value::String(_) => "text",
        _ => "unset",
    }
}

/// The answer of `GET /api/params`: the set's source, its format, and per file (YAML:
/// per section) the fields with id, value, kind (`int`, `float`, `bool`, `text`), meaning,
/// unit, range (`min`, `max`; `min_open`: the value must be above `min`), whether editable,
/// and the file holding it.
pub fn describe(source: &Source) -> Result<Value, ParamsError> {
    let ps = ParameterSet::load(&source.path)?;
    let t = tree(&ps)?;
    let mut all = Vec::new();
    leaves(&t, &mut Vec::new(), &mut all);
    let mut groups: Vec<(String, String, Vec<Value>)> = Vec::new();
    let order = |s: &str| {
        SECTIONS
            .iter()
            .position(|(x, _)| *x == s)
            .unwrap_or(usize::MAX)
    };
    let mut sorted: Vec<&(Vec<String>, Value)> = all.iter().collect();
    // num_cams belongs to ptv.par (its first line); the sections in file order.
    // Inside a section, the fields in the order of the table (the order of the files).
    let row = |p: &[String]| {
        field_doc(p)
            .and_then(|d| {
                FIELDS
                    .iter()
                    .position(|x| x.section == d.section && x.key == d.key)
            })
            .unwrap_or(usize::MAX)
    };
    sorted.sort_by_key(|(p, _)| (order(if p.len() == 1 { "ptv" } else { &p[0] }), row(p)));
    for (path, value) in sorted {
        let section = if path.len() == 1 { "ptv" } else { &path[0] };
        let doc = field_doc(path);
        let k = kind(value);
        let mut field = json!({
            "id": path.join("."),
            "value": value,
            "kind": k,
            "meaning": doc.map_or("", |d| d.meaning),
            "unit": doc.map_or("", |d| d.unit),
            "readonly": k == "unset" || doc.is_some_and(|d| d.readonly),
            "file": source.file_of(path),
        });
        if let Some(d) = doc.filter(|_| matches!(k, "int" | "float")) {
            if d.min == POS {
                // Must be > 0.
                field["min"] = json!(0);
                field["min_open"] = json!(true);
            } else if d.min.is_finite() {
                field["min"] = json!(d.min);
            }
            if d.max.is_finite() {
                field["max"] = json!(d.max);
            }
        }
        match groups.last_mut() {
            Some((s, _, fields)) if s == section => fields.push(field),
            _ => {
                let file = if source.is_yaml() {
                    source.file_of(path)
                } else {
                    source.file_of(&[section.to_string(), String::new()])
                };
                groups.push((section.to_string(), file, vec![field]));
            }
        }
    }
    let groups: Vec<Value> = groups
        .into_iter()
        .map(
            |(section, file, fields)| json!({ "section": section, "file": file, "fields": fields }),
        )
        .collect();
    Ok(json!({
        "source": source.path.display().to_string(),
        "format": if source.is_yaml() { "yaml" } else { "par" },
        "groups": groups,
    }))
}

/// `given` (a submitted JSON value; the page sends text) as a value of the kind of
/// `current`, in the range of `doc`; names in a `.par` folder without spaces.
fn parse_value(
    current: &Value,
    given: &Value,
    doc: Option<&FieldDoc>,
    par_folder: bool,
) -> Result<Value, String> {
    let text = match given {
        Value::String(s) => s.trim().to_string(),
        Value::Number(n) => n.to_string(),
        Value::Bool(b) => b.to_string(),
        _ => return Err("expected a number, a flag or a text".into()),
    };
    let v = match kind(current) {
        "bool" => match text.as_str() {
            "true" | "1" => Value::Bool(true),
            "false" | "0" => Value::Bool(false),
            _ => return Err(format!("{text:?} is not a flag (true/false or 1/0)")),
        },
        "int" => {
            let i: i64 = text
                .parse()
                .map_err(|_| format!("{text:?} is not an integer"))?;
            json!(i)
        }
        "float" => {
            let x: f64 = text
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or_else(|| format!("{text:?} is not a number"))?;
            json!(x)
        }
        "text" => {
            if par_folder && (text.is_empty() || text.chars().any(char::is_whitespace)) {
                return Err("a name in a .par file must be non-empty and hold no spaces".into());
            }
            Value::String(text.clone())
        }
        _ => return Err("this value is not set and cannot be edited here".into()),
    };
    if let (Some(d), Some(x)) = (doc, v.as_f64()) {
        let (lo, hi) = (d.min, d.max);
        if x < lo || x > hi {
            let lo = if lo == POS {
                "> 0".to_string()
            } else if lo.is_finite() {
                format!(">= {lo}")
            } else {
                String::new()
            };
            let hi = if hi.is_finite() {
                format!("<= {hi}")
            } else {
                String::new()
            };
            let both = [lo, hi]
                .into_iter()
                .filter(|s| !s.is_empty())
                .collect::<Vec<_>>()
                .join(" and ");
            return Err(format!("{text} is out of range: must be {both}"));
        }
    }
    Ok(v)
}

fn at_mut<'a>(v: &'a mut Value, path: &[String]) -> Option<&'a mut Value> {
    path.iter().try_fold(v, |v, k| match v {
        Value::Object(m) => m.get_mut(k),
        Value::Array(a) => k.parse::<usize>().ok().and_then(|i| a.get_mut(i)),
        _ => None,
    })
}

/// The `(section, key)` at 1-based `line` of the YAML `text` (for the reader's errors).
fn key_at_line(text: &str, line: usize) -> Option<(String, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut i = line.checked_sub(1)?;
    lines.get(i)?;
    let indent = |s: &str| s.len() - s.trim_start().len();
    let key_of = |s: &str| s.trim_start().split(':').next().unwrap_or("").to_string();
    // A list item (`- a`, written at its key's indentation): the key above it.
    while i > 0 && lines[i].trim_start().starts_with('-') {
        i -= 1;
    }
    let mut key = key_of(lines[i]);
    let mut ind = indent(lines[i]);
    // Climb to the key at indentation 2 (a section's key) and its section at 0.
    while ind > 2 && i > 0 {
        i -= 1;
        let s = lines[i];
        if !s.trim().is_empty() && indent(s) < ind && !s.trim_start().starts_with('-') {
            key = key_of(s);
            ind = indent(s);
        }
    }
    if ind == 0 {
        return Some((String::new(), key));
    }
    let section = lines[..i]
        .iter()
        .rev()
        .find(|s| indent(s) == 0 && !s.trim().is_empty())
        .map(|s| key_of(s))?;
    Some((section, key))
}

/// The changed fields an error of the library at `(section, key)` is shown at.
fn blame(
    errors: &mut BTreeMap<String, String>,
    changed: &[String],
    at: Option<(String, String)>,
    message: String,
) {
    let hit = at.and_then(|(s, k)| {
        let exact = if s.is_empty() {
            k.clone()
        } else {
            format!("{s}.{k}")
        };
        changed
            .iter()
            .find(|id| *id == &exact || id.starts_with(&format!("{exact}.")))
            .or_else(|| {
                let sec = if s.is_empty() { k } else { s };
                changed.iter().find(|id| id.starts_with(&format!("{sec}.")))
            })
            .cloned()
    });
    let id = hit
        .or_else(|| changed.first().cloned())
        .unwrap_or_else(|| "_".into());
    errors.insert(id, message);
}

/// What [`apply`] wrote.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Saved {
    /// Files written.
    pub written: Vec<PathBuf>,
    /// Backups made of the files replaced (`<file>.bck`).
    pub backups: Vec<PathBuf>,
}

/// Applies `changes` (field id -> new value) to the set at `source` and writes it back in
/// its format. Nothing is written when a value is invalid ([`ParamsError::Invalid`], one
/// message per offending field).
pub fn apply(source: &Source, changes: &Map<String, Value>) -> Result<Saved, ParamsError> {
    let old = ParameterSet::load(&source.path)?;
    let mut t = tree(&old)?;
    let mut all = Vec::new();
    leaves(&t, &mut Vec::new(), &mut all);
    let par_folder = !source.is_yaml();
    let mut errors = BTreeMap::new();
    let mut changed = Vec::new();
    for (id, given) in changes {
        let Some((path, current)) = all.iter().find(|(p, _)| p.join(".") == *id) else {
            errors.insert(id.clone(), "no such parameter in this set".into());
            continue;
        };
        let doc = field_doc(path);
        if doc.is_some_and(|d| d.readonly) {
            errors.insert(id.clone(), "derived from other values; not editable".into());
            continue;
        }
        match parse_value(current, given, doc, par_folder) {
            Ok(v) if v == *current => {}
            Ok(v) => {
                if let Some(slot) = at_mut(&mut t, path) {
                    *slot = v;
                    changed.push(id.clone());
                }
            }
            Err(m) => {
                errors.insert(id.clone(), m);
            }
        }
    }
    for (section, lo, hi) in ORDERED {
        let (Some(a), Some(b)) = (
            t.get(section).and_then(|s| s.get(lo)),
            t.get(section).and_then(|s| s.get(hi)),
        ) else {
            continue;
        };
        let pairs: Vec<(String, Value, Value)> = match (a, b) {
            (Value::Array(x), Value::Array(y)) => x
                .iter()
                .zip(y)
                .enumerate()
                .map(|(i, (p, q))| (format!(".{i}"), p.clone(), q.clone()))
                .collect(),
            _ => vec![(String::new(), a.clone(), b.clone())],
        };
        for (suffix, p, q) in pairs {
            let (Some(p), Some(q)) = (p.as_f64(), q.as_f64()) else {
                continue;
            };
            if p > q {
                let (ida, idb) = (
                    format!("{section}.{lo}{suffix}"),
                    format!("{section}.{hi}{suffix}"),
                );
                let id = if changed.contains(&idb) && !changed.contains(&ida) {
                    idb
                } else {
                    ida
                };
                errors
                    .entry(id)
                    .or_insert(format!("{lo}{suffix} ({p}) is above {hi}{suffix} ({q})"));
            }
        }
    }
    if !errors.is_empty() {
        return Err(ParamsError::Invalid(errors));
    }
    if changed.is_empty() {
        return Ok(Saved::default());
    }
    let text = yaml_serde::to_string(&t)
        .map_err(|e| ParamsError::Internal(format!("cannot write the YAML form: {e}")))?;
    let new = match parse_yaml(&source.path, &text) {
        Ok(ps) => ps,
        Err(e) => {
            let (at, message) = match &e {
                openptv::Error::Parse {
                    line,
                    expected,
                    found,
                    ..
                } => (
                    key_at_line(&text, *line),
                    format!("expected {expected}, found {found}"),
                ),
                _ => (None, e.to_string()),
            };
            blame(&mut errors, &changed, at, message);
            return Err(ParamsError::Invalid(errors));
        }
    };
    let mut files: Vec<(PathBuf, String)> = Vec::new();
    if par_folder {
        let before = old.par_files()?;
        let after = new.par_files()?;
        check_par_folder(&new, &after, &changed)?;
        for (name, text) in after {
            if !before.iter().any(|(n, t)| *n == name && *t == text) {
                files.push((source.path.join(name), text));
            }
        }
    } else {
        files.push((source.path.clone(), new.to_yaml()?));
    }
    let mut saved = Saved::default();
    for (path, text) in files {
        if let Some(b) = write_atomic_with_backup(&path, text.as_bytes())? {
            saved.backups.push(b);
        }
        saved.written.push(path);
    }
    Ok(saved)
}

/// Writes `files` (the `.par` texts of `ps`) into a scratch folder and reads them back with
/// the library's `.par` readers: they must give `ps` again.
fn check_par_folder(
    ps: &ParameterSet,
    files: &[(&'static str, String)],
    changed: &[String],
) -> Result<(), ParamsError> {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("openptv-gui-params-{}-{n}", std::process::id()));
    let scratch = |e: std::io::Error| ParamsError::Internal(format!("{}: {e}", dir.display()));
    std::fs::create_dir_all(&dir).map_err(scratch)?;
    let result = (|| {
        for (name, text) in files {
            std::fs::write(dir.join(name), text).map_err(scratch)?;
        }
        let back = ParameterSet::load_dir(&dir);
        let mut errors = BTreeMap::new();
        match back {
            Ok(b) if b == *ps => return Ok(()),
            Ok(_) => blame(
                &mut errors,
                changed,
                None,
                "the value does not survive the .par files (read back differently)".into(),
            ),
            Err(e) => blame(&mut errors, changed, None, e.to_string()),
        }
        Err(ParamsError::Invalid(errors))
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// The source of an experiment's parameters (its `params_dir`).
pub fn source_of(params: &Path) -> Source {
    Source {
        path: params.to_path_buf(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reader_errors_are_placed_at_their_key() {
        let text =
            "num_cams: 4\nptv:\n  imx: 1280\n  img_name:\n  - a\n  - b\ntrack:\n  dvxmin: 1.0\n";
        let at = |l| key_at_line(text, l);
        assert_eq!(at(1), Some((String::new(), "num_cams".into())));
        assert_eq!(at(3), Some(("ptv".into(), "imx".into())));
        assert_eq!(at(6), Some(("ptv".into(), "img_name".into())));
        assert_eq!(at(8), Some(("track".into(), "dvxmin".into())));
        let mut errors = BTreeMap::new();
        let changed = vec!["track.dvxmin".to_string(), "ptv.img_name.1".to_string()];
        blame(&mut errors, &changed, at(6), "bad name".into());
        assert_eq!(
            errors.get("ptv.img_name.1").map(String::as_str),
            Some("bad name")
        );
    }
}
