//! The report's figures as SVG strings (plotters' SVG backend: text stays
//! text, so no font is embedded or needed). Each function takes plain
//! series and returns the SVG; the data comes from the recording.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
pub use plotters::style::RGBColor;

/// A named series of (x, y) points with its colour; dashed for references
/// and limits.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub dashed: bool,
}

impl Series {
    pub fn new(label: &str, points: Vec<(f64, f64)>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            points,
            color,
            dashed: false,
        }
    }

    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

pub const BLUE_: RGBColor = RGBColor(31, 119, 180);
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub const GREEN_: RGBColor = RGBColor(44, 160, 44);
pub const RED_: RGBColor = RGBColor(214, 39, 40);
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
pub const GREY: RGBColor = RGBColor(127, 127, 127);
pub const LIGHT_BLUE: RGBColor = RGBColor(150, 190, 230);
pub const BROWN: RGBColor = RGBColor(140, 86, 75);
pub const PINK: RGBColor = RGBColor(227, 119, 194);
pub const OLIVE: RGBColor = RGBColor(188, 189, 34);
pub const CYAN: RGBColor = RGBColor(23, 190, 207);
pub const PALETTE: [RGBColor; 6] = [BLUE_, ORANGE, GREEN_, RED_, PURPLE, GREY];
/// The actors' colours, in order (the ego is blue): distinct for up to
/// eight actors, then repeating.
pub const ACTOR_COLOURS: [RGBColor; 8] = [ORANGE, RED_, GREEN_, PURPLE, BROWN, PINK, OLIVE, CYAN];

fn err(e: impl std::fmt::Display) -> String {
    format!("plot: {e}")
}

/// The range of finite values, padded; a flat range is widened.
pub fn range(values: impl Iterator<Item = f64>, pad_frac: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    // A single value (one instance, a constant signal) gets half a unit,
    // or half its size, either side, so the ticks do not repeat one
    // rounded number.
    let pad = if hi - lo > 1e-9 {
        ((hi - lo) * pad_frac).max(1e-3)
    } else {
        lo.abs().max(1.0) * 0.5
    };
    (lo - pad, hi + pad)
}

type Coords = Cartesian2d<RangedCoordf64, RangedCoordf64>;

/// Axis label and tick font size [px]: readable at the page's width.
const AXIS_FONT_PX: u32 = 13;
const TITLE_FONT_PX: u32 = 16;

/// A tick label with as many decimals as the axis span needs, and never
/// "-0" (a value that rounds to zero is written "0").
pub fn tick(v: f64, span: f64) -> String {
    let decimals = match span.abs() {
        s if s >= 20.0 => 0,
        s if s >= 2.0 => 1,
        s if s >= 0.2 => 2,
        _ => 3,
    };
    let text = format!("{v:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".into()
    } else {
        text
    }
}

/// The axes, their labels and the light grid, in the report's fonts.
fn mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Coords>,
    x_desc: &str,
    y_desc: &str,
    grid: bool,
) -> Result<(), String> {
    let xr = chart.x_range();
    let yr = chart.y_range();
    let (xs, ys) = (xr.end - xr.start, yr.end - yr.start);
    let x_fmt = move |v: &f64| tick(*v, xs);
    let y_fmt = move |v: &f64| tick(*v, ys);
    let mut m = chart.configure_mesh();
    m.x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", AXIS_FONT_PX))
        .axis_desc_style(("sans-serif", AXIS_FONT_PX))
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .light_line_style(BLACK.mix(0.05));
    if !grid {
        m.disable_mesh();
    }
    m.draw().map_err(err)
}

/// A chart on `area` with the report's caption font and label areas.
fn chart_on<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<ChartContext<'a, DB, Coords>, String> {
    ChartBuilder::on(area)
        .caption(title, ("sans-serif", TITLE_FONT_PX))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(err)
}

fn draw_lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Coords>,
    series: &[Series],
) -> Result<(), String> {
    for s in series {
        let style = ShapeStyle::from(&s.color).stroke_width(if s.dashed { 1 } else { 2 });
        let pts = s
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        // A line through one point draws nothing: a run with a single LTP
        // instance would leave its per-instance plots empty.
        let mut first_two = pts.clone();
        if let (Some(p), None) = (first_two.next(), first_two.next()) {
            chart
                .draw_series(std::iter::once(Circle::new(p, 3, s.color.filled())))
                .map_err(err)?;
        }
        let anno = if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                .map_err(err)?
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(err)?
        };
        if !s.label.is_empty() {
            let c = s.color;
            anno.label(s.label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
            });
        }
    }
    Ok(())
}

fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Coords>,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", AXIS_FONT_PX))
        .draw()
        .map_err(err)
}

/// Line plot panel on an area.
fn line_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
    y_range: Option<(f64, f64)>,
) -> Result<(), String> {
    let xr = range(
        series.iter().flat_map(|s| s.points.iter().map(|p| p.0)),
        0.0,
    );
    let yr = y_range.unwrap_or_else(|| {
        range(
            series.iter().flat_map(|s| s.points.iter().map(|p| p.1)),
            0.08,
        )
    });
    let mut chart = chart_on(area, title, xr, yr)?;
    mesh(&mut chart, x_desc, y_desc, true)?;
    draw_lines(&mut chart, series)?;
    legend(&mut chart)
}

