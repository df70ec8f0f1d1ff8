use std::time::Instant;
fn main() {
    let p = std::path::Path::new("data/test_cavity/img/cam1.10000");
    let b = std::fs::read(p).unwrap();
    let img = openptv::formats::image::decode_image(p, &b).unwrap().into_u8_pyptv();
    let hp = openptv::image_processing::highpass_pyptv(&img, openptv::params::Chfield::Frame).unwrap();
    let tp = openptv::formats::par::read_target_par(std::path::Path::new("data/test_cavity/parameters/targ_rec.par")).unwrap();
    let mut m = [f64::MAX; 5];
    for _ in 0..40 {
        let t0 = Instant::now();
        let d = openptv::formats::image::decode_image(p, &b).unwrap();
        let t1 = Instant::now();
        let c = openptv::formats::image::decode_image_with_crate(p, &b).unwrap();
        let t2 = Instant::now();
        let h = openptv::image_processing::highpass_pyptv(&img, openptv::params::Chfield::Frame).unwrap();
        let t3 = Instant::now();
        let t = openptv::detection::targ_rec(&hp, &tp, 0, &Default::default()).unwrap();
        let t4 = Instant::now();
        let v = [(t1-t0).as_secs_f64(), (t2-t1).as_secs_f64(), (t3-t2).as_secs_f64(), (t4-t3).as_secs_f64(), 0.0];
        for k in 0..5 { m[k] = m[k].min(v[k]); }
        std::hint::black_box((d, c, h, t));
    }
    println!("min ms: fast decode {:.2} crate decode {:.2} highpass {:.2} targ_rec {:.2}", m[0]*1e3, m[1]*1e3, m[2]*1e3, m[3]*1e3);
}
