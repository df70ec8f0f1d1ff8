//! Small 3-vector helpers on `[f64; 3]`, evaluated in liboptv's operation order so that
//! results agree with it bit for bit (e.g. the norm is `sqrt((x*x + y*y) + z*z)`).

/// A 3-vector (mm in world or camera frames, or a unit direction).
pub type Vec3 = [f64; 3];

/// `a + b`.
#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a - b`.
#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a * s`.
#[inline]
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Dot product, summed left to right.
#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Euclidean norm `sqrt((x*x + y*y) + z*z)`.
#[inline]
pub fn norm(a: Vec3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// `a * (1/|a|)` (liboptv's `unit_vector` multiplies by the reciprocal, which rounds
/// differently from dividing); the zero vector stays zero.
#[inline]
pub fn unit(a: Vec3) -> Vec3 {
    let n = norm(a);
    let n = if n == 0.0 { 1.0 } else { n };
    scale(a, 1. / n)
}

/// Cross product `a x b`.
#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `m * v` for a row-major 3x3 matrix (row i dotted with v).
#[inline]
pub fn mat_vec(m: &[[f64; 3]; 3], v: Vec3) -> Vec3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}