/// One line chart.
pub fn lines(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[Series],
    size: (u32, u32),
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        line_panel(&root, title, x_desc, y_desc, series, None)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Panels stacked vertically over a shared x axis: (title, y label,
/// series).
pub fn stacked(
    x_desc: &str,
    panels: &[(String, String, Vec<Series>)],
    size: (u32, u32),
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (area, (title, y, series)) in areas.iter().zip(panels) {
            line_panel(area, title, x_desc, y, series, None)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// The g-g diagram: measured (a_lat, a_long) samples with the comfort box.
pub fn gg(
    samples: &[(f64, f64)],
    a_long_max: f64,
    a_lat_max: f64,
    size: (u32, u32),
) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let m = 1.4
            * a_long_max.max(a_lat_max).max(
                samples
                    .iter()
                    .map(|p| p.0.abs().max(p.1.abs()))
                    .fold(0.0, f64::max),
            );
        let mut chart = chart_on(&root, "g-g diagram (Fig. 5B)", (-m, m), (-m, m))?;
        mesh(
            &mut chart,
            "lateral acceleration [m/s²]",
            "longitudinal acceleration [m/s²]",
            true,
        )?;
        chart
            .draw_series(
                samples
                    .iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .map(|&p| Circle::new(p, 2, BLUE_.mix(0.5).filled())),
            )
            .map_err(err)?
            .label("measured (0.2 s filter)")
            .legend(|(x, y)| Circle::new((x + 9, y), 3, BLUE_.filled()));
        let bx = vec![
            (-a_lat_max, -a_long_max),
            (a_lat_max, -a_long_max),
            (a_lat_max, a_long_max),
            (-a_lat_max, a_long_max),
            (-a_lat_max, -a_long_max),
        ];
        chart
            .draw_series(DashedLineSeries::new(bx, 6, 4, RED_.stroke_width(2)))
            .map_err(err)?
            .label("comfort limits")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED_.stroke_width(2)));
        legend(&mut chart)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// An axis-aligned rectangle with a fill colour and opacity.
pub struct Rect {
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub color: RGBColor,
    pub alpha: f64,
    /// Also drawn as an outline in its full colour.
    pub outline: bool,
}

/// A planar map: polylines (road, paths), rectangles (zones, vehicles)
/// and labelled points; axis ranges given.
pub struct MapPlot<'a> {
    pub title: &'a str,
    pub x_desc: &'a str,
    pub y_desc: &'a str,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    /// Drawn first, thin grey, no legend.
    pub background: Vec<Vec<(f64, f64)>>,
    pub rects: Vec<Rect>,
    /// Filled polygons (vehicle footprints).
    pub polygons: Vec<(Vec<(f64, f64)>, RGBColor)>,
    pub series: Vec<Series>,
    /// Points coloured individually (e.g. by prediction time).
    pub dots: Vec<((f64, f64), RGBColor)>,
    pub labels: Vec<((f64, f64), String)>,
}

pub fn map(p: &MapPlot<'_>, size: (u32, u32)) -> Result<String, String> {
    maps(std::slice::from_ref(p), 1, size)
}

/// Maps as small multiples, `cols` to a row.
pub fn maps(panels: &[MapPlot<'_>], cols: usize, size: (u32, u32)) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let rows = panels.len().div_ceil(cols.max(1)).max(1);
        let areas = root.split_evenly((rows, cols.max(1)));
        for (area, p) in areas.iter().zip(panels) {
            map_panel(area, p)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

fn map_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &MapPlot<'_>,
) -> Result<(), String> {
    let mut chart = chart_on(area, p.title, p.x_range, p.y_range)?;
    mesh(&mut chart, p.x_desc, p.y_desc, true)?;
    for line in &p.background {
        chart
            .draw_series(LineSeries::new(line.iter().copied(), BLACK.mix(0.45)))
            .map_err(err)?;
    }
    chart
        .draw_series(p.rects.iter().map(|r| {
            Rectangle::new(
                [(r.x.0, r.y.0), (r.x.1, r.y.1)],
                r.color.mix(r.alpha).filled(),
            )
        }))
        .map_err(err)?;
    chart
        .draw_series(
            p.rects
                .iter()
                .filter(|r| r.outline)
                .map(|r| Rectangle::new([(r.x.0, r.y.0), (r.x.1, r.y.1)], r.color.stroke_width(2))),
        )
        .map_err(err)?;
    chart
        .draw_series(
            p.polygons
                .iter()
                .map(|(pts, c)| Polygon::new(pts.clone(), c.mix(0.85).filled())),
        )
        .map_err(err)?;
    draw_lines(&mut chart, &p.series)?;
    chart
        .draw_series(p.dots.iter().map(|&(xy, c)| Circle::new(xy, 3, c.filled())))
        .map_err(err)?;
    chart
        .draw_series(p.labels.iter().map(|(xy, text)| {
            Text::new(
                text.clone(),
                *xy,
                ("sans-serif", LABEL_FONT_PX).into_font().color(&BLACK),
            )
        }))
        .map_err(err)?;
    if p.series.iter().any(|s| !s.label.is_empty()) {
        legend(&mut chart)?;
    }
    Ok(())
}

/// In-plot label font size [px].
pub const LABEL_FONT_PX: u32 = 12;

/// A heat map of `values` (row-major, rows along y) over the given cell
/// grid, with a colour bar from `lo` to `hi` beside it.
pub struct Heat<'a> {
    pub title: &'a str,
    pub x0: f64,
    pub y0: f64,
    pub cell: (f64, f64),
    pub cols: usize,
    pub values: &'a [f64],
    /// The colour scale's range (shared by every heat map of a report,
    /// so one colour is one value throughout) and its title.
    pub lo: f64,
    pub hi: f64,
    pub scale_title: &'a str,
    pub overlay: Vec<Series>,
}

/// Width of a heat map's colour bar [px].
const COLOUR_BAR_PX: u32 = 110;

/// A vertical colour bar from `lo` to `hi` on Viridis.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    title: &str,
) -> Result<(), String> {
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", AXIS_FONT_PX))
        .margin_top(8)
        .margin_bottom(48)
        .margin_left(4)
        .margin_right(8)
        .y_label_area_size(40)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(err)?;
    let span = hi - lo;
    let fmt = move |v: &f64| tick(*v, span);
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", AXIS_FONT_PX))
        .y_label_formatter(&fmt)
        .y_labels(6)
        .draw()
        .map_err(err)?;
    let n = 64;
    chart
        .draw_series((0..n).map(|k| {
            let (a, b) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
            let c = ViridisRGB::get_color(0.5 * (a + b));
            Rectangle::new([(0.0, lo + a * span), (1.0, lo + b * span)], c.filled())
        }))
        .map_err(err)?;
    Ok(())
}

pub fn heat(h: &Heat<'_>, size: (u32, u32)) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let rows = h.values.len() / h.cols.max(1);
        let x1 = h.x0 + h.cols as f64 * h.cell.0;
        let y1 = h.y0 + rows as f64 * h.cell.1;
        let (main, bar) = root.split_horizontally(size.0.saturating_sub(COLOUR_BAR_PX));
        colour_bar(&bar, h.lo, h.hi, h.scale_title)?;
        let mut chart = chart_on(&main, h.title, (h.x0, x1), (h.y0, y1))?;
        mesh(
            &mut chart,
            "ahead of the ego along Π's heading [m]",
            "lateral [m]",
            false,
        )?;
        let span = (h.hi - h.lo).max(1e-12);
        chart
            .draw_series(
                h.values
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| v.is_finite())
                    .map(|(k, v)| {
                        let (r, c) = (k / h.cols, k % h.cols);
                        let x = h.x0 + c as f64 * h.cell.0;
                        let y = h.y0 + r as f64 * h.cell.1;
                        let u = ((v - h.lo) / span).clamp(0.0, 1.0);
                        let color = ViridisRGB::get_color(u);
                        Rectangle::new([(x, y), (x + h.cell.0, y + h.cell.1)], color.filled())
                    }),
            )
            .map_err(err)?;
        draw_lines(&mut chart, &h.overlay)?;
        if h.overlay.iter().any(|s| !s.label.is_empty()) {
            legend(&mut chart)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_chart_is_an_svg_with_its_labels() {
        let svg = lines(
            "speed",
            "t [s]",
            "v [m/s]",
            &[Series::new("v", vec![(0.0, 1.0), (1.0, 2.0)], BLUE_)],
            (400, 300),
        )
        .unwrap();
        assert!(svg.starts_with("<svg"));
        assert!(svg.contains("speed") && svg.contains("v [m/s]"));
    }

    #[test]
    fn a_series_of_one_point_is_drawn_as_a_dot() {
        let one = |pts| {
            lines(
                "view",
                "t",
                "m",
                &[Series::new("lane -1", pts, RED_)],
                (300, 200),
            )
            .unwrap()
        };
        assert!(one(vec![(0.0, 150.0)]).contains("<circle"));
        assert!(!one(vec![(0.0, 150.0), (5.0, 160.0)]).contains("<circle"));
    }

    #[test]
    fn ticks_never_read_minus_zero() {
        assert_eq!(tick(-0.0, 10.0), "0");
        assert_eq!(tick(-0.004, 1.0), "0");
        assert_eq!(tick(-0.05, 1.0), "-0.05");
        assert_eq!(tick(-1.25, 10.0), "-1.2");
        assert_eq!(tick(250.0, 1000.0), "250");
        assert_eq!(tick(-1e-9, 100.0), "0");
    }

    #[test]
    fn empty_and_non_finite_data_still_plot() {
        let svg = lines(
            "empty",
            "x",
            "y",
            &[Series::new("", vec![(f64::NAN, 1.0)], RED_)],
            (200, 150),
        );
        assert!(svg.is_ok());
        assert_eq!(range(std::iter::empty(), 0.1), (0.0, 1.0));
        assert_eq!(range([0.0, 0.0].into_iter(), 0.0), (-0.5, 0.5));
    }
}
