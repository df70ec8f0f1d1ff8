//! Fuzzed GUI queries: `Gui::handle` on mutations of the URLs the page sends
//! (`tests/fuzz_corpus/query/`), on a copy of test_cavity's parameters and calibration with
//! liboptv's results of test_cavity in `res/` (the reference output in data/test_cavity).
//! The images are left out, so an image route answers 404 after parsing its query (a
//! decoded frame would cost milliseconds per input; the image readers have their own
//! fuzz tests in crates/openptv/tests/fuzz_readers.rs). Same checks as there: no panic,
//! no input over 1 s, heap use within 64 bytes per URL byte + 16 MiB; and every answer is
//! 200 or a 4xx with a message (never a 5xx).
//!
//! Only GET: `POST /api/run` and `POST /api/params` write files (their input checks are
//! tested in security.rs and params.rs). Long form: tools/fuzz_long.sh.

#[path = "../../openptv/tests/fuzz/mod.rs"]
mod fuzz;

use std::path::{Path, PathBuf};

use fuzz::{fuzz, inputs, Kind};
use openptv::formats::experiment::Experiment;
use openptv_gui::{Access, Gui, Request, Token};

#[global_allocator]
static ALLOC: fuzz::Counting = fuzz::Counting;

const TOKEN: &str = "0123456789abcdef0123456789abcdef";
const ADDR: &str = "127.0.0.1:8765";

fn cavity() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
        }
    }
}

/// 64 bytes per URL byte + 16 MiB: the answers themselves (trajectories of liboptv's five
/// test_cavity frames as JSON: ~1 MiB) are the constant; what grows with the query (a
/// frame range, `n` points of an epipolar curve) must stay within a bound too.
fn bound(len: usize) -> usize {
    64 * len + (16 << 20)
}

#[test]
fn gui_query() {
    let tmp = tempfile::tempdir().unwrap();
    let exp_dir = tmp.path().join("exp");
    for sub in ["parameters", "cal"] {
        copy_dir(&cavity().join(sub), &exp_dir.join(sub));
    }
    std::fs::create_dir_all(exp_dir.join("img")).unwrap();
    let out = tmp.path().join("out");
    copy_dir(
        &cavity().join("reference_liboptv/forward"),
        &out.join("res"),
    );
    let addr = ADDR.parse().unwrap();
    let gui = Gui::with_out_root(
        Experiment::load(&exp_dir).unwrap(),
        out,
        Access::new(Token::new(TOKEN).unwrap(), addr),
    );
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_corpus/query");
    let r = fuzz("gui_query", &dir, Kind::Query, inputs(3000), bound, |b| {
        let url = String::from_utf8_lossy(b);
        let sep = if url.contains('?') { '&' } else { '?' };
        let req = Request::get(&format!("{url}{sep}token={TOKEN}")).header("Host", ADDR);
        let resp = gui.handle(&req);
        assert!(
            resp.status == 200 || (400..500).contains(&resp.status),
            "{url}: status {}: {}",
            resp.status,
            String::from_utf8_lossy(&resp.body)
        );
        resp.status == 200
    });
    assert!(r.accepted > 0, "no query answered 200");
}
