//! Progress reporting for every subcommand: terminal bars (indicatif) that appear only for
//! steps running longer than a second, or JSON lines on stderr for GUIs and scripts.
//!
//! JSON format, one object a line: `{"stage":"check","done":12,"total":20}`; the first line
//! of a stage has `done` 0, the last one `done == total`; lines come at most every 100 ms
//! in between. Core algorithms report through a `FnMut(done, total)` callback:
//!
//! ```ignore
//! let stage = progress::stage("detect", frames.len());
//! openptv::something(&data, &mut stage.callback());
//! stage.finish();
//! ```

use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How progress is reported (`--progress`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ProgressMode {
    /// Progress bars on a terminal, for steps longer than a second.
    #[default]
    Bar,
    /// One JSON object a line on stderr: {"stage":..,"done":..,"total":..}.
    Json,
    /// No progress output.
    None,
}

/// Steps shorter than this never show a bar.
const BAR_DELAY: Duration = Duration::from_secs(1);
/// Minimum interval between two JSON lines of a stage (except the first and the last).
const JSON_INTERVAL: Duration = Duration::from_millis(100);

/// One reported stage ("detect", "check images", ...). Thread-safe: `set`/`inc` may be
/// called from rayon workers.
#[derive(Debug)]
pub struct Stage {
    name: String,
    mode: ProgressMode,
    bar: ProgressBar,
    shown: AtomicBool,
    start: Instant,
    done: AtomicU64,
    total: AtomicU64,
    /// Time and (done, total) of the last JSON line.
    last_json: Mutex<Option<(Instant, u64, u64)>>,
}

/// Starts a stage with `total` steps, in the mode of the global flags (`--quiet` hides
/// bars; an explicit `--progress json` is kept).
pub fn stage(name: &str, total: usize) -> Stage {
    let g = crate::ctx::global();
    let mode = match g.progress {
        ProgressMode::Bar if g.quiet => ProgressMode::None,
        m => m,
    };
    Stage::new(name, total as u64, mode)
}

impl Stage {
    /// A stage reporting in `mode`.
    pub fn new(name: &str, total: u64, mode: ProgressMode) -> Stage {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
        if let Ok(style) = ProgressStyle::with_template(
            "{prefix:>14} [{bar:40}] {pos}/{len} ({elapsed}, eta {eta})",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_prefix(name.to_string());
        let s = Stage {
            name: name.to_string(),
            mode,
            bar,
            shown: AtomicBool::new(false),
            start: Instant::now(),
            done: AtomicU64::new(0),
            total: AtomicU64::new(total),
            last_json: Mutex::new(None),
        };
        s.report(false);
        s
    }

    /// Sets the progress to `done` of `total` steps.
    pub fn set(&self, done: u64, total: u64) {
        self.total.store(total, Ordering::Relaxed);
        self.done.store(done, Ordering::Relaxed);
        self.report(false);
    }

    /// Adds `n` finished steps.
    pub fn inc(&self, n: u64) {
        self.done.fetch_add(n, Ordering::Relaxed);
        self.report(false);
    }

    #[allow(dead_code)] // API for the pipeline subcommands
    /// A callback for the core library's `FnMut(done, total)` progress parameters.
    pub fn callback(&self) -> impl FnMut(usize, usize) + '_ {
        move |done, total| self.set(done as u64, total as u64)
    }

    /// Ends the stage (last JSON line, bar cleared).
    pub fn finish(self) {
        let total = self.total.load(Ordering::Relaxed);
        self.done.store(total, Ordering::Relaxed);
        self.report(true);
        self.bar.finish_and_clear();
    }

    fn report(&self, last: bool) {
        let done = self.done.load(Ordering::Relaxed);
        let total = self.total.load(Ordering::Relaxed);
        match self.mode {
            ProgressMode::None => {}
            ProgressMode::Bar => {
                if !self.shown.load(Ordering::Relaxed) && self.start.elapsed() >= BAR_DELAY {
                    self.shown.store(true, Ordering::Relaxed);
                    self.bar.set_draw_target(ProgressDrawTarget::stderr());
                }
                self.bar.set_length(total);
                self.bar.set_position(done);
            }
            ProgressMode::Json => {
                let Ok(mut last_json) = self.last_json.lock() else {
                    return;
                };
                let now = Instant::now();
                let due = match *last_json {
                    None => true,
                    Some((_, d, t)) if (d, t) == (done, total) => false,
                    Some((at, _, _)) => last || done >= total || now - at >= JSON_INTERVAL,
                };
                if due {
                    *last_json = Some((now, done, total));
                    let name = serde_json::Value::from(self.name.as_str());
                    let mut err = std::io::stderr().lock();
                    let _ = writeln!(
                        err,
                        "{{\"stage\":{name},\"done\":{done},\"total\":{total}}}"
                    );
                }
            }
        }
    }
}

/// Stages that follow one another, fed by a `Fn(stage, done, total)`-style callback (the
/// core pipeline's `Progress` events): a new stage name finishes the previous stage.
#[derive(Debug, Default)]
pub struct Stages {
    current: Mutex<Option<Stage>>,
}

impl Stages {
    /// No stage yet.
    pub fn new() -> Stages {
        Stages::default()
    }

    /// Reports `done` of `total` steps of `name` (thread-safe).
    pub fn report(&self, name: &str, done: usize, total: usize) {
        let Ok(mut cur) = self.current.lock() else {
            return;
        };
        if cur.as_ref().is_none_or(|s| s.name != name) {
            if let Some(old) = cur.take() {
                old.finish();
            }
            *cur = Some(stage(name, total));
        }
        if let Some(s) = cur.as_ref() {
            s.set(done as u64, total as u64);
        }
    }

    /// Finishes the last stage.
    pub fn finish(&self) {
        if let Some(s) = self.current.lock().ok().and_then(|mut c| c.take()) {
            s.finish();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn callback_updates_counts() {
        let s = Stage::new("t", 10, ProgressMode::None);
        {
            let mut cb = s.callback();
            cb(3, 12);
        }
        assert_eq!(s.done.load(Ordering::Relaxed), 3);
        assert_eq!(s.total.load(Ordering::Relaxed), 12);
        s.inc(2);
        assert_eq!(s.done.load(Ordering::Relaxed), 5);
        s.finish();
    }
}
