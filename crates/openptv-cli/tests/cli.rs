//! Integration tests of the `openptv` binary: `--help` golden files, one test per error
//! path (exit code and message), and YAML <-> .par round trips over every parameter set of
//! the repository (test_cavity's folder and YAMLs, liboptv's fodder folders).
//!
//! Regenerate the golden files with `OPENPTV_UPDATE_GOLDEN=1 cargo test -p openptv-cli --test cli`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use openptv::formats::parameter_set::ParameterSet;
use openptv::formats::yaml;

/// Exit codes of docs/cli.md.
const EXIT_RUNTIME: i32 = 1;
const EXIT_USAGE: i32 = 2;
const EXIT_BAD_INPUT: i32 = 3;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn cavity() -> PathBuf {
    repo().join("data/test_cavity")
}

fn openptv(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_openptv"))
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("the openptv binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 test paths")
}

/// A copy of test_cavity's parameters, calibration and images in a temp folder.
fn cavity_copy() -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    for sub in ["parameters", "cal", "img"] {
        let from = cavity().join(sub);
        let to = tmp.path().join(sub);
        std::fs::create_dir_all(&to).unwrap();
        for e in std::fs::read_dir(&from).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_file() {
                std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
            }
        }
    }
    for f in ["parameters_Run1.yaml", "parameters_Run1_1.yaml"] {
        std::fs::copy(cavity().join(f), tmp.path().join(f)).unwrap();
    }
    tmp
}

fn golden(name: &str, actual: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name);
    if std::env::var_os("OPENPTV_UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, actual).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|_| {
        panic!(
            "{} missing; run with OPENPTV_UPDATE_GOLDEN=1",
            path.display()
        )
    });
    assert_eq!(
        actual,
        expected,
        "{} differs; if intended, regenerate with OPENPTV_UPDATE_GOLDEN=1",
        path.display()
    );
}

#[test]
fn help_matches_golden_files() {
    let top = openptv(&["--help"]);
    assert!(top.status.success());
    golden("help.txt", &stdout(&top));
    // Every subcommand listed by the top-level help has a golden file.
    let text = stdout(&top);
    let subs: Vec<&str> = text
        .split("Commands:\n")
        .nth(1)
        .unwrap()
        .lines()
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|&c| c != "help")
        .collect();
    assert!(
        subs.contains(&"check") && subs.contains(&"convert"),
        "{subs:?}"
    );
    for sub in subs {
        let o = openptv(&[sub, "--help"]);
        assert!(o.status.success(), "{sub} --help");
        golden(&format!("help_{sub}.txt"), &stdout(&o));
    }
}

#[test]
fn usage_error_exits_2() {
    let o = openptv(&["check"]);
    assert_eq!(o.status.code(), Some(EXIT_USAGE));
    assert!(stderr(&o).contains("EXP_DIR"), "{}", stderr(&o));
    let o = openptv(&["convert", s(&cavity()), "--to", "xml"]);
    assert_eq!(o.status.code(), Some(EXIT_USAGE));
    let o = openptv(&["--jobs", "many", "info", s(&cavity())]);
    assert_eq!(o.status.code(), Some(EXIT_USAGE));
}

