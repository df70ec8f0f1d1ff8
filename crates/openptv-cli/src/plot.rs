//! `openptv plot EXP_DIR [...]`: figures of a tracked experiment as PNG and SVG:
//! `trajectories` (3D, each segment coloured by its speed, with a colour bar), `pdfs`
//! (probability densities of the velocity and acceleration components) and `counts`
//! (particles per frame: all `ptv_is` rows, and those in trajectories of at least
//! `--min-len` frames). Velocities by central differences ([`openptv::trajectories`]), or
//! from the moving polynomial fit with `--filter` ([`openptv::pipeline::postprocess`]).
//! Drawing with `plotters`; text in the bundled DejaVu Sans (no system fonts needed).

use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use openptv::formats::write_atomic;
use openptv::pipeline::export::load_trajectories;
use openptv::pipeline::postprocess::{postprocess, PostprocessOptions};
use openptv::postprocess::stats::{pdf, quantile};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::exit::Usage;

/// DejaVu Sans (Bitstream Vera license, `assets/DejaVuSans.LICENSE`).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Arguments of `openptv plot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment folder (holds `res/`, and `parameters/` for the default frame range).
    pub exp_dir: PathBuf,
    #[command(flatten)]
    pub frames: crate::ctx::FrameRange,
    /// Folder with `ptv_is.FRAME` [default: EXP_DIR/res].
    #[arg(long, value_name = "DIR")]
    pub results: Option<PathBuf>,
    /// Output folder for trajectories, pdfs, counts (.png and .svg) [default: RESULTS/plots].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Trajectories of at least this many frames are drawn and counted as linked.
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub min_len: usize,
    /// Frames per second: velocities in mm/s, accelerations in mm/s² [default: per frame].
    #[arg(long, value_name = "HZ")]
    pub frame_rate: Option<f64>,
    /// Velocities and accelerations from the moving cubic fit (`openptv postprocess`'s
    /// defaults) instead of central differences.
    #[arg(long)]
    pub filter: bool,
    /// With --filter: half window of the fit, frames [default: from the measured noise].
    #[arg(long, value_name = "N", requires = "filter")]
    pub half_window: Option<usize>,
    /// With --filter: position noise, mm [default: measured].
    #[arg(long, value_name = "MM", requires = "filter")]
    pub noise: Option<f64>,
    /// Image width and height, pixels.
    #[arg(long, value_name = "W,H", default_value = "1000,750", value_parser = parse_size)]
    pub size: (u32, u32),
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("expected W,H in pixels (each 200..=8000), not {s:?}");
    let (w, h) = s.split_once(',').ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if !(200..=8000).contains(&w) || !(200..=8000).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// One trajectory point for drawing: frame, position (mm), velocity, acceleration.
type Pt = (i32, [f64; 3], [f64; 3], [f64; 3]);

/// What the figures show.
#[derive(Debug)]
pub struct PlotData {
    /// Trajectories, points in frame order.
    pub tracks: Vec<Vec<Pt>>,
    /// Per frame: (frame, all rows, rows in trajectories of at least min_len frames).
    pub counts: Vec<(i32, usize, usize)>,
    /// Velocity unit.
    pub vel_unit: String,
    /// Acceleration unit.
    pub acc_unit: String,
    /// How velocities were obtained, for the captions.
    pub method: String,
    /// Frame range.
    pub frames: (i32, i32),
}

/// Loads and derives what the figures show.
pub fn plot_data(args: &Args) -> anyhow::Result<PlotData> {
    if args.min_len == 0 {
        return Err(Usage("--min-len must be at least 1".into()).into());
    }
    if let Some(r) = args.frame_rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(Usage(format!("--frame-rate must be a positive number, not {r}")).into());
        }
    }
    let (first, last) = crate::export::frame_range(&args.exp_dir, &args.frames)?;
    let res = args
        .results
        .clone()
        .unwrap_or_else(|| args.exp_dir.join("res"));
    let all = load_trajectories(&res, first, last, 1)?;
    let mut counts: Vec<(i32, usize, usize)> = (first..=last).map(|f| (f, 0, 0)).collect();
    for t in &all {
        for p in &t.points {
            let c = &mut counts[(p.frame - first) as usize];
            c.1 += 1;
            if t.len() >= args.min_len {
                c.2 += 1;
            }
        }
    }
    let kept: Vec<_> = all
        .into_iter()
        .filter(|t| t.len() >= args.min_len)
        .collect();
    let (tracks, method) = if args.filter {
        let opts = PostprocessOptions {
            half_window: args.half_window,
            noise: args.noise,
            frame_rate: args.frame_rate,
            ..Default::default()
        };
        let pp = postprocess(&kept, &opts).context("filtering the trajectories for the plots")?;
        let tracks = pp
            .filtered
            .iter()
            .map(|t| {
                t.points
                    .iter()
                    .map(|p| (p.frame, p.pos, p.vel, p.acc))
                    .collect()
            })
            .collect();
        let method = format!(
            "order-3 fit over {} frames, noise {:.3} mm",
            2 * pp.half_window + 1,
            pp.noise
        );
        (tracks, method)
    } else {
        let tracks = kept
            .iter()
            .map(|t| {
                let d = t.derivatives_at(args.frame_rate);
                t.points
                    .iter()
                    .enumerate()
                    .map(|(k, p)| (p.frame, p.pos, d.vel[k], d.acc[k]))
                    .collect()
            })
            .collect();
        (tracks, "central differences".to_string())
    };
    let (vel_unit, acc_unit) = match args.frame_rate {
        Some(_) => ("mm/s".to_string(), "mm/s²".to_string()),
        None => ("mm/frame".to_string(), "mm/frame²".to_string()),
    };
    Ok(PlotData {
        tracks,
        counts,
        vel_unit,
        acc_unit,
        method,
        frames: (first, last),
    })
}

