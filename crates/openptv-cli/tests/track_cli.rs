//! `openptv track` end to end on a copy of data/test_cavity's sequence-step outputs:
//! forward then backward into `--out DIR` reproduce liboptv 0.3.2's files
//! (`data/test_cavity/reference_liboptv/{forward,backward}/`, from tools/liboptv_reference.py),
//! and the inputs are left untouched; `openptv track --both` leaves the files of the two
//! commands, byte for byte.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{cavity, copy_dir};

fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    for sub in ["res", "img"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            v.push((p.clone(), std::fs::read(&p).unwrap()));
        }
    }
    v.sort();
    v
}

/// A fresh experiment folder: test_cavity's parameters and calibrations, liboptv's
/// sequence-step outputs as `res/`, its `_targets` files as `img/`.
fn experiment() -> tempfile::TempDir {
    let exp = tempfile::tempdir().unwrap();
    let c = cavity();
    copy_dir(&c.join("parameters"), &exp.path().join("parameters"));
    copy_dir(&c.join("cal"), &exp.path().join("cal"));
    copy_dir(
        &c.join("reference_liboptv/sequence"),
        &exp.path().join("res"),
    );
    copy_dir(&c.join("reference_liboptv/detect"), &exp.path().join("img"));
    exp
}

/// Every file under `dir`, recursively, with its content (paths relative to `dir`).
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, v: &mut Vec<(PathBuf, Vec<u8>)>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, v);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_path_buf();
                v.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

