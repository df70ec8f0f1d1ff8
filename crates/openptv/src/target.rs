//! A detected particle image ("target") in one camera, liboptv's `target`.

/// One target: sub-pixel centroid and blob statistics, in **pixel** coordinates
/// (origin at the top-left corner, y down; a blob centred on pixel `j` has `x = j + 0.5`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// Index of the target in its camera's list (the `_targets` file's first column).
    pub pnr: i32,
    /// Centroid x, pixels.
    pub x: f64,
    /// Centroid y, pixels.
    pub y: f64,
    /// Pixel count.
    pub n: i32,
    /// Bounding-box width, pixels.
    pub nx: i32,
    /// Bounding-box height, pixels.
    pub ny: i32,
    /// Sum of grey values.
    pub sumg: i32,
    /// Row (0-based) of the 3D particle in the frame's `rt_is` using this target, or -1.
    pub tnr: i32,
}

/// liboptv's `CORRES_NONE`: a target not used by any particle.
pub const CORRES_NONE: i32 = -1;
