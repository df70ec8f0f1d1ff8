//! Calibration of cameras from known 3D points: liboptv's `orient` (full Gauss-Markov
//! orientation), `raw_orient` (exterior orientation from a few clicked points) and
//! `sortgrid` (matching detections to the projected calibration body), plus a robust
//! target-plate pipeline ([`plate`]) and residual plots ([`report`]).
//!
//! Frames: calibration body points in world mm; detections in pixels; residuals of the
//! adjustment in metric sensor mm (converted to pixels by the reports).
//! Everything here is pure computation over in-memory data.

pub mod dumbbell;
pub mod lsq;
pub mod multi;
pub mod orient;
pub mod plate;
pub mod pnp;
pub mod raw_orient;
pub mod report;
pub mod sortgrid;
pub mod vsc;

pub use dumbbell::{
    calibrate_dumbbell, pair_dumbbell_ends, DumbbellFrame, DumbbellOptions, DumbbellResult,
};
pub use multi::{calibrate_multi_plane, shake, MultiPlaneResult, Plane, ShakeResult};
pub use orient::{orient, orient_with, OrientOptions, OrientResult};
pub use plate::{calibrate_plate, calibrate_plate_robust, PlateResult, RobustOptions};
pub use pnp::{click_residuals_px, pose_from_points};
pub use raw_orient::{raw_orient, RawOrient};
pub use sortgrid::{nearest_neighbour_pix, sortgrid};

/// liboptv's `PT_UNUSED`: a calibration point without a matched detection.
pub const PT_UNUSED: i32 = -999;

/// Why a calibration could not be computed. The input calibration is never modified.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibError {
    /// Fewer usable point correspondences than the adjustment needs.
    #[error("too few calibration points: {got} usable, at least {needed} needed")]
    TooFewPoints {
        /// Usable correspondences found.
        got: usize,
        /// Minimum required.
        needed: usize,
    },
    /// The normal equations are singular or produced non-finite numbers (all points on a
    /// line, points behind the camera, a parameter without influence, ...).
    #[error("degenerate configuration: {0}")]
    Degenerate(String),
    /// The fit converged but does not explain the data (robust mode's quality check).
    #[error("unreliable calibration: {0}")]
    Unreliable(String),
    /// The iteration did not reach its convergence threshold.
    #[error("orientation did not converge in {iterations} iterations (last largest step {last_step:.3e})")]
    NotConverged {
        /// Iterations performed.
        iterations: usize,
        /// Largest absolute parameter update of the last iteration.
        last_step: f64,
    },
}
