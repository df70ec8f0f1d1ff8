//! Post-processing of tracked trajectories (Lüthi, Tsinober and Kinzelbach 2005, "Lagrangian
//! measurement of vorticity dynamics in turbulent flow", J. Fluid Mech. 528: the 3D-PTV
//! post-processing of the ETH "post-ptv" code, re-done from the paper):
//!
//! * [`filter`]: positions, velocities, accelerations (and jerk) from one moving polynomial
//!   fit per point over a window of frames; window chosen by the user or from the measured
//!   position noise ([`filter::estimate_noise`], [`filter::choose_half_window`]);
//! * [`validate`]: gaps between trajectories bridged (or left split), position outliers
//!   and acceleration / jerk limits **flagged** in [`filter::FilteredPoint::flags`], never
//!   dropped;
//! * [`gradient`]: the velocity gradient tensor at every point from its neighbours of the
//!   same frame within a radius (least-squares linear fit of `u(x)`), with the divergence as
//!   its quality and vorticity and strain rate derived;
//! * [`grid`]: Eulerian statistics (count, mean, RMS per bin of a user grid over a frame
//!   range).
//!
//! Pure computation on in-memory data: files are read and written by
//! [`crate::formats::postprocess`] and the front ends.
//!
//! Units, all in the world frame: positions in **mm**; time in **frames**, so velocities in
//! mm/frame, accelerations in mm/frame², jerk in mm/frame³ and velocity gradients in
//! 1/frame. [`filter::FilteredTrajectory::scaled`] converts to seconds for a frame rate.

pub mod filter;
pub mod gradient;
pub mod grid;
mod lstsq;
pub mod stats;
pub mod validate;

#[cfg(test)]
mod tests;

pub use filter::{
    choose_half_window, estimate_noise, filter_trajectories, filter_trajectory, FilterParams,
    FilteredPoint, FilteredTrajectory,
};
pub use gradient::{velocity_gradients, GradientParams, GradientPoint};
pub use grid::{bin_velocities, GridSpec, GridStats};
pub use validate::{bridge_gaps, flag_limits, Track, ValidateParams};

/// Euclidean distance, mm.
pub(crate) fn filter_dist(a: crate::vec3::Vec3, b: crate::vec3::Vec3) -> f64 {
    crate::vec3::norm(crate::vec3::sub(a, b))
}
