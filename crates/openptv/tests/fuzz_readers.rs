//! Fuzzed readers: every reader of an experiment file, on mutations of the real files in
//! `tests/fuzz_corpus/<reader>/` (made by `tools/gen_fuzz_corpus.py` from data/test_cavity
//! and liboptv's test data, plus the inputs that once broke a reader). No panic, no input
//! over 1 s, heap use within a bound proportional to the input (see `fuzz/mod.rs`).
//!
//! Short form here (a few thousand inputs per reader, seconds in all); the long form:
//! `tools/fuzz_long.sh` (`OPENPTV_FUZZ_INPUTS=1000000`).

mod fuzz;

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use fuzz::{fuzz, inputs, text_bound, Kind};
use openptv::formats::{calblock, image, ori, par, pyptv_par, results, targets, tiff_fast, yaml};

#[global_allocator]
static ALLOC: fuzz::Counting = fuzz::Counting;

/// Inputs per text reader in the short form.
const TEXT_INPUTS: u64 = 4000;
/// Inputs per image reader in the short form (each decodes up to 33 kB of pixels).
const IMAGE_INPUTS: u64 = 1500;

fn dir(reader: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_corpus")
        .join(reader)
}

fn text(b: &[u8]) -> Cow<'_, str> {
    String::from_utf8_lossy(b)
}

/// Heap bound of an image decoder: what the decoders may expand their input to (LZW at most
/// ~2730 x, deflate ~1032 x), four times over for the conversions, + 1 MiB.
fn image_bound(len: usize) -> usize {
    4 * image::MAX_EXPANSION * len + (1 << 20)
}

const P: &str = "fuzz-input";

macro_rules! text_reader {
    ($name:ident, $($f:expr),+) => {
        #[test]
        fn $name() {
            let r = fuzz(stringify!($name), &dir(stringify!($name)), Kind::Text,
                inputs(TEXT_INPUTS), text_bound, |b| {
                let s = text(b);
                let p = Path::new(P);
                let mut ok = false;
                $( ok |= ($f)(p, &*s); )+
                ok
            });
            assert!(r.accepted > 0, "no input parsed: the seeds are not {}", stringify!($name));
        }
    };
}

text_reader!(ptv_par, |p, s| par::parse_control_par(p, s).is_ok());
text_reader!(
    sequence_par,
    |p, s| par::parse_sequence_par(p, s, 4).is_ok(),
    |p, s| par::parse_sequence_par(p, s, 1).is_ok()
);
text_reader!(criteria_par, |p, s| par::parse_volume_par(p, s).is_ok());
text_reader!(track_par, |p, s| par::parse_track_par(p, s).is_ok());
text_reader!(targ_rec_par, |p, s| par::parse_target_par(p, s).is_ok());
text_reader!(orient_par, |p, s| par::parse_orient_par(p, s).is_ok());
text_reader!(
    cal_ori_par,
    |p, s| pyptv_par::parse_cal_ori_par(p, s).is_ok(),
    |p, s| calblock::parse_cal_ori_par(p, s, 4).is_ok()
);
text_reader!(
    man_ori_par,
    |p, s| pyptv_par::parse_man_ori_par(p, s).is_ok(),
    |p, s| calblock::parse_man_ori_par(p, s, 4).is_ok()
);
text_reader!(
    man_ori_dat,
    |p, s| pyptv_par::parse_man_ori_dat(p, s).is_ok(),
    |p, s| calblock::parse_man_ori_dat(p, s, 4).is_ok()
);
text_reader!(
    dumbbell_par,
    |p, s| pyptv_par::parse_dumbbell_par(p, s).is_ok(),
    |p, s| calblock::parse_dumbbell_par(p, s).is_ok()
);
text_reader!(sortgrid_par, |p, s| pyptv_par::parse_sortgrid_par(p, s)
    .is_ok());
text_reader!(shaking_par, |p, s| pyptv_par::parse_shaking_par(p, s)
    .is_ok());
text_reader!(examine_par, |p, s| pyptv_par::parse_examine_par(p, s)
    .is_ok());
text_reader!(multi_planes_par, |p, s| pyptv_par::parse_multi_planes_par(
    p, s
)
.is_ok());
text_reader!(unsharp_mask_par, |p, s| pyptv_par::parse_unsharp_mask_par(
    p, s
)
.is_ok());
text_reader!(pft_version_par, |p, s| pyptv_par::parse_pft_version_par(
    p, s
)
.is_ok());
text_reader!(yaml, |p, s| yaml::parse_yaml(p, s).is_ok());
text_reader!(ori, |p, s| ori::parse_ori(p, s).is_ok());
text_reader!(addpar, |p, s| ori::parse_addpar(p, s).is_ok());
text_reader!(calblock, |p, s| calblock::parse_calblock(p, s).is_ok());
text_reader!(targets, |p, s| targets::parse_targets(p, s).is_ok());
text_reader!(rt_is, |p, s| results::parse_rt_is(p, s).is_ok());
text_reader!(ptv_is, |p, s| results::parse_links(p, s, false).is_ok());
text_reader!(added, |p, s| results::parse_links(p, s, true).is_ok());

fn image_reader(reader: &str, corpus: &str, kind: Kind, target: impl Fn(&[u8]) -> bool) {
    let r = fuzz(
        reader,
        &dir(corpus),
        kind,
        inputs(IMAGE_INPUTS),
        image_bound,
        target,
    );
    assert!(
        r.accepted > 0,
        "no input decoded: the seeds are not {corpus}"
    );
}

/// The TIFF fast path alone (camera TIFFs: grey, strips, LZW or none), into a fresh and
/// into a recycled buffer.
#[test]
fn tiff_fast() {
    image_reader("tiff_fast", "tiff", Kind::Tiff, |b| {
        let fresh = tiff_fast::decode(b);
        let recycled = tiff_fast::decode_with(b, vec![7u8; 300]);
        assert_eq!(fresh.is_some(), recycled.is_some());
        fresh.is_some()
    });
}

/// A TIFF as the pipeline reads it: the fast path, else the `image` crate.
#[test]
fn tiff() {
    image_reader("tiff", "tiff", Kind::Tiff, |b| {
        image::decode_image(Path::new(P), b).is_ok()
    });
}

/// A TIFF through the `image` crate only (what the fast path declines).
#[test]
fn tiff_crate() {
    image_reader("tiff_crate", "tiff", Kind::Tiff, |b| {
        image::decode_image_with_crate(Path::new(P), b).is_ok()
    });
}

#[test]
fn png() {
    image_reader("png", "png", Kind::Png, |b| {
        image::decode_image(Path::new(P), b).is_ok()
    });
}

/// Headerless 8-bit raw: the size comes from ptv.par (here the seeds' 64 x 12, and sizes
/// from the input's first bytes).
#[test]
fn raw() {
    image_reader("raw", "raw", Kind::Bytes, |b| {
        let p = Path::new(P);
        let w = b.first().map_or(0, |&x| usize::from(x));
        let h = b.get(1).map_or(0, |&x| usize::from(x));
        let _ = image::decode_raw_u8(p, b, w, h);
        let _ = image::decode_raw_u8(p, b, usize::MAX, 2);
        image::decode_raw_u8(p, b, 64, 12).is_ok()
    });
}
