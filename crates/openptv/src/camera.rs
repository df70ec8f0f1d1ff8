//! The camera model: exterior orientation (pose), interior orientation (principal point and
//! distance), the glass vector of the refracting window, and the added (Brown + affine)
//! distortion parameters, as liboptv's `Calibration`.
//!
//! Conventions (liboptv's):
//! * world frame in mm;
//! * the camera local frame has its origin at the projection centre `(x0, y0, z0)`; the image
//!   plane is at local `z = -cc`; global to local is `dm^T (P - C)`, local to global `dm v`;
//! * `dm = Rx(omega) Ry(phi) Rz(kappa)`, angles in radians, recomputed from the angles
//!   whenever they change (the matrix stored in an `.ori` file is ignored on reading).

use crate::error::{Error, Result};
use crate::vec3::Vec3;

/// Exterior orientation: projection centre (mm) and angles (rad).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Exterior {
    /// Projection centre x, world mm.
    pub x0: f64,
    /// Projection centre y, world mm.
    pub y0: f64,
    /// Projection centre z, world mm.
    pub z0: f64,
    /// Rotation about x, rad.
    pub omega: f64,
    /// Rotation about y, rad.
    pub phi: f64,
    /// Rotation about z, rad.
    pub kappa: f64,
    /// Rotation matrix (row-major), local to global; kept in sync by [`Exterior::new`] and
    /// [`Exterior::update_rotation`].
    pub dm: [[f64; 3]; 3],
}

impl Exterior {
    /// A pose from position (mm) and angles (rad), with the rotation matrix computed.
    pub fn new(pos: Vec3, omega: f64, phi: f64, kappa: f64) -> Self {
        let mut e = Exterior {
            x0: pos[0],
            y0: pos[1],
            z0: pos[2],
            omega,
            phi,
            kappa,
            dm: [[0.0; 3]; 3],
        };
        e.update_rotation();
        e
    }

    /// Projection centre, world mm.
    pub fn position(&self) -> Vec3 {
        [self.x0, self.y0, self.z0]
    }

    /// Recomputes `dm` from the angles (liboptv's `rotation_matrix`).
    pub fn update_rotation(&mut self) {
        self.dm = rotation_matrix(self.omega, self.phi, self.kappa);
    }
}

/// liboptv's `rotation_matrix`: `Rx(omega) Ry(phi) Rz(kappa)`, row-major.
pub fn rotation_matrix(omega: f64, phi: f64, kappa: f64) -> [[f64; 3]; 3] {
    let (cp, sp) = (phi.cos(), phi.sin());
    let (co, so) = (omega.cos(), omega.sin());
    let (ck, sk) = (kappa.cos(), kappa.sin());
    [
        [cp * ck, -cp * sk, sp],
        [co * sk + so * sp * ck, co * ck - so * sp * sk, -so * cp],
        [so * sk - co * sp * ck, so * ck + co * sp * sk, co * cp],
    ]
}

/// Interior orientation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interior {
    /// Principal point shift x, sensor mm.
    pub xh: f64,
    /// Principal point shift y, sensor mm.
    pub yh: f64,
    /// Principal distance, mm.
    pub cc: f64,
}

/// Brown (radial k1..k3, decentering p1, p2) and affine (scale `scx`, shear `she` in rad)
/// distortion parameters, liboptv's `ap_52` (the `.addpar` file).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AddedPar {
    /// Radial distortion, mm^-2.
    pub k1: f64,
    /// Radial distortion, mm^-4.
    pub k2: f64,
    /// Radial distortion, mm^-6.
    pub k3: f64,
    /// Decentering, mm^-1.
    pub p1: f64,
    /// Decentering, mm^-1.
    pub p2: f64,
    /// Affine x scale (1 = none).
    pub scx: f64,
    /// Shear angle, rad.
    pub she: f64,
}

impl Default for AddedPar {
    /// No distortion: `0 0 0 0 0 1 0`.
    fn default() -> Self {
        AddedPar {
            k1: 0.0,
            k2: 0.0,
            k3: 0.0,
            p1: 0.0,
            p2: 0.0,
            scx: 1.0,
            she: 0.0,
        }
    }
}

/// Which Brown/affine distortion model, and which inverse, a calibration uses.
///
/// The two `Optv032*` variants share optv 0.3.2's distortion (`flat_to_dist`) and differ in
/// the correction used by `dist_to_flat`; `Classic` is the older model with both directions
/// its own. See `docs/camera_model.md` for the formulas and the differences.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum DistortionModel {
    /// optv 0.3.2 exactly (the 2025 model): its distortion, and its `correct_brown_affine_exact`,
    /// which inverts the *classic* affine part and so misses by `(scx - 1) * y` when
    /// `scx != 1`. The compatibility default.
    #[default]
    Optv032,
    /// The 2025 distortion with a correction that really inverts it (closed-form affine
    /// inverse, Newton on the Brown part; round trip to 1e-12 mm). Differs from `Optv032` by
    /// about `(scx - 1) * y` when `scx != 1`, and otherwise by optv's iteration tolerance
    /// (up to `tol`).
    Optv032Consistent,
    /// The classic model of liboptv 2016-2024 (= 3DPTV, openptv-python): its own distortion
    /// (`scx` scales x only; the y decentering term uses the distorted x) and its iterative
    /// correction (relative tolerance). For calibrations made with those versions; it is
    /// self-consistent up to its iteration tolerance. Equals `Optv032` when `scx = 1`,
    /// `she = 0` and `p1 = 0` in the forward direction.
    Classic,
}

/// A camera: pose, interior orientation, glass vector and distortion.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Calibration {
    /// Exterior orientation.
    pub ext: Exterior,
    /// Interior orientation.
    pub int: Interior,
    /// Glass vector (world mm): from the world origin to the window's object-side surface,
    /// normal to it, pointing toward the camera side. Must not be zero with refraction.
    pub glass: Vec3,
    /// Distortion parameters.
    pub added: AddedPar,
    /// Distortion model and inverse used by the transforms.
    pub model: DistortionModel,
}

impl Calibration {
    /// A calibration with validated values (finite numbers, `scx != 0`, `cos(she) != 0`).
    /// A principal distance `cc` of 0 is accepted, as liboptv and optv do (every point then
    /// projects onto the principal point); `openptv check` reports it.
    pub fn new(ext: Exterior, int: Interior, glass: Vec3, added: AddedPar) -> Result<Self> {
        let c = Calibration {
            ext,
            int,
            glass,
            added,
            model: DistortionModel::default(),
        };
        c.validate()?;
        Ok(c)
    }

    /// The same calibration using distortion model `model`.
    pub fn with_model(mut self, model: DistortionModel) -> Self {
        self.model = model;
        self
    }

    /// Checks the values the camera model divides by.
    pub fn validate(&self) -> Result<()> {
        let e = &self.ext;
        let vals = [
            e.x0,
            e.y0,
            e.z0,
            e.omega,
            e.phi,
            e.kappa,
            self.int.xh,
            self.int.yh,
            self.int.cc,
            self.glass[0],
            self.glass[1],
            self.glass[2],
            self.added.k1,
            self.added.k2,
            self.added.k3,
            self.added.p1,
            self.added.p2,
            self.added.scx,
            self.added.she,
        ];
        if vals.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("calibration", "all values must be finite"));
        }
        if self.added.scx == 0.0 || self.added.she.cos() == 0.0 {
            return Err(Error::invalid("scx/she", "affine terms must be invertible"));
        }
        Ok(())
    }
}
