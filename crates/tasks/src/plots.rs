//! Line charts with plotters (PNG; text in the embedded Noto Sans font, so no
//! system font library is needed). The minimum of `isph-study`'s plots:
//! line panels and particle snapshots.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

pub type PlotResult = Result<(), Box<dyn std::error::Error>>;

static FONT: Once = Once::new();

/// Register Noto Sans as "sans-serif" (once per process).
pub fn register_fonts() {
    FONT.call_once(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, ttf_noto_sans::REGULAR)
            .map_err(|_| "invalid font")
            .expect("the embedded Noto Sans font is valid");
    });
}

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];

pub fn color(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

#[derive(Clone, Debug)]
pub struct Line {
    pub label: String,
    pub pts: Vec<(f64, f64)>,
    pub color: RGBColor,
    /// Drawn as points instead of a line.
    pub dots: bool,
}

impl Line {
    pub fn new(label: impl Into<String>, pts: Vec<(f64, f64)>, k: usize) -> Line {
        Line {
            label: label.into(),
            pts,
            color: color(k),
            dots: false,
        }
    }
    pub fn dots(mut self) -> Line {
        self.dots = true;
        self
    }
}

/// One panel of a line chart.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub lines: Vec<Line>,
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
}

fn extent(p: &Panel) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in p.lines.iter().flat_map(|l| l.pts.iter()) {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a {
            (b - a) * 0.05
        } else {
            0.5 * a.abs().max(1e-9)
        };
        (a - d, b + d)
    };
    (
        p.x_range.unwrap_or_else(|| pad(x0, x1)),
        p.y_range.unwrap_or_else(|| pad(y0, y1)),
    )
}

fn draw_panel(area: &DrawingArea<BitMapBackend, Shift>, p: &Panel) -> PlotResult {
    let ((x0, x1), (y0, y1)) = extent(p);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(p.x_desc.as_str())
        .y_desc(p.y_desc.as_str())
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for l in &p.lines {
        let c = l.color;
        let pts: Vec<(f64, f64)> = l
            .pts
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        if l.dots {
            chart
                .draw_series(pts.iter().map(|&q| Circle::new(q, 3, c.filled())))?
                .label(l.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 9, y), 3, c.filled()));
        } else {
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))?
                .label(l.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
    }
    if !p.lines.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 12))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

/// Panels side by side in one PNG.
pub fn line_panels(path: &Path, panels: &[Panel], panel_size: (u32, u32)) -> PlotResult {
    register_fonts();
    let n = panels.len().max(1) as u32;
    let root = BitMapBackend::new(path, (panel_size.0 * n, panel_size.1)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, n as usize));
    for (a, p) in areas.iter().zip(panels) {
        draw_panel(a, p)?;
    }
    root.present()?;
    Ok(())
}

/// Blue - cyan - yellow - red colour map of s in [0, 1] (as isph-study's).
pub fn heat(s: f64) -> RGBColor {
    let s = if s.is_finite() {
        s.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let stops = [
        (0.0, (48, 18, 160)),
        (0.33, (30, 170, 220)),
        (0.66, (250, 220, 40)),
        (1.0, (200, 20, 20)),
    ];
    for w in stops.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if s <= b {
            let f = (s - a) / (b - a);
            let mix = |x: u8, y: u8| (x as f64 + f * (y as f64 - x as f64)).round() as u8;
            return RGBColor(mix(ca.0, cb.0), mix(ca.1, cb.1), mix(ca.2, cb.2));
        }
    }
    RGBColor(200, 20, 20)
}

/// Particles to draw: (x, y, pressure, is_fluid).
pub type Particles = Vec<(f64, f64, f64, bool)>;

/// One particle panel: (title, particles).
pub type SnapshotPanel = (String, Particles);

/// Top of the colour scale: the 99th percentile of the fluid pressures, so
/// that a single impact peak does not wash out the rest.
pub fn pressure_scale(panels: &[SnapshotPanel]) -> f64 {
    let mut p: Vec<f64> = panels
        .iter()
        .flat_map(|p| p.1.iter().filter(|q| q.3).map(|q| q.2))
        .filter(|v| v.is_finite())
        .collect();
    if p.is_empty() {
        return 1.0;
    }
    p.sort_by(f64::total_cmp);
    let k = ((p.len() - 1) as f64 * 0.99).round() as usize;
    p[k].max(1e-9)
}

/// Particle snapshots coloured by pressure (walls grey) on a grid of `cols`
/// columns, filled row by row, with one colour scale 0 .. p_max (the 99th
/// percentile over every panel) and a colour bar; lengths over `scale`.
/// isph-study's `snapshot_panels`, with the number of columns chosen.
pub fn snapshot_grid(
    path: &Path,
    title: &str,
    panels: &[SnapshotPanel],
    cols: usize,
    extent: (f64, f64),
    scale: f64,
) -> PlotResult {
    register_fonts();
    let n = panels.len().max(1);
    let cols = cols.clamp(1, n);
    let rows = n.div_ceil(cols);
    let pw = 560u32;
    let ph = ((pw as f64 - 80.0) * extent.1 / extent.0 + 90.0) as u32;
    let root = BitMapBackend::new(path, (pw * cols as u32 + 110, ph * rows as u32 + 50))
        .into_drawing_area();
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(50);
    head.titled(title, ("sans-serif", 22))?;
    let (grid, bar) = body.split_horizontally(pw * cols as u32);
    let pmax = pressure_scale(panels);
    let areas = grid.split_evenly((rows, cols));
    for (a, (t, pts)) in areas.iter().zip(panels) {
        let mut chart = ChartBuilder::on(a)
            .caption(t, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(44)
            .build_cartesian_2d(
                -0.02 * extent.0..extent.0 * 1.02,
                -0.02 * extent.1..extent.1 * 1.02,
            )?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x / L")
            .y_desc("y / L")
            .label_style(("sans-serif", 12))
            .draw()?;
        // Particles outside the drawn part of the tank are left out.
        let (xmax, ymax) = (extent.0 * 1.02, extent.1 * 1.02);
        let inside = pts
            .iter()
            .filter(|q| q.0 / scale <= xmax && q.1 / scale <= ymax);
        chart.draw_series(inside.map(|&(x, y, p, fluid)| {
            let c = if fluid {
                heat(p / pmax)
            } else {
                RGBColor(150, 150, 150)
            };
            Circle::new((x / scale, y / scale), 2, c.filled())
        }))?;
    }
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(30)
        .margin_bottom(40)
        .margin_right(50)
        .y_label_area_size(0)
        .right_y_label_area_size(45)
        .build_cartesian_2d(0f64..1f64, 0f64..pmax)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("p (Pa), clipped at the 99th percentile")
        .label_style(("sans-serif", 12))
        .draw()?;
    let steps = 64;
    cb.draw_series((0..steps).map(|k| {
        let a = pmax * k as f64 / steps as f64;
        let b = pmax * (k + 1) as f64 / steps as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            heat((k as f64 + 0.5) / steps as f64).filled(),
        )
    }))?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_figure_with_text_is_written() {
        let dir = std::env::temp_dir().join(format!("isph-tasks-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.png");
        let panel = Panel {
            title: "t".into(),
            x_desc: "t (s)".into(),
            y_desc: "y".into(),
            lines: vec![
                Line::new("a", vec![(0.0, 1.0), (1.0, 2.0)], 0),
                Line::new("b", vec![(0.5, 1.5)], 1).dots(),
            ],
            ..Default::default()
        };
        line_panels(&p, &[panel.clone(), panel], (300, 200)).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
