//! `openptv gui EXP_DIR [--port N] [--token T]`: the local browser GUI (crate
//! `openptv-gui`) on `http://127.0.0.1:PORT/?token=T`: camera images with their targets,
//! 3D trajectories, per-frame counts, a pipeline run with progress, trajectory downloads.

use std::path::PathBuf;

use anyhow::Context;

/// Arguments of `openptv gui`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `parameters/`, `cal/`, images, `res/`).
    pub exp_dir: PathBuf,
    /// Port (0: any free port; the address is printed on the first line).
    #[arg(long, value_name = "N", default_value_t = 8765)]
    pub port: u16,
    /// Address to listen on. Every request needs the token, a `Host` header naming this
    /// address (or localhost for a loopback address) and, for "Run", the page's `Origin`;
    /// but HTTP is not encrypted: on another address than the loopback one, anyone on the
    /// network path can read the token. Keep it on the local machine (use an SSH tunnel).
    #[arg(long, value_name = "IP", default_value = "127.0.0.1")]
    pub host: String,
    /// The secret every request must carry (1 to 512 characters of A-Z a-z 0-9 - . _ ~)
    /// [default: 48 random hex digits, new at each start]. Printed in the address on the
    /// first line. Command lines are visible to other users: prefer OPENPTV_GUI_TOKEN.
    #[arg(
        long,
        value_name = "T",
        env = "OPENPTV_GUI_TOKEN",
        hide_env_values = true
    )]
    pub token: Option<String>,
    /// Results folder, as `openptv run --out DIR`: the GUI reads `_targets` and `res/` there
    /// and "Run" writes there [default: the experiment folder, as liboptv].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Runs `openptv gui` (until interrupted).
pub fn run(args: Args) -> anyhow::Result<()> {
    let token = match &args.token {
        Some(t) => openptv_gui::Token::new(t),
        None => openptv_gui::Token::random(),
    }
    .map_err(|e| crate::exit::Usage(e.to_string()))?;
    let exp = crate::ctx::load_experiment(&args.exp_dir)
        .with_context(|| format!("loading experiment {}", args.exp_dir.display()))?;
    let addr = format!("{}:{}", args.host, args.port);
    let server = openptv_gui::Server::bind(&addr).map_err(|e| crate::exit::Usage(e.to_string()))?;
    let access = server.access(token);
    let url = access.url();
    let gui = match &args.out {
        Some(out) => openptv_gui::Gui::with_out_root(exp, out.clone(), access),
        None => openptv_gui::Gui::new(exp, access),
    };
    // Printed even with --quiet, address first (scripts read it from the first line):
    // without it the GUI cannot be used.
    println!(
        "{url}  (openptv gui: {}; Ctrl-C to stop)",
        args.exp_dir.display()
    );
    server.serve(gui);
    Ok(())
}
