//! PNG figures with plotters, for every report (study, bench, stress,
//! stabilisation); text with the embedded Noto Sans font, so no system font
//! library is needed.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

pub use plotters::chart::SeriesLabelPosition;
pub use plotters::style::RGBColor;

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

pub const PALETTE: [RGBColor; 10] = [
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressure_scale_ignores_a_single_peak() {
        let mut pts: Particles = (0..1000).map(|k| (0.0, 0.0, k as f64, true)).collect();
        pts.push((0.0, 0.0, 1e9, true));
        pts.push((0.0, 0.0, 5e9, false)); // walls do not count
        let s = pressure_scale(&[("a".into(), pts)]);
        assert!((s - 991.0).abs() < 1.5, "{s}");
        assert_eq!(heat(0.0), RGBColor(48, 18, 160));
        assert_eq!(heat(2.0), RGBColor(200, 20, 20));
    }

    #[test]
    fn a_figure_with_text_is_written() {
        let dir = std::env::temp_dir().join(format!("isph-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.png");
        let panel = Panel {
            title: "t".into(),
            x_desc: "T".into(),
            y_desc: "Z".into(),
            lines: vec![Line {
                label: "a".into(),
                pts: vec![(0.0, 1.0), (1.0, 2.0)],
                color: color(0),
                width: 2,
                dots: false,
            }],
            ..Default::default()
        };
        line_panels(&p, &[panel], (300, 200)).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[derive(Clone, Debug)]
pub struct Line {
    pub label: String,
    pub pts: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub width: u32,
    /// Drawn as dots instead of a line.
    pub dots: bool,
}

impl Line {
    /// A line of width 2 in palette colour `k`.
    pub fn new(label: impl Into<String>, pts: Vec<(f64, f64)>, k: usize) -> Line {
        Line {
            label: label.into(),
            pts,
            color: color(k),
            width: 2,
            dots: false,
        }
    }
    /// The same points as dots.
    pub fn dots(mut self) -> Line {
        self.dots = true;
        self
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Marker {
    Circle,
    Triangle,
    Cross,
    Square,
}

#[derive(Clone, Debug)]
pub struct Points {
    pub label: String,
    pub pts: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub marker: Marker,
}

/// One panel of a line chart.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub lines: Vec<Line>,
    pub points: Vec<Points>,
    /// Fixed ranges (else from the data).
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// The y range from the data alone (else it reaches down to 0).
    pub fit_y: bool,
    /// The legend in the upper right corner (else the upper left).
    pub legend_right: bool,
}

impl Panel {
    /// A panel whose y range fits the data and whose legend is on the
    /// right: time series of quantities far from zero.
    pub fn fitted() -> Panel {
        Panel {
            fit_y: true,
            legend_right: true,
            ..Default::default()
        }
    }
}

/// A point series' glyph in the legend, at (x + 9, y): the same in every chart.
fn legend_glyph<DB: DrawingBackend>(
    m: Marker,
    c: RGBColor,
    (x, y): (i32, i32),
) -> DynElement<'static, DB, (i32, i32)> {
    let at = (x + 9, y);
    match m {
        Marker::Circle => Circle::new(at, 4, c.filled()).into_dyn(),
        Marker::Triangle => TriangleMarker::new(at, 6, c.filled()).into_dyn(),
        Marker::Cross => Cross::new(at, 5, c.stroke_width(2)).into_dyn(),
        Marker::Square => Rectangle::new(
            [(at.0 - 4, at.1 - 4), (at.0 + 4, at.1 + 4)],
            c.stroke_width(2),
        )
        .into_dyn(),
    }
}

/// The legend box of a one-chart figure, then the file written.
fn legend_and_write<'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
    root: &DrawingArea<BitMapBackend<'a>, Shift>,
    position: SeriesLabelPosition,
    path: &Path,
) -> PlotResult {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()
        .map_err(|e| format!("{}: cannot write the figure: {e}", path.display()))?;
    Ok(())
}

fn extent(p: &Panel) -> ((f64, f64), (f64, f64)) {
    let all = p
        .lines
        .iter()
        .flat_map(|l| l.pts.iter())
        .chain(p.points.iter().flat_map(|s| s.pts.iter()))
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in all {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a {
            (b - a) * 0.05
        } else if p.fit_y {
            0.5 * a.abs().max(1e-9)
        } else {
            0.5
        };
        (a - d, b + d)
    };
    let y_low = if p.fit_y { y0 } else { y0.min(0.0) };
    (
        p.x_range.unwrap_or_else(|| pad(x0, x1)),
        p.y_range.unwrap_or_else(|| pad(y_low, y1)),
    )
}

fn draw_panel(area: &DrawingArea<BitMapBackend, Shift>, p: &Panel) -> PlotResult {
    let ((x0, x1), (y0, y1)) = extent(p);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(58)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(p.x_desc.as_str())
        .y_desc(p.y_desc.as_str())
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for l in &p.lines {
        let c = l.color;
        let pts = l
            .pts
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        if l.dots {
            chart
                .draw_series(pts.map(|q| Circle::new(q, 3, c.filled())))?
                .label(l.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 9, y), 3, c.filled()));
        } else {
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(l.width)))?
                .label(l.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
    }
    for s in &p.points {
        let c = s.color;
        let m = s.marker;
        match m {
            Marker::Circle => {
                chart.draw_series(s.pts.iter().map(|&p| Circle::new(p, 4, c.filled())))?
            }
            Marker::Triangle => chart.draw_series(
                s.pts
                    .iter()
                    .map(|&p| TriangleMarker::new(p, 4 + 2, c.filled())),
            )?,
            Marker::Cross => chart.draw_series(
                s.pts
                    .iter()
                    .map(|&p| Cross::new(p, 4 + 1, c.stroke_width(2))),
            )?,
            Marker::Square => chart.draw_series(s.pts.iter().map(|&p| {
                EmptyElement::at(p) + Rectangle::new([(-4, -4), (4, 4)], c.stroke_width(2))
            }))?,
        }
        .label(s.label.as_str())
        .legend(move |xy| legend_glyph(m, c, xy));
    }
    if !(p.lines.is_empty() && p.points.is_empty()) {
        chart
            .configure_series_labels()
            .position(if p.legend_right {
                SeriesLabelPosition::UpperRight
            } else {
                SeriesLabelPosition::UpperLeft
            })
            .label_font(("sans-serif", 13))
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
    root.present()
        .map_err(|e| format!("{}: cannot write the figure: {e}", path.display()))?;
    Ok(())
}

/// Grouped bars: `groups` along x, one bar per series in each group.
pub fn bar_chart(
    path: &Path,
    title: &str,
    y_desc: &str,
    groups: &[String],
    series: &[(String, Vec<Option<f64>>)],
) -> PlotResult {
    register_fonts();
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let ymax = series
        .iter()
        .flat_map(|s| s.1.iter().flatten())
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let ymax = if ymax > 0.0 { ymax * 1.25 } else { 1.0 };
    let ng = groups.len().max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(58)
        .build_cartesian_2d(0f64..ng as f64, 0f64..ymax)?;
    let labels = groups.to_vec();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(ng * 2 + 1)
        .x_label_formatter(&move |x: &f64| {
            let k = (x - 0.5).round();
            if (x - 0.5 - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < labels.len() {
                labels[k as usize].clone()
            } else {
                String::new()
            }
        })
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    let ns = series.len().max(1);
    let w = 0.8 / ns as f64;
    for (si, (name, vals)) in series.iter().enumerate() {
        let c = color(si);
        chart
            .draw_series(vals.iter().enumerate().filter_map(|(gi, v)| {
                let v = (*v)?;
                let x0 = gi as f64 + 0.1 + si as f64 * w;
                Some(Rectangle::new([(x0, 0.0), (x0 + w * 0.92, v)], c.filled()))
            }))?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
    }
    legend_and_write(&mut chart, &root, SeriesLabelPosition::UpperRight, path)
}

/// Scatter on log-log axes (run time against error).
pub fn loglog_scatter(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Points],
) -> PlotResult {
    loglog(path, title, x_desc, y_desc, series, &LogLog::default())
}

/// How a log-log chart is drawn beyond its points.
#[derive(Clone, Debug)]
pub struct LogLog {
    /// Each series' points joined by a line, in their order.
    pub connect: bool,
    /// Dashed reference lines of these slopes, anchored at the geometric
    /// mean of the values at the smallest x.
    pub slopes: Vec<f64>,
    /// Axis margins: the range is [min / pad_x, max * pad_x] (and y).
    pub pad: (f64, f64),
    pub size: (u32, u32),
    /// Width of the y axis' label area (px).
    pub y_label_area: u32,
    pub legend: SeriesLabelPosition,
}

impl Default for LogLog {
    fn default() -> Self {
        LogLog {
            connect: false,
            slopes: Vec::new(),
            pad: (1.5, 1.5),
            size: (900, 600),
            y_label_area: 58,
            legend: SeriesLabelPosition::UpperRight,
        }
    }
}

/// Points on log-log axes, optionally joined and with reference slopes
/// (a convergence plot: error against spacing).
pub fn loglog(
    path: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Points],
    how: &LogLog,
) -> PlotResult {
    register_fonts();
    let root = BitMapBackend::new(path, how.size).into_drawing_area();
    root.fill(&WHITE)?;
    let positive = |&(x, y): &(f64, f64)| x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite();
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.pts.iter().copied())
        .filter(positive)
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for (x, y) in &pts {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    if pts.is_empty() {
        (x0, x1, y0, y1) = (1.0, 10.0, 1.0, 10.0);
    }
    let fine: Vec<f64> = pts
        .iter()
        .filter(|(x, _)| (*x - x0).abs() < 1e-12 * x0.max(1e-300))
        .map(|p| p.1.ln())
        .collect();
    let anchor = if fine.is_empty() {
        (y0 * y1).sqrt()
    } else {
        (fine.iter().sum::<f64>() / fine.len() as f64).exp()
    };
    let refs: Vec<(f64, Vec<(f64, f64)>)> = how
        .slopes
        .iter()
        .map(|&p| (p, vec![(x0, anchor), (x1, anchor * (x1 / x0).powf(p))]))
        .collect();
    for (_, l) in &refs {
        for (_, y) in l {
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
    }
    let (px, py) = how.pad;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(how.y_label_area)
        .build_cartesian_2d(
            (x0 / px..x1 * px).log_scale(),
            (y0 / py..y1 * py).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    for (p, line) in &refs {
        let style = ShapeStyle::from(&BLACK.mix(0.45)).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(line.clone(), 6, 4, style))?
            .label(format!("slope {p:.0}"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.45).stroke_width(1))
            });
    }
    for s in series {
        let c = s.color;
        let m = s.marker;
        let kept: Vec<(f64, f64)> = s.pts.iter().copied().filter(positive).collect();
        if how.connect {
            chart.draw_series(LineSeries::new(kept.clone(), c.stroke_width(2)))?;
        }
        match m {
            Marker::Circle => {
                chart.draw_series(kept.iter().map(|&p| Circle::new(p, 5, c.filled())))?
            }
            Marker::Triangle => chart.draw_series(
                kept.iter()
                    .map(|&p| TriangleMarker::new(p, 5 + 2, c.filled())),
            )?,
            Marker::Cross => chart.draw_series(
                kept.iter()
                    .map(|&p| Cross::new(p, 5 + 1, c.stroke_width(2))),
            )?,
            Marker::Square => chart.draw_series(kept.iter().map(|&p| {
                EmptyElement::at(p) + Rectangle::new([(-5, -5), (5, 5)], c.stroke_width(2))
            }))?,
        }
        .label(s.label.as_str())
        .legend(move |xy| legend_glyph(m, c, xy));
    }
    legend_and_write(&mut chart, &root, how.legend.clone(), path)
}

/// Blue - cyan - yellow - red colour map of s in [0, 1].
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

/// Particles to draw: (x, y, pressure, is_fluid).
pub type Particles = Vec<(f64, f64, f64, bool)>;

/// One particle panel: (title, particles).
pub type SnapshotPanel = (String, Particles);

/// Particle snapshots coloured by pressure (walls grey), one panel each,
/// two columns, with a common colour scale 0 .. p_max and a colour bar.
pub fn snapshot_panels(
    path: &Path,
    title: &str,
    panels: &[SnapshotPanel],
    extent: (f64, f64),
    scale: f64,
) -> PlotResult {
    snapshot_grid(path, title, panels, 2, extent, scale)
}

/// Particle snapshots coloured by pressure (walls grey) on a grid of `cols`
/// columns, filled row by row, with one colour scale 0 .. p_max (the 99th
/// percentile over every panel) and a colour bar; lengths over `scale`.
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
        // Particles outside the drawn part of the tank (jets above the walls,
        // the walls' upper rows) are left out, not piled up at the edge.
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
    // colour bar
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
    root.present()
        .map_err(|e| format!("{}: cannot write the figure: {e}", path.display()))?;
    Ok(())
}