/// A perceptually ordered colour for `f` in [0, 1] (viridis' end and middle colours,
/// interpolated linearly).
fn colour(f: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let k = STOPS.iter().position(|s| s.0 >= f).unwrap_or(4).max(1);
    let (a, b) = (STOPS[k - 1], STOPS[k]);
    let t = (f - a.0) / (b.0 - a.0);
    let c = |i: usize| (a.1[i] + t * (b.1[i] - a.1[i])).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// A range around `[lo, hi]`, widened when empty.
fn padded(lo: f64, hi: f64) -> std::ops::Range<f64> {
    if !(lo.is_finite() && hi.is_finite()) {
        return 0.0..1.0;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 1.0 };
    (lo - pad)..(hi + pad)
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw_trajectories<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    d: &PlotData,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(w.saturating_sub(110));
    let pts = || d.tracks.iter().flatten();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pts() {
        for c in 0..3 {
            lo[c] = lo[c].min(p.1[c]);
            hi[c] = hi[c].max(p.1[c]);
        }
    }
    let speeds: Vec<f64> = pts().map(|p| norm(p.2)).collect();
    let smin = quantile(&speeds, 0.0).unwrap_or(0.0);
    let smax = quantile(&speeds, 1.0).unwrap_or(1.0).max(smin + 1e-12);
    let mut chart = ChartBuilder::on(&main)
        .caption(
            format!(
                "{} trajectories, frames {}..{} (world mm; {})",
                d.tracks.len(),
                d.frames.0,
                d.frames.1,
                d.method
            ),
            ("sans-serif", 20),
        )
        .margin(20)
        .build_cartesian_3d(
            padded(lo[0], hi[0]),
            padded(lo[1], hi[1]),
            padded(lo[2], hi[2]),
        )?;
    chart.with_projection(|mut p| {
        p.pitch = 0.35;
        p.yaw = 0.6;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .light_grid_style(BLACK.mix(0.08))
        .max_light_lines(4)
        .label_style(("sans-serif", 13))
        .draw()?;
    for t in &d.tracks {
        chart.draw_series(t.windows(2).map(|s| {
            let sp = 0.5 * (norm(s[0].2) + norm(s[1].2));
            PathElement::new(
                vec![
                    (s[0].1[0], s[0].1[1], s[0].1[2]),
                    (s[1].1[0], s[1].1[1], s[1].1[2]),
                ],
                colour((sp - smin) / (smax - smin)).stroke_width(2),
            )
        }))?;
    }
    // Colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(60)
        .margin_bottom(60)
        .margin_right(10)
        .set_label_area_size(LabelAreaPosition::Left, 60)
        .caption(format!("speed, {}", d.vel_unit), ("sans-serif", 12))
        .build_cartesian_2d(0.0..1.0, smin..smax)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", 12))
        .draw()?;
    const N: usize = 64;
    cb.draw_series((0..N).map(|k| {
        let a = smin + (smax - smin) * k as f64 / N as f64;
        let b = smin + (smax - smin) * (k + 1) as f64 / N as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            colour((k as f64 + 0.5) / N as f64).filled(),
        )
    }))?;
    Ok(())
}

fn draw_pdfs<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &PlotData) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 2));
    let names = [["u", "v", "w"], ["ax", "ay", "az"]];
    let colours = [
        RGBColor(200, 40, 40),
        RGBColor(30, 140, 40),
        RGBColor(30, 60, 200),
    ];
    for (k, panel) in panels.iter().enumerate() {
        let comps: Vec<Vec<f64>> = (0..3)
            .map(|c| {
                d.tracks
                    .iter()
                    .flatten()
                    .map(|p| if k == 0 { p.2[c] } else { p.3[c] })
                    .collect()
            })
            .collect();
        let flat: Vec<f64> = comps.iter().flatten().copied().collect();
        let lo = quantile(&flat, 0.005).unwrap_or(-1.0);
        let hi = quantile(&flat, 0.995).unwrap_or(1.0);
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo - 1.0, hi + 1.0)
        };
        let pdfs: Vec<_> = comps.iter().map(|x| pdf(x, lo, hi, 40)).collect();
        let top = pdfs
            .iter()
            .flat_map(|p| p.density.iter().copied())
            .fold(0.0, f64::max)
            .max(1e-12);
        let unit = if k == 0 { &d.vel_unit } else { &d.acc_unit };
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!(
                    "PDF of {} ({})",
                    if k == 0 { "velocity" } else { "acceleration" },
                    d.method
                ),
                ("sans-serif", 16),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, 0.0..1.1 * top)?;
        chart
            .configure_mesh()
            .x_desc(unit.as_str())
            .y_desc(format!("density (1/({unit}))"))
            .label_style(("sans-serif", 13))
            .light_line_style(BLACK.mix(0.05))
            .draw()?;
        for (c, p) in pdfs.iter().enumerate() {
            let col = colours[c];
            chart
                .draw_series(LineSeries::new(
                    p.centre.iter().copied().zip(p.density.iter().copied()),
                    col.stroke_width(2),
                ))?
                .label(names[k][c])
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()?;
    }
    Ok(())
}

