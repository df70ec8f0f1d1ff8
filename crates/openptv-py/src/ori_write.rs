//! Writing `.ori` / `.addpar` files byte for byte as liboptv's `write_ori`
//! (spec section 4.1; round-trip tested against optv in the pytest suite).

use std::fmt::Write as _;
use std::path::Path;

use openptv::camera::Calibration;
use openptv::formats::atomic::write_atomic;
use openptv::Result;

/// The `.ori` text of a calibration (liboptv's layout: position, angles, rotation matrix,
/// principal point and distance, glass vector).
pub fn format_ori(c: &Calibration) -> String {
    let e = &c.ext;
    let mut s = String::with_capacity(400);
    let _ = write!(
        s,
        "{:11.8} {:11.8} {:11.8}\n    {:10.8}  {:10.8}  {:10.8}\n\n",
        e.x0, e.y0, e.z0, e.omega, e.phi, e.kappa
    );
    for row in &e.dm {
        let _ = writeln!(s, "    {:10.7} {:10.7} {:10.7}", row[0], row[1], row[2]);
    }
    let _ = write!(
        s,
        "\n    {:8.4} {:8.4}\n    {:8.4}\n",
        c.int.xh, c.int.yh, c.int.cc
    );
    let _ = writeln!(
        s,
        "\n    {:20.15} {:20.15}  {:20.15}",
        c.glass[0], c.glass[1], c.glass[2]
    );
    s
}

/// The `.addpar` text (`k1 k2 k3 p1 p2 scx she`, `%.8f`, no trailing newline).
pub fn format_addpar(c: &Calibration) -> String {
    let a = &c.added;
    format!(
        "{:.8} {:.8} {:.8} {:.8} {:.8} {:.8} {:.8}",
        a.k1, a.k2, a.k3, a.p1, a.p2, a.scx, a.she
    )
}

/// Writes the `.ori` (and the `.addpar` when given) atomically.
pub fn write_calibration(c: &Calibration, ori: &Path, addpar: Option<&Path>) -> Result<()> {
    write_atomic(ori, format_ori(c).as_bytes())?;
    if let Some(a) = addpar {
        write_atomic(a, format_addpar(c).as_bytes())?;
    }
    Ok(())
}