/// Every subcommand that walks the frames resolves `--first`/`--last` the same way: a
/// reversed range from the flags is a usage error naming both flags; one end taken from
/// `sequence.par` makes it bad input naming that file. Nothing is written either way.
#[test]
fn reversed_frame_range_is_one_clear_error_everywhere() {
    let exp = cavity_copy();
    let before = std::fs::read_dir(exp.path()).unwrap().count();
    let imgs = std::fs::read_dir(exp.path().join("img")).unwrap().count();
    for sub in ["detect", "sequence", "run", "track", "ipr", "stb"] {
        let o = openptv(&[sub, s(exp.path()), "--first", "10004", "--last", "10000"]);
        assert_eq!(o.status.code(), Some(EXIT_USAGE), "{sub}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("empty frame range: --first 10004 is after --last 10000"),
            "{sub}: {}",
            stderr(&o)
        );
        // test_cavity's sequence.par starts at 10001.
        let o = openptv(&[sub, s(exp.path()), "--last", "9000"]);
        assert_eq!(
            o.status.code(),
            Some(EXIT_BAD_INPUT),
            "{sub}: {}",
            stderr(&o)
        );
        assert!(
            stderr(&o).contains("first frame 10001 of ")
                && stderr(&o).contains("parameters/sequence.par is after --last 9000"),
            "{sub}: {}",
            stderr(&o)
        );
    }
    assert_eq!(std::fs::read_dir(exp.path()).unwrap().count(), before);
    assert!(!exp.path().join("res").exists());
    assert_eq!(
        std::fs::read_dir(exp.path().join("img")).unwrap().count(),
        imgs
    );
    // `check` lists it as a problem.
    let o = openptv(&[
        "check",
        s(exp.path()),
        "--first",
        "10004",
        "--last",
        "10000",
    ]);
    assert_eq!(o.status.code(), Some(EXIT_BAD_INPUT), "{}", stderr(&o));
    assert!(stdout(&o).contains("empty frame range"), "{}", stdout(&o));
}