fn draw_counts<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &PlotData) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let top = d.counts.iter().map(|c| c.1).max().unwrap_or(1).max(1) as f64;
    let (f0, f1) = d.frames;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("particles per frame, frames {f0}..{f1}"),
            ("sans-serif", 20),
        )
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((f0 as f64 - 0.5)..(f1 as f64 + 0.5), 0.0..1.1 * top)?;
    chart
        .configure_mesh()
        .x_desc("frame")
        .y_desc("particles")
        .x_labels(((f1 - f0 + 2) as usize).min(12))
        .x_label_formatter(&|x| {
            if (x - x.round()).abs() < 1e-6 {
                format!("{}", x.round() as i64)
            } else {
                String::new()
            }
        })
        .label_style(("sans-serif", 13))
        .light_line_style(BLACK.mix(0.05))
        .draw()?;
    let series = [
        (
            "all 3D particles (ptv_is rows)",
            RGBColor(30, 60, 200),
            1usize,
        ),
        ("in trajectories", RGBColor(200, 40, 40), 2),
    ];
    for (label, col, k) in series {
        let pts: Vec<(f64, f64)> = d
            .counts
            .iter()
            .map(|c| (c.0 as f64, if k == 1 { c.1 } else { c.2 } as f64))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), col.stroke_width(2)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
        chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, col.filled())))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

#[derive(Debug, Clone, Copy)]
enum Figure {
    Trajectories,
    Pdfs,
    Counts,
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    f: Figure,
    d: &PlotData,
) -> anyhow::Result<()> {
    let r = match f {
        Figure::Trajectories => draw_trajectories(root, d),
        Figure::Pdfs => draw_pdfs(root, d),
        Figure::Counts => draw_counts(root, d),
    };
    r.and_then(|()| root.present())
        .map_err(|e| anyhow!("drawing {f:?}: {e}"))
}

/// Writes `dir/NAME.png` and `dir/NAME.svg` for every figure; returns the paths.
pub fn write_plots(d: &PlotData, dir: &Path, size: (u32, u32)) -> anyhow::Result<Vec<PathBuf>> {
    static FONT_ONCE: std::sync::Once = std::sync::Once::new();
    let mut font_err = None;
    FONT_ONCE.call_once(|| {
        font_err = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .err()
            .map(|_| "the bundled font could not be read");
    });
    if let Some(e) = font_err {
        return Err(anyhow!(e));
    }
    let (w, h) = size;
    let mut out = Vec::new();
    for (name, f) in [
        ("trajectories", Figure::Trajectories),
        ("pdfs", Figure::Pdfs),
        ("counts", Figure::Counts),
    ] {
        let mut buf = vec![0u8; (w as usize) * (h as usize) * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            draw(&root, f, d)?;
        }
        let img =
            image::RgbImage::from_raw(w, h, buf).ok_or_else(|| anyhow!("image buffer size"))?;
        let mut png = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .context("encoding the PNG")?;
        let path = dir.join(format!("{name}.png"));
        write_atomic(&path, &png)?;
        out.push(path);
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
            draw(&root, f, d)?;
        }
        let path = dir.join(format!("{name}.svg"));
        write_atomic(&path, svg.as_bytes())?;
        out.push(path);
    }
    Ok(out)
}

/// Runs `openptv plot`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let d = plot_data(&args)?;
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => args
            .results
            .clone()
            .unwrap_or_else(|| args.exp_dir.join("res"))
            .join("plots"),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let files = write_plots(&d, &dir, args.size)?;
    let points: usize = d.tracks.iter().map(Vec::len).sum();
    crate::ctx::say(format!(
        "{} trajectories ({points} points, frames {}..{}; {}) -> {} files in {}",
        d.tracks.len(),
        d.frames.0,
        d.frames.1,
        d.method,
        files.len(),
        dir.display()
    ));
    Ok(())
}
