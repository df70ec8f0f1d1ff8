//! The detection stage on the bundled test_cavity (frames 10000-10004, 4 cameras) against
//! liboptv 0.3.2's `_targets` in `data/test_cavity/reference_liboptv/detect/` (produced by
//! `tools/liboptv_reference.py`: imread, `preprocess_image(img, 0, cpar, 25)`,
//! `target_recognition`, `sort_y`). Run with `--release` for speed (20 images of 1280x1024).

use std::path::Path;

use openptv::formats::experiment::Experiment;
use openptv::formats::targets::read_targets;
use openptv::pipeline::detect::{detect_frames, targets_file, DetectOptions};

/// The reference files hold x, y with 4 decimals (`%9.4f`): their rounding error is at most
/// 5e-5 px; the acceptance bound of the issue is 1e-3 px.
const POSITION_TOL_PX: f64 = 1e-3;

#[test]
fn test_cavity_targets_equal_liboptv() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity");
    let exp = Experiment::load(&root).unwrap();
    let frames = detect_frames(&exp, 10000, 10004, &DetectOptions::default()).unwrap();
    assert_eq!(frames.len(), 5);
    let refdir = root.join("reference_liboptv/detect");
    let mut checked = 0;
    let mut worst = 0.0f64;
    for f in &frames {
        for (cam, got) in f.cams.iter().enumerate() {
            // The reference lies flat in detect/: its name is the file name of the target path.
            let name = targets_file(&exp, &root, cam, f.frame);
            let path = refdir.join(name.file_name().unwrap());
            let want = read_targets(&path).unwrap();
            assert_eq!(got.len(), want.len(), "{}", path.display());
            for (g, w) in got.iter().zip(&want) {
                // tnr: the reference was written after correspondences filled it in.
                assert_eq!(
                    (g.pnr, g.n, g.nx, g.ny, g.sumg),
                    (w.pnr, w.n, w.nx, w.ny, w.sumg),
                    "{}",
                    path.display()
                );
                assert_eq!(g.tnr, -1);
                worst = worst.max((g.x - w.x).abs()).max((g.y - w.y).abs());
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 20);
    assert!(
        worst <= POSITION_TOL_PX,
        "worst position difference {worst} px"
    );
}
