//! Parameter structs of the pipeline, as liboptv's `parameters/*.par` files define them.
//!
//! Plain data with public fields (documented with units) and validating constructors
//! (`validate`). Reading and writing the legacy files lives in [`crate::formats::par`];
//! nothing here touches the filesystem.

use crate::error::{Error, Result};

/// Refractive media between camera and particles (`ptv.par`, lines `n1 n2 n3 d`).
///
/// liboptv models one plane-parallel window: camera in `n1`, glass of index `n2` and
/// thickness `d` (mm), object in `n3`. Only one layer is ever used by liboptv.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MultimediaParams {
    /// Refractive index on the camera side (air, usually 1).
    pub n1: f64,
    /// Refractive index of the window (glass).
    pub n2: f64,
    /// Refractive index on the object side (water).
    pub n3: f64,
    /// Window thickness, mm.
    pub d: f64,
}

impl MultimediaParams {
    /// All-air media (no refraction).
    pub const AIR: MultimediaParams = MultimediaParams {
        n1: 1.0,
        n2: 1.0,
        n3: 1.0,
        d: 1.0,
    };

    /// True when every index is exactly 1 (liboptv's shortcut: no refraction at all).
    pub fn is_air(&self) -> bool {
        self.n1 == 1.0 && self.n2 == 1.0 && self.n3 == 1.0
    }
}

/// Interlace handling of image rows (`ptv.par`'s `chfield`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Chfield {
    /// 0: full frame.
    #[default]
    Frame,
    /// 1: odd field (pixel row y is sensor row 2y+1).
    Odd,
    /// 2: even field (pixel row y is sensor row 2y).
    Even,
    /// Any other code (never 0, 1 or 2 from [`Chfield::from_code`]): liboptv reads it and
    /// uses it as it is, so do we, which makes it a full frame: pixel <-> metric remap
    /// nothing (liboptv's `switch` has no case for it) and `prepare_image` splits only for
    /// 1 and 2 ([`crate::image_processing::split_fields`]). Only liboptv's `split` called
    /// directly with such a code splits, by its parity ([`crate::image_processing::split`]).
    /// `openptv check` reports such a code.
    Other(i32),
}

impl Chfield {
    /// From liboptv's integer code (a C `int`: `None` outside `i32`).
    pub fn from_code(code: i64) -> Option<Chfield> {
        match code {
            0 => Some(Chfield::Frame),
            1 => Some(Chfield::Odd),
            2 => Some(Chfield::Even),
            _ => i32::try_from(code).ok().map(Chfield::Other),
        }
    }

    /// liboptv's integer code.
    pub fn code(self) -> i32 {
        match self {
            Chfield::Frame => 0,
            Chfield::Odd => 1,
            Chfield::Even => 2,
            Chfield::Other(c) => c,
        }
    }

    /// One of liboptv's documented codes 0, 1, 2.
    pub fn is_documented(self) -> bool {
        !matches!(self, Chfield::Other(_))
    }
}

/// `ptv.par`: cameras, image size and pixel pitch, media.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlParams {
    /// Number of cameras (liboptv: 1..=4; we accept any number >= 1).
    pub num_cams: usize,
    /// Per camera: a single image name (used by GUIs, not by sequences).
    pub img_base_names: Vec<String>,
    /// Per camera: calibration base name; `.ori` / `.addpar` are appended.
    pub cal_img_base_names: Vec<String>,
    /// Apply the highpass filter before detection.
    pub hp_flag: bool,
    /// Accept only cliques seen by all cameras.
    pub all_cam_flag: bool,
    /// "Images have headers" (informational).
    pub tiff_flag: bool,
    /// Image width, pixels.
    pub imx: usize,
    /// Image height, pixels.
    pub imy: usize,
    /// Pixel pitch in x, mm.
    pub pix_x: f64,
    /// Pixel pitch in y, mm.
    pub pix_y: f64,
    /// Interlace mode.
    pub chfield: Chfield,
    /// Refractive media.
    pub mm: MultimediaParams,
}

