//! `openptv info EXP_DIR`: what an experiment folder holds.

use std::path::PathBuf;

/// Arguments of `openptv info`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `parameters/`, `cal/`, images).
    pub exp_dir: PathBuf,
}

/// Runs `openptv info`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let exp = crate::ctx::load_experiment(&args.exp_dir)?;
    let c = &exp.control;
    println!("cameras: {}", c.num_cams);
    println!(
        "image size: {} x {} px, pixel {} x {} mm",
        c.imx, c.imy, c.pix_x, c.pix_y
    );
    println!(
        "media: n1 {} | glass n2 {} d {} mm | n3 {}",
        c.mm.n1, c.mm.n2, c.mm.d, c.mm.n3
    );
    println!("frames: {} .. {}", exp.sequence.first, exp.sequence.last);
    for (i, cal) in exp.cals.iter().enumerate() {
        let e = &cal.ext;
        println!(
            "cam{}: position ({:.3}, {:.3}, {:.3}) mm, cc {:.4} mm, images {}",
            i + 1,
            e.x0,
            e.y0,
            e.z0,
            cal.int.cc,
            exp.sequence.img_base_names[i]
        );
    }
    Ok(())
}
