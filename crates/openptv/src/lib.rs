//! # openptv: 3D particle tracking velocimetry
//!
//! The science of openptv-rs, the Rust successor of OpenPTV's liboptv: a camera model with
//! multimedia refraction and Brown/affine distortion, image preprocessing and particle
//! detection, epipolar correspondences, 3D reconstruction, 4-frame tracking, calibration.
//! With liboptv's parameters the results equal liboptv 0.3.2's.
//!
//! ## Conventions
//! * **pixel**: origin at the top-left image corner, x right, y down, pixel centre at `i + 0.5`;
//! * **metric**: sensor mm, origin at the image centre, x right, y up;
//! * **flat**: metric with distortion and principal point removed;
//! * **world**: mm, the frame of the calibration body; angles in radians, except the
//!   tracking angle limit in gon (400 per turn), as liboptv.
//!
//! Algorithms take data and parameter structs and never touch the filesystem; the legacy
//! files are read and written by [`formats`].
//!
//! ## Pipeline modules
//! [`camera`] (calibration model) -> [`transforms`] (pixel/metric/flat) -> [`multimedia`]
//! (refraction, ray tracing) -> [`projection`] (3D to image) -> [`epipolar`] ->
//! [`reconstruction`] (ray intersection).

pub mod calibration;
pub mod camera;
pub mod correspondences;
pub mod detection;
pub mod epipolar;
pub mod error;
pub mod formats;
pub mod image_processing;
pub mod ipr;
mod isa;
pub mod multimedia;
pub mod params;
pub mod pipeline;
pub mod postprocess;
pub mod projection;
pub mod reconstruction;
mod sort;
pub mod target;
pub mod tracking;
pub mod trajectories;
pub mod transforms;
pub mod vec3;

pub use error::{Error, Result};
pub mod score;
pub mod stb;
pub mod synth;