fn track(exp: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_openptv"))
        .arg("track")
        .arg(exp)
        .args(["--first", "10000", "--last", "10004", "--quiet"])
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn track_forward_and_backward_into_out_dir() {
    let exp = experiment();
    let c = cavity();
    let before = snapshot(exp.path());
    let out = exp.path().join("tracked");
    let bin = env!("CARGO_BIN_EXE_openptv");
    for extra in [&[][..], &["--backward"][..]] {
        let st = Command::new(bin)
            .arg("track")
            .arg(exp.path())
            .args(["--first", "10000", "--last", "10004", "--quiet", "--out"])
            .arg(&out)
            .args(extra)
            .status()
            .unwrap();
        assert!(st.success());
        let stage = if extra.is_empty() {
            "forward"
        } else {
            "backward"
        };
        for f in 10000..=10004 {
            for kind in ["rt_is", "ptv_is", "added"] {
                let n = format!("{kind}.{f}");
                let want = std::fs::read(c.join("reference_liboptv").join(stage).join(&n)).unwrap();
                assert_eq!(std::fs::read(out.join(&n)).unwrap(), want, "{stage}/{n}");
            }
        }
    }
    assert!(out.join("cam1.10004_targets").exists());
    assert_eq!(snapshot(exp.path()), before, "inputs unchanged");
    // A missing input is a clear error, not a panic.
    let o = Command::new(bin)
        .arg("track")
        .arg(exp.path())
        .args(["--first", "10000", "--last", "10009", "--quiet"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("rt_is.10005"), "{msg}");
}

#[test]
fn both_in_one_run_leaves_the_files_of_the_two_commands() {
    // In place (liboptv's layout): every file of the folder, the rewritten `_targets`
    // included, as `track` then `track --backward` leave it; rt_is/ptv_is/added as
    // liboptv 0.3.2's backward pass (reference_liboptv/backward/) leaves them.
    let (two, one) = (experiment(), experiment());
    for args in [&[][..], &["--backward"][..]] {
        let o = track(two.path(), args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let o = track(one.path(), &["--both"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(tree(one.path()), tree(two.path()), "in place");
    let refd = cavity().join("reference_liboptv/backward");
    for f in 10000..=10004 {
        for kind in ["rt_is", "ptv_is", "added"] {
            let n = format!("{kind}.{f}");
            let want = std::fs::read(refd.join(&n)).unwrap();
            assert_eq!(
                std::fs::read(one.path().join("res").join(&n)).unwrap(),
                want,
                "{n}"
            );
        }
    }
    // The printed summaries: the forward's, then the backward's, as the two commands.
    let run = |exp: &Path, args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_openptv"))
            .arg("track")
            .arg(exp)
            .args(["--first", "10000", "--last", "10004"])
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success());
        String::from_utf8(o.stdout).unwrap()
    };
    let (a, b) = (experiment(), experiment());
    let printed = run(a.path(), &[]) + &run(a.path(), &["--backward"]);
    assert!(printed.contains("step: 10001"), "{printed}");
    assert_eq!(run(b.path(), &["--both"]), printed);

    // Into --out DIR: the same files there, the inputs untouched.
    let (two, one) = (experiment(), experiment());
    let before = tree(one.path());
    let out2 = two.path().join("tracked");
    let out1 = one.path().join("tracked");
    for args in [&[][..], &["--backward"][..]] {
        let mut a = vec!["--out", out2.to_str().unwrap()];
        a.extend_from_slice(args);
        assert!(track(two.path(), &a).status.success());
    }
    let o = track(one.path(), &["--both", "--out", out1.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(tree(&out1), tree(&out2), "--out");
    assert!(out1.join("cam4.10004_targets").exists());
    std::fs::remove_dir_all(&out1).unwrap();
    assert_eq!(tree(one.path()), before, "inputs unchanged");
    // --backward and --both exclude each other.
    assert!(!track(one.path(), &["--both", "--backward"])
        .status
        .success());
}

#[test]
fn both_in_one_run_reports_bad_inputs_and_writes_nothing() {
    let exp = experiment();
    let before = tree(exp.path());
    // A missing frame.
    let o = Command::new(env!("CARGO_BIN_EXE_openptv"))
        .arg("track")
        .arg(exp.path())
        .args(["--first", "10000", "--last", "10005", "--quiet", "--both"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("rt_is.10005"), "{msg}");
    assert_eq!(
        tree(exp.path()),
        before,
        "nothing written on a missing file"
    );
    // A bad line in a `_targets` file of the last frame: file and line named, nothing
    // written (all inputs are read before the first output).
    let bad = exp.path().join("img/cam3.10004_targets");
    let text = std::fs::read_to_string(&bad).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[3] = "   2 1125.8512    x.1243    48     9     7  1289  1009";
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let before = tree(exp.path());
    let o = track(exp.path(), &["--both"]);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("cam3.10004_targets:4"), "{msg}");
    assert_eq!(tree(exp.path()), before, "nothing written on a bad line");
    // A bad line in rt_is.
    let exp = experiment();
    let bad = exp.path().join("res/rt_is.10001");
    let text = std::fs::read_to_string(&bad).unwrap();
    std::fs::write(&bad, text.replacen('\n', "\nnot a record\n", 1)).unwrap();
    let before = tree(exp.path());
    let o = track(exp.path(), &["--both"]);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("rt_is.10001:2"), "{msg}");
    assert_eq!(
        tree(exp.path()),
        before,
        "nothing written on a bad rt_is line"
    );
}

#[test]
fn both_in_one_run_with_a_backward_pass_creating_particles() {
    // With --fix-backward-add the backward pass changes rt_is and _targets of the frames
    // it creates particles in: those files are rewritten after the forward's.
    let (two, one) = (experiment(), experiment());
    let fix = "--fix-backward-add";
    assert!(track(two.path(), &[fix]).status.success());
    assert!(track(two.path(), &["--backward", fix]).status.success());
    let forward_only = experiment();
    assert!(track(forward_only.path(), &[fix]).status.success());
    for f in ["res/rt_is.10002", "img/cam2.10002_targets"] {
        let read = |d: &Path| std::fs::read(d.join(f)).unwrap();
        assert_ne!(
            read(forward_only.path()),
            read(two.path()),
            "backward changed {f}"
        );
    }
    let o = track(one.path(), &["--both", fix]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(tree(one.path()), tree(two.path()));
}

#[test]
fn both_in_one_run_with_an_empty_frame() {
    // An empty frame in the middle (no particles, its targets unused; liboptv reads the
    // empty rt_is as -1 particles: the frame is
    // unreadable and its slot keeps the previous frame's targets): the backward pass may
    // rewrite that frame's rt_is / _targets even without creating particles, and
    // `--both` leaves the files of the two commands, in liboptv's compatible default and
    // with --fix-empty-frames.
    for extra in [&[][..], &["--fix-empty-frames"][..]] {
        let (two, one) = (experiment(), experiment());
        for d in [two.path(), one.path()] {
            std::fs::write(d.join("res/rt_is.10002"), "0\n").unwrap();
            // The frame's targets stay, none used by a particle (tnr -1).
            for cam in 1..=4 {
                let p = d.join(format!("img/cam{cam}.10002_targets"));
                let text = std::fs::read_to_string(&p).unwrap();
                let mut lines = text.lines();
                let mut out = format!("{}\n", lines.next().unwrap());
                for l in lines {
                    let mut f: Vec<&str> = l.split_whitespace().collect();
                    *f.last_mut().unwrap() = "-1";
                    out += &f.join(" ");
                    out.push('\n');
                }
                std::fs::write(&p, out).unwrap();
            }
        }
        let mut back = vec!["--backward"];
        back.extend_from_slice(extra);
        for args in [extra, &back[..]] {
            let o = track(two.path(), args);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        }
        let mut both = vec!["--both"];
        both.extend_from_slice(extra);
        let o = track(one.path(), &both);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(tree(one.path()), tree(two.path()), "{extra:?}");
    }
}

/// The tracking command's malloc settings (crates/openptv-cli/src/memory.rs) change no byte:
/// `--both` with them and with glibc's defaults (`OPENPTV_MALLOC=system`) leaves the same
/// folder, whose rt_is/ptv_is/added are liboptv 0.3.2's backward results.
#[test]
fn malloc_settings_change_no_output() {
    let (tuned, system) = (experiment(), experiment());
    let o = track(tuned.path(), &["--both"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(env!("CARGO_BIN_EXE_openptv"))
        .env("OPENPTV_MALLOC", "system")
        .arg("track")
        .arg(system.path())
        .args(["--first", "10000", "--last", "10004", "--quiet", "--both"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(tree(tuned.path()), tree(system.path()));
    let refd = cavity().join("reference_liboptv/backward");
    let want = std::fs::read(refd.join("ptv_is.10002")).unwrap();
    assert_eq!(
        std::fs::read(tuned.path().join("res/ptv_is.10002")).unwrap(),
        want
    );
}
