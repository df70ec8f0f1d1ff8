//! Image reading on files written by other software: Pillow/libtiff fixtures
//! (`tools/gen_tiff_fixtures.py`, with the exact pixels as headerless `grey8.raw` /
//! `grey16_le.bin`), test_cavity's LZW frames, and the error cases.

use std::path::{Path, PathBuf};

use openptv::formats::image::{
    decode_image, decode_image_with_crate, read_image, read_image_sized, read_raw_u8, Image,
};

fn fx(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/images")
        .join(name)
}

const W: usize = 257;
const H: usize = 131;

fn grey8() -> Vec<u8> {
    std::fs::read(fx("grey8.raw")).unwrap()
}

fn grey16() -> Vec<u16> {
    std::fs::read(fx("grey16_le.bin"))
        .unwrap()
        .chunks_exact(2)
        .map(|p| u16::from_le_bytes([p[0], p[1]]))
        .collect()
}

#[test]
fn lossless_8bit_files_give_the_exact_pixels() {
    for name in [
        "grey8_raw.tif",
        "grey8_lzw.tif",
        "grey8_deflate.tif",
        "grey8_packbits.tif",
        "grey8.png",
        "grey8.bmp",
    ] {
        let Image::U8(g) = read_image(&fx(name)).unwrap() else {
            panic!("{name}: not 8-bit")
        };
        assert_eq!((g.width(), g.height()), (W, H), "{name}");
        assert_eq!(g.data(), grey8().as_slice(), "{name}");
    }
    let raw = read_raw_u8(&fx("grey8.raw"), W, H).unwrap();
    assert_eq!(raw.data(), grey8().as_slice());
    let sized = read_image_sized(&fx("grey8.raw"), W, H);
    // `.raw` needs the extension check only; the fixture is named grey8.raw.
    assert!(sized.is_ok());
}

/// JPEG is lossy: within a few grey levels of the original.
#[test]
fn jpeg_is_close() {
    const JPEG_TOL_GREY: i32 = 12;
    let g = read_image(&fx("grey8.jpg")).unwrap().into_u8_pyptv();
    let worst = g
        .data()
        .iter()
        .zip(grey8())
        .map(|(&a, b)| (a as i32 - b as i32).abs())
        .max()
        .unwrap();
    assert!(worst <= JPEG_TOL_GREY, "{worst}");
}

#[test]
fn sixteen_bit_files_keep_precision() {
    for name in ["grey16_raw.tif", "grey16_lzw.tif", "grey16.png"] {
        let Image::U16(g) = read_image(&fx(name)).unwrap() else {
            panic!("{name}: not 16-bit")
        };
        assert_eq!(g.data(), grey16().as_slice(), "{name}");
    }
    // These layouts take the fast path (not the image crate fallback).
    for name in [
        "grey8_raw.tif",
        "grey8_lzw.tif",
        "grey16_raw.tif",
        "grey16_lzw.tif",
    ] {
        let bytes = std::fs::read(fx(name)).unwrap();
        assert!(
            openptv::formats::tiff_fast::decode(&bytes).is_some(),
            "{name}"
        );
    }
}

/// RGB → grey as PyPTV (skimage rgb2gray + img_as_ubyte), same through TIFF and PNG.
#[test]
fn rgb_files_become_grey() {
    let a = read_image(&fx("rgb8_lzw.tif")).unwrap().into_u8_pyptv();
    let b = read_image(&fx("rgb8.png")).unwrap().into_u8_pyptv();
    assert_eq!(a, b);
    assert_eq!((a.width(), a.height()), (W, H));
}

/// The TIFF fast path and the `image` crate agree on every test_cavity frame.
#[test]
fn fast_tiff_path_equals_image_crate_on_test_cavity() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/test_cavity/img");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let bytes = std::fs::read(&p).unwrap();
        let fast = decode_image(&p, &bytes).unwrap();
        let slow = decode_image_with_crate(&p, &bytes).unwrap();
        assert_eq!(fast, slow, "{}", p.display());
        assert!(openptv::formats::tiff_fast::decode(&bytes).is_some());
        n += 1;
    }
    assert_eq!(n, 20);
}

#[test]
fn damaged_and_unsupported_files_give_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let lzw = std::fs::read(fx("grey8_lzw.tif")).unwrap();
    // Truncated: the strips beyond the cut are missing.
    let cut = tmp.path().join("cut.tif");
    std::fs::write(&cut, &lzw[..lzw.len() / 3]).unwrap();
    let e = read_image(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.tif"), "{e}");
    // Corrupt: garbage over the compressed data.
    let mut bad = lzw.clone();
    for b in bad[200..3000].iter_mut() {
        *b = 0xff;
    }
    let badp = tmp.path().join("bad.tif");
    std::fs::write(&badp, &bad).unwrap();
    let e = read_image(&badp).unwrap_err().to_string();
    assert!(e.contains("bad.tif"), "{e}");
    // Unsupported: a text file, a GIF header.
    let txt = tmp.path().join("notes.txt");
    std::fs::write(&txt, "not an image").unwrap();
    let e = read_image(&txt).unwrap_err().to_string();
    assert!(
        e.contains("notes.txt") && e.contains("not an image file"),
        "{e}"
    );
    let gif = tmp.path().join("a.gif");
    std::fs::write(&gif, b"GIF89a\x01\x00\x01\x00\x00\x00\x00;").unwrap();
    let e = read_image(&gif).unwrap_err().to_string();
    assert!(e.contains("a.gif"), "{e}");
    // Missing file: the path is named.
    let e = read_image(&tmp.path().join("none.tif"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.tif"), "{e}");
    // Size mismatch against the experiment.
    let e = read_image_sized(&fx("grey8_lzw.tif"), 1280, 1024)
        .unwrap_err()
        .to_string();
    assert!(e.contains("257 x 131") && e.contains("1280 x 1024"), "{e}");
    // Raw with the wrong size.
    let e = read_raw_u8(&fx("grey8.raw"), 256, 131)
        .unwrap_err()
        .to_string();
    assert!(e.contains("33536 bytes"), "{e}");
}
