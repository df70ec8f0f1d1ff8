//! `openptv gui EXP_DIR [--port N]`: the local browser GUI (crate `openptv-gui`) on
//! `http://127.0.0.1:PORT/`: camera images with their targets, 3D trajectories, per-frame
//! counts, a pipeline run with progress, trajectory downloads.

use std::path::PathBuf;

use anyhow::Context;

/// Arguments of `openptv gui`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `parameters/`, `cal/`, images, `res/`).
    pub exp_dir: PathBuf,
    /// Port on 127.0.0.1 (0: any free port).
    #[arg(long, value_name = "N", default_value_t = 8765)]
    pub port: u16,
    /// Address to listen on. The GUI has no authentication and "Run" writes into the
    /// experiment folder: keep it on the local machine.
    #[arg(long, value_name = "IP", default_value = "127.0.0.1")]
    pub host: String,
    /// Results folder, as `openptv run --out DIR`: the GUI reads `_targets` and `res/` there
    /// and "Run" writes there [default: the experiment folder, as liboptv].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Runs `openptv gui` (until interrupted).
pub fn run(args: Args) -> anyhow::Result<()> {
    let exp = crate::ctx::load_experiment(&args.exp_dir)
        .with_context(|| format!("loading experiment {}", args.exp_dir.display()))?;
    let gui = match &args.out {
        Some(out) => openptv_gui::Gui::with_out_root(exp, out.clone()),
        None => openptv_gui::Gui::new(exp),
    };
    let addr = format!("{}:{}", args.host, args.port);
    let dir = args.exp_dir.display().to_string();
    openptv_gui::serve(gui, &addr, |bound| {
        // Printed even with --quiet: without the address the GUI cannot be used.
        println!("openptv gui: {dir} at http://{bound}/ (Ctrl-C to stop)");
    })
    .map_err(|e| crate::exit::Usage(e.to_string()))?;
    Ok(())
}