impl ControlParams {
    /// Checks the invariants the algorithms rely on.
    pub fn validate(&self) -> Result<()> {
        if self.num_cams == 0 {
            return Err(Error::invalid(
                "num_cams",
                "at least one camera is required",
            ));
        }
        if self.img_base_names.len() != self.num_cams
            || self.cal_img_base_names.len() != self.num_cams
        {
            return Err(Error::invalid(
                "ptv.par",
                "one image name and one calibration name per camera are required",
            ));
        }
        if self.imx == 0 || self.imy == 0 {
            return Err(Error::invalid("imx/imy", "image size must be positive"));
        }
        if !(self.pix_x > 0.0 && self.pix_y > 0.0) {
            return Err(Error::invalid(
                "pix_x/pix_y",
                "pixel pitch must be positive",
            ));
        }
        let mm = &self.mm;
        if !(mm.n1 > 0.0 && mm.n2 > 0.0 && mm.n3 > 0.0) {
            return Err(Error::invalid(
                "n1/n2/n3",
                "refractive indices must be positive",
            ));
        }
        if mm.d.is_nan() || mm.d < 0.0 {
            return Err(Error::invalid("d", "window thickness must be >= 0 mm"));
        }
        Ok(())
    }
}

/// `sequence.par`: per-camera image name patterns and the inclusive frame range.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceParams {
    /// Per camera: image base name, either a prefix (`img/cam1.`) or a printf pattern
    /// (`img/cam1.%d`, `%05d`).
    pub img_base_names: Vec<String>,
    /// First frame (inclusive).
    pub first: i32,
    /// Last frame (inclusive).
    pub last: i32,
}

/// `criteria.par`: observation volume and correspondence criteria.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeParams {
    /// x (mm) of the two sides of the observation volume.
    pub x_lay: [f64; 2],
    /// Minimum z (mm) at each side.
    pub zmin_lay: [f64; 2],
    /// Maximum z (mm) at each side.
    pub zmax_lay: [f64; 2],
    /// Minimum quality ratio of pixel counts.
    pub cn: f64,
    /// Minimum quality ratio of x sizes.
    pub cnx: f64,
    /// Minimum quality ratio of y sizes.
    pub cny: f64,
    /// Minimum quality ratio of grey sums (strict `>`).
    pub csumg: f64,
    /// Half-width of the epipolar band, mm on the flat sensor plane.
    pub eps0: f64,
    /// Minimum clique correlation score (strict `>`).
    pub corrmin: f64,
}

/// `track.par`: velocity bounds (mm/frame), angle (gon) and acceleration (mm/frame^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// Minimum x displacement per frame, mm.
    pub dvxmin: f64,
    /// Maximum x displacement per frame, mm.
    pub dvxmax: f64,
    /// Minimum y displacement per frame, mm.
    pub dvymin: f64,
    /// Maximum y displacement per frame, mm.
    pub dvymax: f64,
    /// Minimum z displacement per frame, mm.
    pub dvzmin: f64,
    /// Maximum z displacement per frame, mm.
    pub dvzmax: f64,
    /// Maximum direction change, gon (400 per turn).
    pub dangle: f64,
    /// Maximum acceleration, mm/frame^2.
    pub dacc: f64,
    /// Create new particles from unused targets.
    pub add: bool,
}

/// `targ_rec.par` / `detect_plate.par`: particle detection thresholds.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetParams {
    /// Grey threshold per camera (the file holds 4).
    pub gvthres: Vec<i32>,
    /// Maximum grey discontinuity inside a blob.
    pub discont: i32,
    /// Pixel count bounds (inclusive).
    pub nnmin: i32,
    /// Maximum pixel count.
    pub nnmax: i32,
    /// Minimum bounding-box width, pixels.
    pub nxmin: i32,
    /// Maximum bounding-box width, pixels.
    pub nxmax: i32,
    /// Minimum bounding-box height, pixels.
    pub nymin: i32,
    /// Maximum bounding-box height, pixels.
    pub nymax: i32,
    /// Minimum grey sum (strict `>`).
    pub sumg_min: i32,
    /// Cross size for drawing (unused by algorithms).
    pub cr_sz: i32,
}

/// `orient.par`: which parameters a calibration frees.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OrientParams {
    /// Which calibration points: 0 all, 1 odd indices, 2 even indices, 3 skip multiples of 3.
    pub useflag: i32,
    /// Solve the principal distance.
    pub ccflag: bool,
    /// Solve xh.
    pub xhflag: bool,
    /// Solve yh.
    pub yhflag: bool,
    /// Solve k1.
    pub k1flag: bool,
    /// Solve k2.
    pub k2flag: bool,
    /// Solve k3.
    pub k3flag: bool,
    /// Solve p1.
    pub p1flag: bool,
    /// Solve p2.
    pub p2flag: bool,
    /// Solve scx.
    pub scxflag: bool,
    /// Solve she.
    pub sheflag: bool,
    /// Solve the glass-vector tilt.
    pub interfflag: bool,
}
