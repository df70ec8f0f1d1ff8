use std::time::Instant;
fn u32le(b: &[u8], o: usize) -> usize { u32::from_le_bytes([b[o], b[o+1], b[o+2], b[o+3]]) as usize }
fn main() {
    let p = std::path::Path::new("data/test_cavity/img/cam1.10000");
    let b = std::fs::read(p).unwrap();
    // strip offsets/counts from the known IFD layout (tags 273/279 as LONG arrays)
    let ifd = u32le(&b, 4);
    let n = u16::from_le_bytes([b[ifd], b[ifd+1]]) as usize;
    let (mut so, mut sc, mut ns) = (0, 0, 0);
    for i in 0..n {
        let e = ifd + 2 + 12 * i;
        let tag = u16::from_le_bytes([b[e], b[e+1]]);
        if tag == 273 { so = u32le(&b, e + 8); ns = u32le(&b, e + 4); }
        if tag == 279 { sc = u32le(&b, e + 8); }
    }
    let mut m = [f64::MAX; 3];
    let mut out = vec![0u8; 1280 * 1024];
    for _ in 0..30 {
        let t0 = Instant::now();
        let _d = openptv::formats::image::decode_image(p, &b).unwrap();
        let t1 = Instant::now();
        let mut dec = weezl::decode::Configuration::with_tiff_size_switch(weezl::BitOrder::Msb, 8).build();
        let mut pos = 0;
        for s in 0..ns {
            let off = u32le(&b, so + 4 * s);
            let cnt = u32le(&b, sc + 4 * s);
            dec.reset();
            let end = (pos + 6 * 1280).min(out.len());
            let mut inp = &b[off..off + cnt];
            loop {
                let r = dec.decode_bytes(inp, &mut out[pos..end]);
                inp = &inp[r.consumed_in..];
                pos += r.consumed_out;
                match r.status { Ok(weezl::LzwStatus::Ok) if pos < end && !inp.is_empty() => continue, _ => break }
            }
        }
        let t2 = Instant::now();
        let v = [(t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), 0.0];
        for k in 0..3 { m[k] = m[k].min(v[k]); }
        assert_eq!(pos, out.len());
    }
    println!("min ms: image-crate decode {:.2} weezl-direct {:.2}", m[0] * 1e3, m[1] * 1e3);
}
