//! Residual-vector plot of a calibrated camera as a self-contained SVG document.

use super::plate::PixelResidual;
use std::fmt::Write;

/// An SVG (pixel frame: origin top-left, y down) of the image outline, each used point's
/// detection (circle) and its residual vector magnified `scale` times (projection minus
/// detection), a legend with the RMS (pixels) and the magnification. `rejected` points
/// (pixels) are drawn as red crosses.
pub fn residual_svg(
    imx: usize,
    imy: usize,
    title: &str,
    res: &[PixelResidual],
    rejected: &[(f64, f64)],
    scale: f64,
) -> String {
    let (w, h) = (imx as f64, imy as f64);
    let rms = super::plate::rms(res);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="-20 -60 {} {}" width="{}" height="{}">"#,
        w + 40.0,
        h + 80.0,
        (w + 40.0) / 2.0,
        (h + 80.0) / 2.0
    );
    let _ = writeln!(
        s,
        r#"<rect x="0" y="0" width="{w}" height="{h}" fill="white" stroke="black" stroke-width="2"/>"#
    );
    let _ = writeln!(
        s,
        r#"<text x="0" y="-30" font-family="sans-serif" font-size="28">{} - {} points, RMS {:.3} px, vectors x{}</text>"#,
        escape(title),
        res.len(),
        rms,
        scale
    );
    for r in res {
        let _ = writeln!(
            s,
            r#"<circle cx="{:.2}" cy="{:.2}" r="4" fill="none" stroke="blue" stroke-width="1.5"/><line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="orange" stroke-width="2.5"/>"#,
            r.x,
            r.y,
            r.x,
            r.y,
            r.x + scale * r.dx,
            r.y + scale * r.dy
        );
    }
    for &(x, y) in rejected {
        let _ = writeln!(
            s,
            r#"<path d="M{:.2} {:.2}l12 12m0 -12l-12 12" stroke="red" stroke-width="2"/>"#,
            x - 6.0,
            y - 6.0
        );
    }
    s.push_str("</svg>\n");
    s
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_has_one_vector_per_point_and_rms() {
        let res = [
            PixelResidual {
                point: 0,
                x: 10.0,
                y: 20.0,
                dx: 0.3,
                dy: -0.4,
            },
            PixelResidual {
                point: 3,
                x: 100.0,
                y: 50.0,
                dx: 0.0,
                dy: 0.5,
            },
        ];
        let s = residual_svg(1280, 1024, "cam1 <a>", &res, &[(5.0, 5.0)], 100.0);
        assert_eq!(s.matches("<line").count(), 2);
        assert!(s.contains("RMS 0.500 px"));
        assert!(s.contains("cam1 &lt;a&gt;"));
        assert!(s.contains(r#"x2="40.00" y2="-20.00""#));
        assert!(s.trim_end().ends_with("</svg>"));
    }
}