#[test]
fn jobs_flag_sets_the_thread_pool() {
    let o = openptv(&["--jobs", "2", "check", s(&cavity())]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = openptv(&[
        "info",
        s(&cavity()),
        "-j",
        "1",
        "--params",
        "parameters_Run1.yaml",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("cameras: 4"), "{}", stdout(&o));
    assert!(
        stdout(&o).contains("frames: 10001 .. 10004"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn check_passes_on_test_cavity_and_reports_json_progress() {
    let o = openptv(&["check", s(&cavity()), "--progress", "json"]);
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("no problems found"));
    let lines: Vec<String> = stderr(&o).lines().map(str::to_string).collect();
    // 4 cameras x frames 10001..=10004 of sequence.par.
    assert_eq!(
        lines.first().unwrap(),
        r#"{"stage":"check images","done":0,"total":16}"#
    );
    assert_eq!(
        lines.last().unwrap(),
        r#"{"stage":"check images","done":16,"total":16}"#
    );
    let o = openptv(&[
        "check",
        s(&cavity()),
        "--params",
        "parameters_Run1.yaml",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o), "");
}

#[test]
fn run_reports_each_stage_as_json_lines() {
    let out = tempfile::tempdir().unwrap();
    let o = openptv(&[
        "run",
        s(&cavity()),
        "--first",
        "10001",
        "--last",
        "10002",
        "--out",
        s(out.path()),
        "--progress",
        "json",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o), "", "--quiet");
    let lines: Vec<String> = stderr(&o).lines().map(str::to_string).collect();
    let mut stages = Vec::new();
    for l in &lines {
        // {"stage":"...","done":N,"total":M}, nothing else on stderr.
        let rest = l
            .strip_prefix(r#"{"stage":""#)
            .unwrap_or_else(|| panic!("{l}"));
        let (stage, rest) = rest
            .split_once(r#"","done":"#)
            .unwrap_or_else(|| panic!("{l}"));
        let (done, total) = rest
            .strip_suffix('}')
            .and_then(|r| r.split_once(r#","total":"#))
            .unwrap_or_else(|| panic!("{l}"));
        let (done, total): (u64, u64) = (done.parse().unwrap(), total.parse().unwrap());
        assert!(done <= total, "{l}");
        if stages.last() != Some(&stage.to_string()) {
            assert_eq!(done, 0, "a stage begins at 0: {l}");
            stages.push(stage.to_string());
        }
    }
    assert!(stages.contains(&"sequence".to_string()), "{lines:?}");
    assert!(stages.contains(&"track_forward".to_string()), "{lines:?}");
}

#[test]
fn run_summary_of_a_pass_without_steps_has_no_nan() {
    // Two frames: the backward pass makes no step (liboptv divides 0 by 0 for its average).
    let exp = cavity_copy();
    let o = openptv(&[
        "run",
        s(exp.path()),
        "--first",
        "10001",
        "--last",
        "10002",
        "--progress",
        "none",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(!text.to_lowercase().contains("nan"), "{text}");
    let bw = text
        .lines()
        .find(|l| l.starts_with("tracking backward:"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(
        bw.starts_with("tracking backward: 0 steps, no averages (no step to average over),"),
        "{bw}"
    );
    let fw = text
        .lines()
        .find(|l| l.starts_with("tracking forward :"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(fw.contains("avg particles "), "{fw}");
    // `openptv track --backward` over the same two frames says the same.
    let o = openptv(&[
        "track",
        s(exp.path()),
        "--backward",
        "--first",
        "10001",
        "--last",
        "10002",
    ]);
    let text = stdout(&o);
    assert!(o.status.success(), "{text}{}", stderr(&o));
    assert!(!text.to_lowercase().contains("nan"), "{text}");
    assert!(
        text.contains("Average over sequence: no step to average over"),
        "{text}"
    );
}

#[test]
fn missing_file_exits_3_naming_it() {
    let exp = cavity_copy();
    std::fs::remove_file(exp.path().join("parameters/track.par")).unwrap();
    std::fs::remove_file(exp.path().join("cal/cam2.tif.ori")).unwrap();
    std::fs::remove_file(exp.path().join("cal/cam3.tif.addpar")).unwrap();
    std::fs::remove_file(exp.path().join("img/cam3.10002")).unwrap();
    let o = openptv(&["check", s(exp.path())]);
    assert_eq!(o.status.code(), Some(EXIT_BAD_INPUT));
    // Every problem is listed, not only the first.
    let out = stdout(&o);
    assert!(out.contains("parameters/track.par: "), "{out}");
    assert!(stderr(&o).contains("1 problem found"), "{}", stderr(&o));
    std::fs::copy(
        cavity().join("parameters/track.par"),
        exp.path().join("parameters/track.par"),
    )
    .unwrap();
    let o = openptv(&["check", s(exp.path())]);
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(EXIT_BAD_INPUT));
    assert!(out.contains("cal/cam2.tif.ori: "), "{out}");
    // A missing .addpar means no distortion, as in liboptv: listed as a warning, not a
    // problem.
    assert!(
        out.lines().any(|l| l.starts_with("warning: ")
            && l.contains("cal/cam3.tif.addpar: not found; camera 3 is used without distortion")),
        "{out}"
    );
    assert!(out.contains("img/cam3.10002: image not found"), "{out}");
    assert!(
        stderr(&o).contains("2 problems found in ") && stderr(&o).contains(", 1 warning"),
        "{}",
        stderr(&o)
    );
    // Only the warning left: listed, exit 0; the commands that load the experiment go on
    // and warn on stderr naming the file.
    std::fs::copy(
        cavity().join("cal/cam2.tif.ori"),
        exp.path().join("cal/cam2.tif.ori"),
    )
    .unwrap();
    std::fs::copy(
        cavity().join("img/cam3.10002"),
        exp.path().join("img/cam3.10002"),
    )
    .unwrap();
    let o = openptv(&["check", s(exp.path())]);
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains("warning: ") && out.contains("cal/cam3.tif.addpar: not found"),
        "{out}"
    );
    assert!(out.contains("no problems found, 1 warning"), "{out}");
    let o = openptv(&["info", s(exp.path())]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o)
            .lines()
            .any(|l| l.starts_with("warning: ") && l.contains("cal/cam3.tif.addpar: not found")),
        "{}",
        stderr(&o)
    );
    let o = openptv(&["info", s(exp.path()), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stderr(&o), "", "--quiet hides warnings");
    let o = openptv(&["info", s(exp.path()), "--progress", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = stderr(&o);
    let v: serde_json::Value = serde_json::from_str(line.trim()).expect("one JSON line");
    assert!(
        v["warning"]
            .as_str()
            .is_some_and(|w| w.contains("cam3.tif.addpar: not found")),
        "{line}"
    );
    let o = openptv(&["info", s(&exp.path().join("nowhere"))]);
    assert_eq!(o.status.code(), Some(EXIT_BAD_INPUT));
    assert!(
        stderr(&o).contains("nowhere/parameters/ptv.par"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn what_liboptv_reads_runs_and_check_reports_it() {
    // A chfield other than 0, 1, 2 and a principal distance of 0: liboptv reads both and
    // goes on, so do the commands; `check` is the stricter one and lists both as problems.
    let exp = cavity_copy();
    let ptv = exp.path().join("parameters/ptv.par");
    let mut lines: Vec<String> = std::fs::read_to_string(&ptv)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    assert_eq!(lines[16], "0", "ptv.par line 17 is chfield");
    lines[16] = "17".into();
    std::fs::write(&ptv, lines.join("\n") + "\n").unwrap();
    let ori = exp.path().join("cal/cam2.tif.ori");
    let text = std::fs::read_to_string(&ori).unwrap();
    let cc_line = text.lines().nth(8).unwrap().to_string();
    assert!(cc_line.trim().parse::<f64>().unwrap() > 0.0, "{cc_line}");
    std::fs::write(&ori, text.replacen(&cc_line, "      0.0000", 1)).unwrap();
    let o = openptv(&["info", s(exp.path())]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = openptv(&["check", s(exp.path())]);
    assert_eq!(o.status.code(), Some(EXIT_BAD_INPUT), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(
        out.contains(
            "ptv.par's chfield is 17, not 0 (frame), 1 (odd field) or 2 (even field); \
             liboptv (and openptv) use it as 0 (full frame)"
        ),
        "{out}"
    );
    assert!(
        out.contains("cal/cam2.tif.ori: cc (principal distance) is 0"),
        "{out}"
    );
    assert!(stderr(&o).contains("2 problems found"), "{}", stderr(&o));
}

#[test]
fn bad_line_exits_3_with_file_and_line() {
    let exp = cavity_copy();
    let crit = exp.path().join("parameters/criteria.par");
    std::fs::write(&crit, "-40\n-20\n25\n40\n-20\nx25\n").unwrap();
    let seq = exp.path().join("parameters/sequence.par");
    std::fs::write(
        &seq,
        "img/cam1.%d\nimg/cam2.%d\nimg/cam3.%d\n10001\n10004\n",
    )
    .unwrap();
    let o = openptv(&["check", s(exp.path())]);
    assert_eq!(o.status.code(), Some(EXIT_BAD_INPUT));
    let out = stdout(&o);
    assert!(
        out.contains("criteria.par:6: expected Zmax_lay[1] (mm) (a finite number), found \"x25\""),
        "{out}"
    );
    assert!(
        out.contains("sequence.par: holds 3 image names, ptv.par has 4 cameras"),
        "{out}"
    );
    let o = openptv(&["info", s(exp.path())]);
    assert_eq!(o.status.code(), Some(EXIT_BAD_INPUT));
    assert!(stderr(&o).starts_with("error: "), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("sequence.par:6: expected last frame"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bad_yaml_key_exits_3_naming_key_and_file() {
    let exp = cavity_copy();
    let y = exp.path().join("parameters_Run1.yaml");
    let text = std::fs::read_to_string(&y).unwrap();
    std::fs::write(
        &y,
        text.replace("  eps0: 0.2\n", "  eps0: 0.2\n  epsilon: 1\n"),
    )
    .unwrap();
    let line = std::fs::read_to_string(&y)
        .unwrap()
        .lines()
        .position(|l| l.contains("epsilon"))
        .unwrap()
        + 1;
    let before = std::fs::read(&y).unwrap();
    for args in [
        vec!["check", s(exp.path()), "--params", s(&y)],
        vec!["convert", s(exp.path()), "--to", "par", "--params", s(&y)],
    ] {
        let o = openptv(&args);
        assert_eq!(o.status.code(), Some(EXIT_BAD_INPUT), "{args:?}");
        let all = stdout(&o) + &stderr(&o);
        assert!(
            all.contains(&format!("parameters_Run1.yaml:{line}: ")),
            "{all}"
        );
        assert!(all.contains("unknown field `epsilon`"), "{all}");
    }
    assert_eq!(std::fs::read(&y).unwrap(), before, "input never modified");
    assert!(!exp.path().join("parametersRun1").exists());
}

#[test]
fn wrong_image_size_exits_3() {
    let exp = cavity_copy();
    let img = image::GrayImage::new(64, 48);
    // Extension-less name as test_cavity's images: the format comes from the content.
    let path = exp.path().join("img/cam4.10003");
    img.save_with_format(&path, image::ImageFormat::Png)
        .unwrap();
    std::fs::write(exp.path().join("img/cam1.10004"), b"not an image").unwrap();
    let o = openptv(&["check", s(exp.path())]);
    assert_eq!(o.status.code(), Some(EXIT_BAD_INPUT));
    let out = stdout(&o);
    assert!(
        out.contains("img/cam4.10003: image is 64 x 48 pixels, the parameters say 1280 x 1024"),
        "{out}"
    );
    assert!(
        out.contains("img/cam1.10004: not a readable image"),
        "{out}"
    );
    // Frames outside --first/--last are not checked.
    let o = openptv(&[
        "check",
        s(exp.path()),
        "--first",
        "10001",
        "--last",
        "10002",
    ]);
    assert!(o.status.success(), "{}", stdout(&o));
}

#[test]
fn unwritable_output_exits_1_and_leaves_nothing() {
    let exp = cavity_copy();
    let blocker = exp.path().join("blocker");
    std::fs::write(&blocker, "a file, not a folder").unwrap();
    let out = blocker.join("run.yaml");
    let o = openptv(&["convert", s(exp.path()), "--to", "yaml", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(EXIT_RUNTIME), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("cannot write {}", out.display())),
        "{}",
        stderr(&o)
    );
    let out = blocker.join("params");
    let o = openptv(&[
        "convert",
        s(exp.path()),
        "--to",
        "par",
        "--params",
        "parameters_Run1.yaml",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(EXIT_RUNTIME), "{}", stderr(&o));
    let names: Vec<_> = std::fs::read_dir(exp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(
        names.iter().all(|n| !n.to_string_lossy().contains(".tmp")),
        "{names:?}"
    );
    // An existing output needs --force; the input itself is refused even with it.
    let o = openptv(&["convert", s(exp.path()), "--to", "yaml"]);
    assert_eq!(o.status.code(), Some(EXIT_USAGE), "{}", stderr(&o));
    assert!(stderr(&o).contains("use --force"), "{}", stderr(&o));
    let y = exp.path().join("parameters_Run1.yaml");
    let o = openptv(&[
        "convert",
        s(exp.path()),
        "--to",
        "yaml",
        "--params",
        s(&y),
        "--out",
        s(&y),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(EXIT_USAGE), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(&y).unwrap(),
        std::fs::read(cavity().join("parameters_Run1.yaml")).unwrap()
    );
}

#[test]
fn force_into_existing_folder_refuses_stale_parameter_files() {
    let exp = cavity_copy();
    let out = exp.path().join("parametersRun1");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    std::fs::write(out.join("masking.json"), "{}").unwrap();
    // test_cavity's parameters/ has no masking.json.
    let args = [
        "convert",
        s(exp.path()),
        "--to",
        "par",
        "--params",
        "parameters",
        "--out",
        s(&out),
    ];
    let o = openptv(&args);
    assert_eq!(o.status.code(), Some(EXIT_USAGE), "{}", stderr(&o));
    let o = openptv(&[&args[..], &["--force"]].concat());
    assert_eq!(o.status.code(), Some(EXIT_USAGE), "{}", stderr(&o));
    assert!(stderr(&o).contains("masking.json"), "{}", stderr(&o));
    assert!(!out.join("ptv.par").exists(), "nothing written");
    std::fs::remove_file(out.join("masking.json")).unwrap();
    let o = openptv(&[&args[..], &["--force"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(
        ParameterSet::load_dir(&out).unwrap(),
        ParameterSet::load_dir(&cavity().join("parameters")).unwrap()
    );
}

/// Every `.par` folder of the repository's data (test_cavity, liboptv's fodder).
fn par_folders() -> Vec<PathBuf> {
    let mut v = vec![cavity().join("parameters")];
    for sub in [
        "c_tests/parameters",
        "c_tests/burgers/parameters",
        "c_tests/test_cavity/parameters",
        "c_tests/track/parameters",
        "py_tests/burgers/parameters",
        "py_tests/single_cam/parameters",
    ] {
        v.push(repo().join("data/liboptv_fodder").join(sub));
    }
    v
}

#[test]
fn par_yaml_par_round_trip_on_every_parameter_folder() {
    for dir in par_folders() {
        let exp = dir.parent().unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let y = tmp.path().join("parameters_Run1.yaml");
        let back = tmp.path().join("parametersRun1");
        let o = openptv(&[
            "convert",
            s(exp),
            "--to",
            "yaml",
            "--params",
            s(&dir),
            "--out",
            s(&y),
        ]);
        assert!(o.status.success(), "{}: {}", dir.display(), stderr(&o));
        let o = openptv(&[
            "convert",
            s(exp),
            "--to",
            "par",
            "--params",
            s(&y),
            "--out",
            s(&back),
        ]);
        assert!(o.status.success(), "{}: {}", dir.display(), stderr(&o));
        let original = ParameterSet::load_dir(&dir).unwrap();
        assert_eq!(
            ParameterSet::load_dir(&back).unwrap(),
            original,
            "{}",
            dir.display()
        );
        assert_eq!(yaml::read_yaml(&y).unwrap(), original, "{}", dir.display());
        // Every legacy file of the set is written back (no side file needed).
        for e in std::fs::read_dir(&dir).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            let known = [
                "pft_version",
                "targ_rec_all_different_fields.par",
                "control_newpart.par",
                "sequence_newpart.par",
            ];
            if !known.contains(&name.as_str()) {
                assert!(
                    back.join(&name).exists(),
                    "{}: {name} not written",
                    dir.display()
                );
            }
        }
        assert!(!back.join("pyptv_extra.yaml").exists());
    }
}

#[test]
fn yaml_par_yaml_round_trip_on_test_cavity_yamls() {
    for name in ["parameters_Run1.yaml", "parameters_Run1_1.yaml"] {
        let src = cavity().join(name);
        let tmp = tempfile::tempdir().unwrap();
        let par = tmp.path().join("parametersRun1");
        let y1 = tmp.path().join("a.yaml");
        let y2 = tmp.path().join("b.yaml");
        let o = openptv(&[
            "convert",
            s(&cavity()),
            "--to",
            "par",
            "--params",
            s(&src),
            "--out",
            s(&par),
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let o = openptv(&[
            "convert",
            s(&cavity()),
            "--to",
            "yaml",
            "--params",
            s(&par),
            "--out",
            s(&y1),
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let o = openptv(&[
            "convert",
            s(&cavity()),
            "--to",
            "yaml",
            "--params",
            s(&src),
            "--out",
            s(&y2),
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let original = yaml::read_yaml(&src).unwrap();
        assert_eq!(yaml::read_yaml(&y1).unwrap(), original, "{name}");
        // The YAML written from the .par folder is the YAML written from the YAML itself.
        assert_eq!(
            std::fs::read_to_string(&y1).unwrap(),
            std::fs::read_to_string(&y2).unwrap(),
            "{name}"
        );
    }
}
