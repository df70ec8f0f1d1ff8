//! Crash safety of `openptv run`: the run on test_cavity (frames 10000..10004, `--out` a
//! fresh folder) is killed with SIGKILL at random moments spread over its duration. After
//! every kill each result file (`res/rt_is.*`, `res/ptv_is.*`, `res/added.*`,
//! `img/*_targets`) is absent or byte-identical to an undisturbed run's, anything else left
//! is a temporary file of the atomic writes that no result pattern matches, and a rerun
//! into the same folder (the killed run's lock went with it) ends with the undisturbed
//! run's files, byte for byte, and no temporary file left. Half of the folders get a second
//! kill, of a run started on the first one's leftovers, before the rerun.
//!
//! Short form (CI): 50 kills. Long form (docs/reliability.md):
//!
//!     OPENPTV_SOAK_KILLS=1000 OPENPTV_SOAK_SEED=7 \
//!         cargo test --release -p openptv-cli --test kill_soak -- --nocapture

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use common::{bin, cavity};
use openptv::formats::atomic::temp_file_owner;
use openptv::pipeline::lock::LOCK_FILE;

/// splitmix64: a seeded, reproducible sequence of kill moments.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Whether `rel` (relative to the output folder) is a result file a reader takes as one.
fn is_result(rel: &Path) -> bool {
    let name = rel.file_name().unwrap_or_default().to_string_lossy();
    let dir = rel.parent().map(|p| p.to_string_lossy().into_owned());
    match dir.as_deref() {
        Some("res") => ["rt_is.", "ptv_is.", "added."]
            .iter()
            .any(|p| name.starts_with(p)),
        Some("img") => name.ends_with("_targets"),
        _ => false,
    }
}

/// Every file below `dir` (relative path -> content).
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if let Ok(bytes) = std::fs::read(&p) {
                out.insert(p.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
    }
    out
}

fn spawn_run(out: &Path) -> Child {
    bin()
        .arg("run")
        .arg(cavity())
        .args(["--first", "10000", "--last", "10004", "--quiet", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Runs to the end; asserts success.
fn complete_run(out: &Path) -> Duration {
    let t0 = Instant::now();
    let o = spawn_run(out).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    t0.elapsed()
}

/// What a folder holds after a kill.
#[derive(Default)]
struct Seen {
    results: usize,
    temps: usize,
}

/// Checks the folder left by a kill against the undisturbed run's results.
fn check_after_kill(out: &Path, reference: &BTreeMap<PathBuf, Vec<u8>>, what: &str) -> Seen {
    let mut seen = Seen::default();
    for (rel, bytes) in files(out) {
        let name = rel.file_name().unwrap().to_string_lossy().into_owned();
        if rel == Path::new(LOCK_FILE) {
            continue;
        }
        if temp_file_owner(&name).is_some() {
            assert!(
                !is_result(&rel),
                "{what}: temporary file {rel:?} looks like a result"
            );
            seen.temps += 1;
            continue;
        }
        assert!(is_result(&rel), "{what}: unexpected file {rel:?}");
        let want = reference
            .get(&rel)
            .unwrap_or_else(|| panic!("{what}: {rel:?} is not written by an undisturbed run"));
        assert!(
            &bytes == want,
            "{what}: {rel:?} differs from the undisturbed run's ({} bytes, expected {})",
            bytes.len(),
            want.len()
        );
        seen.results += 1;
    }
    seen
}

#[test]
fn sigkilled_runs_leave_complete_files_and_a_rerun_finishes_them() {
    let kills: usize = env_or("OPENPTV_SOAK_KILLS", 50);
    let seed: u64 = env_or("OPENPTV_SOAK_SEED", 0x5eed);
    let t_start = Instant::now();
    let tmp = tempfile::tempdir().unwrap();

    // The undisturbed run: its files, and how long a run takes (process start to exit;
    // the slower of two, so that the kill moments cover the whole run).
    let ref_dir = tmp.path().join("reference");
    let d1 = complete_run(&ref_dir);
    let d2 = complete_run(&ref_dir);
    let duration = d1.max(d2);
    let mut reference = files(&ref_dir);
    reference.remove(Path::new(LOCK_FILE));
    assert_eq!(reference.len(), 5 * 3 + 5 * 4, "{:?}", reference.keys());
    assert!(reference.keys().all(|k| is_result(k)), "{reference:?}");

    let mut rng = Rng(seed);
    let mut done = 0;
    let mut folder = 0;
    let (mut mid_run, mut finished_first) = (0, 0);
    let (mut none, mut some, mut all) = (0, 0, 0);
    let (mut with_temps, mut temps) = (0, 0);
    let mut on_leftovers = 0;
    while done < kills {
        folder += 1;
        let out = tmp.path().join(format!("run{folder}"));
        // One kill, or two in a row on the same folder.
        let in_folder = if rng.unit() < 0.5 || done + 1 == kills {
            1
        } else {
            2
        };
        for k in 0..in_folder {
            let delay = duration.mul_f64(1.1 * rng.unit());
            let mut child = spawn_run(&out);
            std::thread::sleep(delay);
            match child.try_wait().unwrap() {
                Some(status) => {
                    assert!(status.success(), "run {folder} ended with {status}");
                    finished_first += 1;
                }
                None => {
                    child.kill().unwrap(); // SIGKILL
                    mid_run += 1;
                }
            }
            child.wait().unwrap();
            done += 1;
            if k > 0 {
                on_leftovers += 1;
            }
            let what = format!("kill {done} (folder {folder}, after {delay:?})");
            let seen = check_after_kill(&out, &reference, &what);
            match seen.results {
                0 => none += 1,
                n if n == reference.len() => all += 1,
                _ => some += 1,
            }
            if seen.temps > 0 {
                with_temps += 1;
                temps += seen.temps;
            }
        }
        // The rerun: the killed run's lock is gone with it; it ends with the undisturbed
        // run's files and removes the temporary files the kills left.
        complete_run(&out);
        let mut after = files(&out);
        after.remove(Path::new(LOCK_FILE));
        assert!(
            after == reference,
            "folder {folder}: rerun differs from the undisturbed run: {:?}",
            after
                .iter()
                .filter(|(k, v)| reference.get(*k) != Some(v))
                .map(|(k, _)| k)
                .collect::<Vec<_>>()
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
    println!(
        "kill soak (seed {seed}): {done} kills in {folder} folders ({on_leftovers} on a killed \
         run's leftovers) over a run of {:.0} ms: {mid_run} killed mid-run, {finished_first} \
         finished before the kill; result files present after a kill: none {none}, some \
         {some}, all {all}; {with_temps} kills left {temps} temporary files (all removed by \
         the rerun); {folder} reruns byte-identical; {:.1} s",
        duration.as_secs_f64() * 1e3,
        t_start.elapsed().as_secs_f64()
    );
    // The kill moments must have hit the run itself, not only before or after it.
    assert!(mid_run > kills / 2, "{mid_run} of {kills} kills mid-run");
}
