//! The only module that touches plotters: the figures after the paper's Figs. 2–5 and the
//! diagnostics, each written as SVG and, from the SVG, as PNG and PDF with the same stem
//! ([`crate::render`], one embedded font).
//!
//! Conventions (docs/figures.md): a series of a figure that compares groups takes colour and
//! marker from its index ([`Style::series`]); a method keeps one colour and marker in every
//! figure that compares methods ([`Style::method`]); theory is drawn in black lines
//! ([`Style::theory`]) over the range it is compared on, a fit in its data's colour over its
//! fit window only. On a logarithmic value axis a negative value is drawn as |y| with an open
//! marker and the legend says so. Tick labels take their digits from the tick spacing. The
//! legend stands beside the plot, never over the data.

use crate::result::Method;
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;
use std::path::Path;

/// Ten colours that stay apart in print and for the common colour-vision deficiencies (the
/// Tableau 10 set); black is kept for theory.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Marker shapes, in the order series take them.
pub const MARKERS: [Marker; 8] = [
    Marker::Circle,
    Marker::Square,
    Marker::TriangleUp,
    Marker::Diamond,
    Marker::TriangleDown,
    Marker::TriangleLeft,
    Marker::TriangleRight,
    Marker::Cross,
];

/// A marker's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    Circle,
    Square,
    TriangleUp,
    Diamond,
    TriangleDown,
    TriangleLeft,
    TriangleRight,
    Cross,
}

/// A line's dash pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dash {
    Solid,
    Dashed,
    Dotted,
    DashDot,
}

/// Markers (data) or a line (theory, fits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Draw {
    Markers(Marker),
    Line(Dash),
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Style {
    pub colour: RGBColor,
    pub draw: Draw,
}

impl Style {
    /// Series `i` of a figure that compares groups or settings: colour and marker from `i`
    /// (ten colours, eight markers: the first 40 series differ in the pair, the first ten in
    /// colour alone).
    pub fn series(i: usize) -> Style {
        Style {
            colour: PALETTE[i % PALETTE.len()],
            draw: Draw::Markers(MARKERS[i % MARKERS.len()]),
        }
    }

    /// A line in the colour of series `i` (its fit).
    pub fn series_line(i: usize, dash: Dash) -> Style {
        Style {
            colour: PALETTE[i % PALETTE.len()],
            draw: Draw::Line(dash),
        }
    }

    /// A method, the same in every figure: Green–Kubo blue circles, MSD orange squares,
    /// drag green triangles.
    pub fn method(m: Method) -> Style {
        let (i, marker) = match m {
            Method::GreenKubo => (0, Marker::Circle),
            Method::Msd => (1, Marker::Square),
            Method::Drag => (2, Marker::TriangleUp),
        };
        Style {
            colour: PALETTE[i],
            draw: Draw::Markers(marker),
        }
    }

    /// Theory curve `k` of a panel: black, solid, dashed, dotted, dash-dotted.
    pub fn theory(k: usize) -> Style {
        const DASHES: [Dash; 4] = [Dash::Solid, Dash::Dashed, Dash::Dotted, Dash::DashDot];
        Style {
            colour: BLACK,
            draw: Draw::Line(DASHES[k % DASHES.len()]),
        }
    }
}

/// A series: label, points, optional standard errors, style.
#[derive(Clone, Debug)]
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// The standard error of each point (drawn as a vertical bar), or empty.
    pub errors: Vec<f64>,
    pub style: Style,
    /// Horizontal shift in pixels, to keep the error bars of several methods at one x apart.
    pub dx: i32,
}

impl Curve {
    /// Markers or a line, as the style says, without error bars.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, style: Style) -> Curve {
        Curve {
            label: label.into(),
            points,
            errors: Vec::new(),
            style,
            dx: 0,
        }
    }

    /// Points with standard errors: (x, y, error); a non-finite or zero error draws no bar.
    pub fn with_errors(
        label: impl Into<String>,
        points: &[(f64, f64, f64)],
        style: Style,
    ) -> Curve {
        Curve {
            label: label.into(),
            points: points.iter().map(|&(x, y, _)| (x, y)).collect(),
            errors: points.iter().map(|&(_, _, e)| e).collect(),
            style,
            dx: 0,
        }
    }

    /// The same curve shifted by `dx` pixels.
    pub fn shifted(mut self, dx: i32) -> Curve {
        self.dx = dx;
        self
    }

    fn is_line(&self) -> bool {
        matches!(self.style.draw, Draw::Line(_))
    }

    fn error(&self, k: usize) -> f64 {
        self.errors
            .get(k)
            .copied()
            .filter(|e| e.is_finite() && *e > 0.0)
            .unwrap_or(0.0)
    }
}

/// An axis' scale.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    Linear,
    Log,
    /// Logarithmic for x > 0, with x = 0 at a marked position left of the decades (the axis
    /// is broken between them): γ = 0 beside γ = 0.5 … 20.
    LogWithZero,
}

/// One panel: axes, curves, and the name of the plotted quantity for the legend line of
/// negative values on a logarithmic value axis (`|C_v| where C_v < 0`).
#[derive(Clone, Debug)]
pub struct Panel {
    pub subtitle: String,
    pub xlab: String,
    pub ylab: String,
    pub x_scale: Scale,
    pub y_scale: Scale,
    pub curves: Vec<Curve>,
    pub quantity: String,
}

impl Panel {
    /// A panel without subtitle, with `y` as the quantity's name.
    pub fn new(
        xlab: impl Into<String>,
        ylab: impl Into<String>,
        scales: (Scale, Scale),
        curves: Vec<Curve>,
    ) -> Panel {
        Panel {
            subtitle: String::new(),
            xlab: xlab.into(),
            ylab: ylab.into(),
            x_scale: scales.0,
            y_scale: scales.1,
            curves,
            quantity: "y".into(),
        }
    }
}

/// A figure: a title and panels stacked vertically.
#[derive(Clone, Debug)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
}

/// The size a figure is drawn for. Lengths are SVG pixels, 1/96 inch in the PDF; font sizes
/// are plotters' (the SVG's `font-size` is 1/1.24 of them, and 1 px is 0.75 pt).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// The figure's width.
    pub width: u32,
    /// Whether the title is drawn (a journal figure's caption holds it instead).
    pub title: bool,
    /// The height of a panel's plot: in a figure of one panel, and of several.
    pub panel_h: (u32, u32),
    /// The legend beside the plot; else below it, across the figure's width.
    pub legend_beside: bool,
    /// Font sizes of the title, a panel's subtitle, the tick labels, the axis names and the
    /// legend (a legend beside the plot shrinks to 11 where its lines are crowded).
    pub fonts: [u32; 5],
    /// Space for the x tick labels and name, and for the y ones.
    pub label_areas: (u32, u32),
    /// The plot's margin, and its right margin (room for the last x tick label).
    pub margin: u32,
    pub margin_right: u32,
    /// Half-size of a marker, and the factor on the pixel shift that keeps the methods' error
    /// bars apart ([`Curve::shifted`]).
    pub marker_r: f64,
    /// The width of lines (theory, fits) and the factor on their dash pattern.
    pub line_w: u32,
    pub dash_scale: f64,
    /// Characters per legend line, and per line of a subtitle the layout wraps (the column's:
    /// the width over 0.62 em per character, wider than DejaVu Sans' average).
    pub legend_chars: usize,
    pub caption_chars: usize,
    /// PNG pixels per SVG pixel.
    pub png_scale: f32,
}

/// For the screen and for slides: 1200 px wide (12.5 in in the PDF; the PNG 2400 px, 8 in at
/// 300 dpi), the title drawn, the legend beside the plot.
pub const WIDE: Layout = Layout {
    width: 1200,
    title: true,
    panel_h: (560, 440),
    legend_beside: true,
    fonts: [20, 17, 15, 17, 14],
    label_areas: (52, 86),
    margin: 12,
    margin_right: 18,
    marker_r: 4.5,
    line_w: 2,
    dash_scale: 1.0,
    legend_chars: LEGEND_CHARS,
    caption_chars: usize::MAX,
    png_scale: crate::render::PNG_SCALE as f32,
};

/// For a journal column: 3.375 in wide (324 px; the PDF page is that size, so it prints at
/// 100 %), no title, the legend below the plot. Tick labels 7.3 pt, axis names 7.9 pt, legend
/// 6.7 pt at that size; the PNG has 300 dpi.
pub const COLUMN: Layout = Layout {
    width: 324,
    title: false,
    panel_h: (236, 196),
    legend_beside: false,
    fonts: [13, 13, 12, 13, 11],
    label_areas: (34, 62),
    margin: 5,
    margin_right: 14,
    marker_r: 3.0,
    line_w: 1,
    dash_scale: 0.6,
    legend_chars: 52,
    caption_chars: 48,
    png_scale: 300.0 / 96.0,
};

/// Width of a figure in SVG pixels at the wide layout (the PNG has
/// [`crate::render::PNG_SCALE`] times as many).
pub const WIDTH: u32 = WIDE.width;

/// The file a figure's column version is written to beside `path`: `NAME-column.svg`.
pub fn column_path(path: &Path) -> std::path::PathBuf {
    let stem = path
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    path.with_file_name(format!("{stem}-column.svg"))
}

/// Writes `fig` to `path` (ending in `.svg`) and as PNG and PDF with the same stem, in the wide
/// layout, and the same three files in the column layout as `NAME-column.*` ([`COLUMN`]).
///
/// # Errors
/// A file cannot be written or the figure cannot be drawn.
pub fn write(path: &Path, fig: &Figure) -> Result<(), String> {
    for (layout, p) in [(WIDE, path.to_path_buf()), (COLUMN, column_path(path))] {
        let svg = svg_in(fig, &layout)
            .map_err(|e| format!("{}: cannot draw figure: {e}", p.display()))?;
        crate::render::write_all(&p, &svg, layout.png_scale)?;
    }
    Ok(())
}

/// The SVG text of a figure in the wide layout.
///
/// # Errors
/// plotters fails to draw (it does not on a string backend).
pub fn svg(fig: &Figure) -> Result<String, String> {
    svg_in(fig, &WIDE)
}

/// The height of the title's strip.
fn title_h(l: &Layout) -> u32 {
    if l.title {
        40
    } else {
        6
    }
}

/// The SVG text of a figure in `layout`.
///
/// # Errors
/// plotters fails to draw (it does not on a string backend).
pub fn svg_in(fig: &Figure, layout: &Layout) -> Result<String, String> {
    let l = layout;
    let n = fig.panels.len().max(1);
    let plot_h = if n == 1 { l.panel_h.0 } else { l.panel_h.1 };
    // Each panel's height: its plot, and below it its legend when the legend is not beside.
    let heights: Vec<u32> = if fig.panels.is_empty() {
        vec![plot_h]
    } else {
        fig.panels
            .iter()
            .map(|p| {
                plot_h
                    + if l.legend_beside {
                        0
                    } else {
                        legend_below_h(p, l)
                    }
            })
            .collect()
    };
    let height = title_h(l) + heights.iter().sum::<u32>();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (l.width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(drawing_error)?;
        if l.title {
            root.draw(&Text::new(
                fig.title.clone(),
                (l.width as i32 / 2, 12),
                ("sans-serif", l.fonts[0])
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(drawing_error)?;
        }
        let (_, mut body) = root.split_vertically(title_h(l));
        // One legend width for all panels, so that their plots line up.
        let lw = if l.legend_beside {
            fig.panels
                .iter()
                .map(|p| {
                    let labels: Vec<&str> = p.curves.iter().map(|c| c.label.as_str()).collect();
                    legend_width(&labels)
                })
                .max()
                .unwrap_or(150)
        } else {
            0
        };
        for (panel, h) in fig.panels.iter().zip(&heights) {
            let (area, rest) = body.split_vertically(*h);
            draw_panel(&root, &area, panel, lw, l, plot_h)?;
            body = rest;
        }
        root.present().map_err(drawing_error)?;
    }
    Ok(out)
}

fn drawing_error<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

// ---------------------------------------------------------------------------------------
// Ticks

/// A number for a legend: three significant digits, no trailing zeros (25, 0.5, 1.23).
pub fn number(x: f64) -> String {
    let s = crate::report::significant(x, 3);
    if s.contains('.') && !s.contains(['e', 'E']) {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A "nice" tick spacing (1, 2 or 5 × 10ⁿ) giving at most `max` intervals over `span`.
pub fn nice_step(span: f64, max: usize) -> f64 {
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / max.max(1) as f64;
    let p = 10f64.powf((raw.log10() + 1e-9).floor());
    for m in [1.0, 2.0, 5.0, 10.0] {
        if m * p >= raw * (1.0 - 1e-9) {
            return m * p;
        }
    }
    10.0 * p
}

/// The ticks k·step in [lo, hi] and their labels, all with the digits the spacing needs:
/// 0 … 0.3 by 0.1 gives 0.0, 0.1, 0.2, 0.3. Beyond 10⁵ or below 10⁻⁴ the labels are
/// a×10ⁿ with one n for the axis.
pub fn linear_ticks(lo: f64, hi: f64, step: f64) -> Vec<(f64, String)> {
    if !(lo.is_finite() && hi.is_finite() && step.is_finite() && step > 0.0 && hi >= lo) {
        return Vec::new();
    }
    let k0 = (lo / step - 1e-9).ceil() as i64;
    let k1 = (hi / step + 1e-9).floor() as i64;
    if k1 < k0 || k1 - k0 > 1000 {
        return Vec::new();
    }
    let values: Vec<f64> = (k0..=k1).map(|k| k as f64 * step).collect();
    let biggest = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let exponent = if biggest >= 1e5 || step < 1e-4 {
        biggest.max(step).log10().floor() as i32
    } else {
        0
    };
    let scale = 10f64.powi(exponent);
    let decimals = (-(step / scale).log10().floor()).max(0.0) as usize;
    values
        .into_iter()
        .map(|v| {
            let m = v / scale;
            let mut s = format!("{m:.decimals$}");
            if s.trim_start_matches('-')
                .chars()
                .all(|c| c == '0' || c == '.')
            {
                s = format!("{:.decimals$}", 0.0);
            }
            let s = s.replace('-', "−");
            let label = if exponent != 0 && v != 0.0 {
                format!("{s}×10{}", superscript(exponent))
            } else {
                s
            };
            (v, label)
        })
        .collect()
}

fn superscript(n: i32) -> String {
    n.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

/// A positive value in plain decimals with its own significant digit (0.05, 2, 500).
fn plain(v: f64) -> String {
    let decimals = (-(v.log10().floor())).max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// Major ticks with labels and minor ticks of a logarithmic axis over [lo, hi] (lo > 0):
/// the decades (every other one beyond seven), or 1, 2, 5 × 10ⁿ on a short axis. Decades are
/// written 0.001 … 10000, or 10ⁿ throughout when one of them is outside that.
pub fn log_ticks(lo: f64, hi: f64) -> (Vec<(f64, String)>, Vec<f64>) {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return (Vec::new(), Vec::new());
    }
    let (a, b) = (
        (lo.log10() - 1e-9).ceil() as i32,
        (hi.log10() + 1e-9).floor() as i32,
    );
    let decades: Vec<i32> = (a..=b).collect();
    if decades.len() >= 2 {
        let stride = decades.len().div_ceil(7);
        let shown: Vec<i32> = decades.iter().copied().step_by(stride).collect();
        let plain_ok = shown.iter().all(|k| (-3..=4).contains(k));
        let major = shown
            .iter()
            .map(|&k| {
                let v = 10f64.powi(k);
                let label = if plain_ok {
                    plain(v)
                } else {
                    format!("10{}", superscript(k))
                };
                (v, label)
            })
            .collect();
        let minor = if stride == 1 {
            (a - 1..=b)
                .flat_map(|k| (2..=9).map(move |m| m as f64 * 10f64.powi(k)))
                .filter(|v| *v >= lo && *v <= hi)
                .collect()
        } else {
            Vec::new()
        };
        return (major, minor);
    }
    let mut major: Vec<(f64, String)> = (a - 1..=b)
        .flat_map(|k| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(k)))
        .filter(|v| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9))
        .map(|v| (v, plain(v)))
        .collect();
    if major.len() < 2 {
        major = linear_ticks(lo, hi, nice_step(hi - lo, 4))
            .into_iter()
            .filter(|(v, _)| *v > 0.0)
            .collect();
    }
    (major, Vec::new())
}

// ---------------------------------------------------------------------------------------
// The coordinate of one axis, as plotters sees it.

#[derive(Clone, Debug)]
struct Coord {
    scale: Scale,
    /// Limits in the axis' own unit u (x, log10 x, or for x = 0 on LogWithZero `zero_u`).
    lo: f64,
    hi: f64,
    zero_u: f64,
    /// Where LogWithZero's axis is broken (in u).
    break_u: f64,
    major: Vec<(f64, String)>,
    minor: Vec<f64>,
}

impl Coord {
    /// The axis over the values `v` (with their error bars for linear axes: `extra`).
    fn new(scale: Scale, values: &[f64]) -> Coord {
        let finite = values.iter().copied().filter(|v| v.is_finite());
        let (mut lo, mut hi) = match scale {
            Scale::Linear => finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            }),
            _ => finite
                .filter(|v| *v > 0.0)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                }),
        };
        let none = !lo.is_finite();
        match scale {
            Scale::Linear => {
                if none {
                    (lo, hi) = (0.0, 1.0);
                }
                if hi - lo <= 1e-12 * lo.abs().max(1e-300) {
                    let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
                    (lo, hi) = (lo - d, hi + d);
                }
                let pad = 0.05 * (hi - lo);
                let (lo, hi) = (lo - pad, hi + pad);
                let major = linear_ticks(lo, hi, nice_step(hi - lo, 7));
                Coord {
                    scale,
                    lo,
                    hi,
                    zero_u: lo,
                    break_u: lo,
                    major,
                    minor: Vec::new(),
                }
            }
            Scale::Log | Scale::LogWithZero => {
                if none {
                    (lo, hi) = (1.0, 10.0);
                }
                if hi <= lo * 1.0001 {
                    (lo, hi) = (lo / 2.0, hi * 2.0);
                }
                let (ul, uh) = (lo.log10(), hi.log10());
                let pad = 0.06 * (uh - ul).max(0.5);
                let (ul, uh) = (ul - pad, uh + pad);
                let (mut major, minor) = log_ticks(10f64.powf(ul), 10f64.powf(uh));
                let (mut lo_u, mut zero_u, mut break_u) = (ul, ul, ul);
                if scale == Scale::LogWithZero {
                    let span = uh - ul;
                    zero_u = ul - 0.14 * span;
                    break_u = ul - 0.05 * span;
                    lo_u = zero_u - 0.06 * span;
                    major.insert(0, (0.0, "0".into()));
                }
                Coord {
                    scale,
                    lo: lo_u,
                    hi: uh,
                    zero_u,
                    break_u,
                    major,
                    minor,
                }
            }
        }
    }

    /// The axis unit of value `v`, or None where the axis cannot show it.
    fn u(&self, v: f64) -> Option<f64> {
        if !v.is_finite() {
            return None;
        }
        match self.scale {
            Scale::Linear => Some(v),
            Scale::Log => (v > 0.0).then(|| v.log10()),
            Scale::LogWithZero => {
                if v > 0.0 {
                    Some(v.log10())
                } else if v == 0.0 {
                    Some(self.zero_u)
                } else {
                    None
                }
            }
        }
    }

    /// Fraction along the axis of unit `u`.
    fn frac(&self, u: f64) -> f64 {
        (u - self.lo) / (self.hi - self.lo)
    }

    fn value_of(&self, u: f64) -> f64 {
        match self.scale {
            Scale::Linear => u,
            _ => 10f64.powf(u),
        }
    }
}

impl Ranged for Coord {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = self.u(*v).map_or(0.0, |u| self.frac(u));
        limit.0 + (f * (limit.1 - limit.0) as f64).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.iter().map(|m| m.0).collect()
        }
    }

    fn range(&self) -> Range<f64> {
        let lo = if self.scale == Scale::LogWithZero {
            0.0
        } else {
            self.value_of(self.lo)
        };
        lo..self.value_of(self.hi)
    }
}

impl ValueFormatter<f64> for Coord {
    fn format_ext(&self, v: &f64) -> String {
        self.major
            .iter()
            .find(|(m, _)| (m - v).abs() <= 1e-9 * m.abs().max(1e-300))
            .map(|(_, l)| l.clone())
            .unwrap_or_default()
    }
}

// ---------------------------------------------------------------------------------------
// Drawing

type Root<'a> = DrawingArea<SVGBackend<'a>, Shift>;

/// The legend's width for these labels, in pixels.
fn legend_width(labels: &[&str]) -> u32 {
    let chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    (56 + (chars.min(LEGEND_CHARS) as f64 * 7.6) as u32).clamp(150, 490)
}

/// Whether the panel shows a point as |y| with an open marker, so that its legend has the
/// line for it: a negative value on a log value axis at an x the x axis shows.
fn has_negatives(panel: &Panel, cx: &Coord) -> bool {
    panel.curves.iter().any(|c| {
        c.points
            .iter()
            .any(|&(x, y)| flipped(c, panel.y_scale, y) && cx.u(x).is_some())
    })
}

/// The x axis of a panel, from its data (on a log axis only the markers count, so that
/// theory lines do not stretch it).
fn x_coord(panel: &Panel) -> Coord {
    let xs: Vec<f64> = panel
        .curves
        .iter()
        .filter(|c| panel.x_scale == Scale::Linear || !c.is_line())
        .flat_map(|c| c.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|&(x, _)| x)
        .collect();
    Coord::new(panel.x_scale, &xs)
}

/// Whether a point of `c` is drawn as |y| with an open marker (negative on a log value axis).
fn flipped(c: &Curve, y_scale: Scale, y: f64) -> bool {
    y_scale != Scale::Linear && !c.is_line() && y < 0.0
}

fn draw_panel(
    root: &Root,
    area: &Root,
    panel: &Panel,
    lw: u32,
    l: &Layout,
    plot_h: u32,
) -> Result<(), String> {
    // Axis ranges: on a linear axis every curve counts (with its error bars); on a log axis
    // only the data (markers), so that theory lines do not stretch the range.
    let data = |c: &&Curve, scale: Scale| scale == Scale::Linear || !c.is_line();
    let mut ys = Vec::new();
    for c in &panel.curves {
        for (k, &(x, y)) in c.points.iter().enumerate() {
            if !(x.is_finite() && y.is_finite()) {
                continue;
            }
            if data(&c, panel.y_scale) {
                let y = if flipped(c, panel.y_scale, y) { -y } else { y };
                let e = c.error(k);
                if panel.y_scale == Scale::Linear {
                    ys.extend([y - e, y + e]);
                } else {
                    ys.push(y);
                }
            }
        }
    }
    // Only the data's x range on log axes bounds the y range.
    let cx = x_coord(panel);
    let cy = Coord::new(panel.y_scale, &ys);
    let negatives = has_negatives(panel, &cx);
    let abs_label = abs_label(panel);
    let (w, _) = area.dim_in_pixel();
    let (plot_area, legend_area) = if l.legend_beside {
        area.split_horizontally(w.saturating_sub(lw) as i32)
    } else {
        area.split_vertically(plot_h)
    };
    let mut builder = ChartBuilder::on(&plot_area);
    // The wide layout's subtitle is plotters' one-line caption; the column's is wrapped to the
    // width and drawn here, and an empty one takes no space.
    let caption_lines = if l.legend_beside {
        builder.caption(panel.subtitle.as_str(), ("sans-serif", l.fonts[1]));
        Vec::new()
    } else if panel.subtitle.is_empty() {
        Vec::new()
    } else {
        wrap(&panel.subtitle, l.caption_chars)
    };
    let caption_h = line_height(l.fonts[1]);
    if !caption_lines.is_empty() {
        let (xr, yr) = plot_area.get_pixel_range();
        for (k, line) in caption_lines.iter().enumerate() {
            root.draw(&Text::new(
                line.clone(),
                ((xr.start + xr.end) / 2, yr.start + 4 + k as i32 * caption_h),
                ("sans-serif", l.fonts[1])
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(drawing_error)?;
        }
    }
    let mut chart = builder
        .margin(l.margin)
        .margin_top(l.margin + (caption_h * caption_lines.len() as i32) as u32)
        .margin_right(l.margin_right)
        .x_label_area_size(l.label_areas.0)
        .y_label_area_size(l.label_areas.1)
        .build_cartesian_2d(cx.clone(), cy.clone())
        .map_err(drawing_error)?;
    let fx = |v: &f64| cx.format_ext(v);
    let fy = |v: &f64| cy.format_ext(v);
    chart
        .configure_mesh()
        .x_desc(panel.xlab.as_str())
        .y_desc(panel.ylab.as_str())
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(("sans-serif", l.fonts[2]))
        .axis_desc_style(("sans-serif", l.fonts[3]))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(240, 240, 240))
        .axis_style(BLACK)
        .draw()
        .map_err(drawing_error)?;
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let px = |x: f64| -> Option<f64> {
        cx.u(x)
            .map(|u| xr.start as f64 + cx.frac(u) * (xr.end - 1 - xr.start) as f64)
    };
    let py = |y: f64| -> Option<f64> {
        cy.u(y)
            .map(|u| (yr.end - 1) as f64 - cy.frac(u) * (yr.end - 1 - yr.start) as f64)
    };
    let inside = |(x, y): (f64, f64)| {
        x >= xr.start as f64 - 0.5
            && x <= xr.end as f64 - 0.5
            && y >= yr.start as f64 - 0.5
            && y <= yr.end as f64 - 0.5
    };
    let clip = Rect {
        x0: xr.start as f64,
        x1: (xr.end - 1) as f64,
        y0: yr.start as f64,
        y1: (yr.end - 1) as f64,
    };
    if panel.x_scale == Scale::LogWithZero {
        // The break between x = 0 and the decades: a gap in the axis with two slashes.
        let xb = xr.start as f64 + cx.frac(cx.break_u) * (xr.end - 1 - xr.start) as f64;
        let yb = (yr.end - 1) as f64;
        let (xb, yb) = (xb.round() as i32, yb.round() as i32);
        root.draw(&Rectangle::new(
            [(xb - 5, yb - 7), (xb + 5, yb + 7)],
            WHITE.filled(),
        ))
        .map_err(drawing_error)?;
        for d in [-4, 3] {
            root.draw(&PathElement::new(
                vec![(xb + d - 3, yb + 7), (xb + d + 3, yb - 7)],
                BLACK.stroke_width(1),
            ))
            .map_err(drawing_error)?;
        }
    }
    // The methods' shift apart, scaled with the markers.
    let shift = |c: &Curve| (c.dx as f64 * l.marker_r / WIDE.marker_r).round();
    // Lines first, markers over them.
    let mut order: Vec<&Curve> = panel.curves.iter().filter(|c| c.is_line()).collect();
    order.extend(panel.curves.iter().filter(|c| !c.is_line()));
    for c in order {
        let colour = c.style.colour;
        match c.style.draw {
            Draw::Line(dash) => {
                // Pieces between points the axes cannot show (y ≤ 0 on a log axis).
                let mut pieces: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                for &(x, y) in &c.points {
                    match (px(x), py(y)) {
                        (Some(a), Some(b)) => pieces.last_mut().unwrap().push((a + shift(c), b)),
                        _ => pieces.push(Vec::new()),
                    }
                }
                for piece in pieces {
                    for seg in dashed(&clip_polyline(&piece, &clip), dash, l.dash_scale) {
                        root.draw(&PathElement::new(seg, colour.stroke_width(l.line_w)))
                            .map_err(drawing_error)?;
                    }
                }
            }
            Draw::Markers(marker) => {
                for (k, &(x, y)) in c.points.iter().enumerate() {
                    let open = flipped(c, panel.y_scale, y);
                    let y = if open { -y } else { y };
                    let (Some(a), Some(b)) = (px(x), py(y)) else {
                        continue;
                    };
                    let a = a + shift(c);
                    if !inside((a, b)) {
                        continue;
                    }
                    let e = c.error(k);
                    if e > 0.0 {
                        let top = py(y + e).unwrap_or(clip.y0).max(clip.y0);
                        let bottom = py(y - e).unwrap_or(clip.y1 + 1.0);
                        let (capped_bottom, bottom) = if bottom > clip.y1 {
                            (false, clip.y1)
                        } else {
                            (true, bottom)
                        };
                        let capped_top = py(y + e).is_some_and(|t| t >= clip.y0);
                        let ai = a.round() as i32;
                        let cap_w = (0.9 * l.marker_r).round() as i32;
                        let style = colour.stroke_width(1);
                        root.draw(&PathElement::new(
                            vec![(ai, top.round() as i32), (ai, bottom.round() as i32)],
                            style,
                        ))
                        .map_err(drawing_error)?;
                        for (cap, yy) in [(capped_top, top), (capped_bottom, bottom)] {
                            if cap {
                                let yy = yy.round() as i32;
                                root.draw(&PathElement::new(
                                    vec![(ai - cap_w, yy), (ai + cap_w, yy)],
                                    style,
                                ))
                                .map_err(drawing_error)?;
                            }
                        }
                    }
                    draw_marker(root, (a, b), marker, colour, !open, l.marker_r)?;
                }
            }
        }
    }
    draw_legend(
        root,
        &legend_area,
        panel,
        negatives.then_some(abs_label.as_str()),
        l,
    )?;
    Ok(())
}

struct Rect {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

/// A polyline clipped to the rectangle: the visible pieces (Liang–Barsky on each segment).
fn clip_polyline(pts: &[(f64, f64)], r: &Rect) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for w in pts.windows(2) {
        let (p, q) = (w[0], w[1]);
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut visible = true;
        for (pp, qq) in [
            (-dx, p.0 - r.x0),
            (dx, r.x1 - p.0),
            (-dy, p.1 - r.y0),
            (dy, r.y1 - p.1),
        ] {
            if pp == 0.0 {
                if qq < 0.0 {
                    visible = false;
                }
            } else {
                let t = qq / pp;
                if pp < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
            }
        }
        if !visible || t0 > t1 {
            if current.len() >= 2 {
                out.push(std::mem::take(&mut current));
            }
            current.clear();
            continue;
        }
        let a = (p.0 + t0 * dx, p.1 + t0 * dy);
        let b = (p.0 + t1 * dx, p.1 + t1 * dy);
        if current.is_empty() {
            current.push(a);
        }
        current.push(b);
        if t1 < 1.0 {
            out.push(std::mem::take(&mut current));
        }
    }
    if current.len() >= 2 {
        out.push(current);
    }
    out
}

/// The drawn pieces of clipped polylines in a dash pattern, in whole pixels.
/// The pattern's lengths are multiplied by `scale`.
fn dashed(pieces: &[Vec<(f64, f64)>], dash: Dash, scale: f64) -> Vec<Vec<(i32, i32)>> {
    let base: &[f64] = match dash {
        Dash::Solid => &[],
        Dash::Dashed => &[10.0, 6.0],
        Dash::Dotted => &[2.5, 4.0],
        Dash::DashDot => &[10.0, 4.0, 2.5, 4.0],
    };
    let pattern: Vec<f64> = base.iter().map(|x| x * scale).collect();
    let round = |p: (f64, f64)| (p.0.round() as i32, p.1.round() as i32);
    if pattern.is_empty() {
        return pieces
            .iter()
            .map(|p| p.iter().copied().map(round).collect())
            .collect();
    }
    let mut out = Vec::new();
    for piece in pieces {
        let (mut k, mut left, mut on) = (0usize, pattern[0], true);
        let mut current = vec![piece[0]];
        for w in piece.windows(2) {
            let (mut p, q) = (w[0], w[1]);
            let mut len = ((q.0 - p.0).powi(2) + (q.1 - p.1).powi(2)).sqrt();
            while len > 0.0 {
                let step = left.min(len);
                let t = step / len;
                let next = (p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1));
                if on {
                    current.push(next);
                }
                len -= step;
                left -= step;
                p = next;
                if left <= 1e-9 {
                    if on && current.len() >= 2 {
                        out.push(current.iter().copied().map(round).collect());
                    }
                    current = vec![p];
                    k = (k + 1) % pattern.len();
                    left = pattern[k];
                    on = !on;
                }
            }
        }
        if on && current.len() >= 2 {
            out.push(current.iter().copied().map(round).collect());
        }
    }
    out
}

/// The outline of a marker of half-size `r` about the origin.
fn outline(marker: Marker, r: f64) -> Vec<(f64, f64)> {
    let poly = |angles: &[f64], radius: f64| -> Vec<(f64, f64)> {
        angles
            .iter()
            .map(|a| {
                let a = a.to_radians();
                (radius * a.cos(), -radius * a.sin())
            })
            .collect()
    };
    match marker {
        // Drawn as an SVG circle, not a polygon.
        Marker::Circle => Vec::new(),
        Marker::Square => {
            let s = 0.85 * r;
            vec![(-s, -s), (s, -s), (s, s), (-s, s)]
        }
        Marker::TriangleUp => poly(&[90.0, 210.0, 330.0], 1.2 * r),
        Marker::TriangleDown => poly(&[270.0, 30.0, 150.0], 1.2 * r),
        Marker::TriangleLeft => poly(&[180.0, 300.0, 60.0], 1.2 * r),
        Marker::TriangleRight => poly(&[0.0, 120.0, 240.0], 1.2 * r),
        Marker::Diamond => poly(&[90.0, 180.0, 270.0, 0.0], 1.15 * r),
        Marker::Cross => {
            let (a, b) = (1.05 * r, 0.35 * r);
            vec![
                (-a, -a + b),
                (-a + b, -a),
                (0.0, -b),
                (a - b, -a),
                (a, -a + b),
                (b, 0.0),
                (a, a - b),
                (a - b, a),
                (0.0, b),
                (-a + b, a),
                (-a, a - b),
                (-b, 0.0),
            ]
        }
    }
}

fn draw_marker(
    root: &Root,
    at: (f64, f64),
    marker: Marker,
    colour: RGBColor,
    filled: bool,
    r: f64,
) -> Result<(), String> {
    let stroke = if r >= 4.0 { 2 } else { 1 };
    let c = (at.0.round() as i32, at.1.round() as i32);
    if marker == Marker::Circle {
        let style = if filled {
            colour.filled()
        } else {
            colour.stroke_width(stroke)
        };
        return root
            .draw(&Circle::new(c, r.round() as i32, style))
            .map_err(drawing_error);
    }
    let pts: Vec<(i32, i32)> = outline(marker, r)
        .into_iter()
        .map(|(x, y)| ((at.0 + x).round() as i32, (at.1 + y).round() as i32))
        .collect();
    if filled {
        root.draw(&Polygon::new(pts, colour.filled()))
            .map_err(drawing_error)
    } else {
        let mut closed = pts.clone();
        closed.push(pts[0]);
        root.draw(&PathElement::new(closed, colour.stroke_width(stroke)))
            .map_err(drawing_error)
    }
}

/// `label` broken at spaces into lines of at most `max` characters, after a comma or colon
/// where the line has one (a longer word stands alone on its line).
fn wrap(label: &str, max: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut words: Vec<&str> = Vec::new();
    let width = |w: &[&str]| w.iter().map(|x| x.chars().count() + 1).sum::<usize>();
    for word in label.split(' ') {
        // Break after the last comma or colon of the line, else here; what is left after a
        // comma is measured again with the new word.
        while !words.is_empty() && width(&words) + word.chars().count() > max {
            let cut = words
                .iter()
                .rposition(|w| w.ends_with(',') || w.ends_with(':'))
                .map_or(words.len(), |k| k + 1);
            lines.push(words[..cut].join(" "));
            words.drain(..cut);
        }
        words.push(word);
    }
    lines.push(words.join(" "));
    lines
}

/// Characters per legend line.
const LEGEND_CHARS: usize = 56;

/// The legend's entries: data first, then theory and fits, each in the order given; a curve
/// without a finite point, and a repeat of an entry (the same theory for several groups), are
/// left out.
fn legend_entries(panel: &Panel) -> Vec<&Curve> {
    let mut entries: Vec<&Curve> = Vec::new();
    for c in &panel.curves {
        let drawn = c
            .points
            .iter()
            .any(|&(x, y)| x.is_finite() && y.is_finite());
        let repeat = entries
            .iter()
            .any(|e| e.label == c.label && e.style == c.style);
        if drawn && !c.label.is_empty() && !repeat {
            entries.push(c);
        }
    }
    entries.sort_by_key(|c| c.is_line());
    entries
}

/// The legend line for values drawn as |y| with open markers.
fn abs_label(panel: &Panel) -> String {
    format!("open: |{q}| where {q} < 0", q = panel.quantity)
}

/// The legend's lines: each entry's label wrapped, then the |y| line if there is one.
fn legend_lines(entries: &[&Curve], abs_label: Option<&str>, chars: usize) -> Vec<Vec<String>> {
    entries
        .iter()
        .map(|c| c.label.as_str())
        .chain(abs_label)
        .map(|s| wrap(s, chars))
        .collect()
}

/// The line height (px) of text in plotters' font size `font`.
fn line_height(font: u32) -> i32 {
    (font as f64 / 1.24 * 1.25).round() as i32
}

/// A legend below the plot: its line height and the gap between entries (px).
fn below_lines(l: &Layout) -> (i32, i32) {
    let line_h = line_height(l.fonts[4]);
    (line_h, (line_h / 4).max(2))
}

/// The height of a legend below the plot (px): the lines [`draw_legend`] draws there.
fn legend_below_h(panel: &Panel, l: &Layout) -> u32 {
    let abs = has_negatives(panel, &x_coord(panel)).then(|| abs_label(panel));
    let wrapped = legend_lines(&legend_entries(panel), abs.as_deref(), l.legend_chars);
    let n_lines: usize = wrapped.iter().map(Vec::len).sum();
    if n_lines == 0 {
        return 0;
    }
    let (line_h, gap) = below_lines(l);
    (line_h * n_lines as i32 + gap * wrapped.len() as i32 + 12) as u32
}

fn draw_legend(
    root: &Root,
    area: &Root,
    panel: &Panel,
    abs_label: Option<&str>,
    l: &Layout,
) -> Result<(), String> {
    let entries = legend_entries(panel);
    let wrapped = legend_lines(&entries, abs_label, l.legend_chars);
    let n_lines: usize = wrapped.iter().map(Vec::len).sum();
    if n_lines == 0 {
        return Ok(());
    }
    let ((x0, y0), (x1, y1)) = {
        let (xr, yr) = area.get_pixel_range();
        ((xr.start, yr.start), (xr.end, yr.end))
    };
    let r = l.marker_r;
    // Beside the plot: lines and a third of a line between entries fill at most the panel's
    // height. Below it: the legend's font at its own line height, across the width.
    let (x0, x1, top, line_h, gap, font) = if l.legend_beside {
        let top = y0 + 20 + if panel.subtitle.is_empty() { 0 } else { 24 };
        let units = 3 * n_lines as i32 + wrapped.len() as i32;
        let line_h = (3 * (y1 - top - 24) / units.max(1)).clamp(11, 18);
        let font = if line_h < 15 { 11 } else { l.fonts[4] };
        (x0, x1 - 8, top, line_h, line_h / 3, font)
    } else {
        let (line_h, gap) = below_lines(l);
        (
            x0 + l.margin as i32,
            x1 - l.margin as i32,
            y0 + 2,
            line_h,
            gap,
            l.fonts[4],
        )
    };
    let box_h = line_h * n_lines as i32 + gap * wrapped.len() as i32 + 8;
    root.draw(&Rectangle::new(
        [(x0, top), (x1, top + box_h)],
        RGBColor(150, 150, 150).stroke_width(1),
    ))
    .map_err(drawing_error)?;
    // The symbol's column: 40 px beside the plot, scaled with the markers below it.
    let (xm, xt) = if l.legend_beside {
        (x0 + 20, x0 + 40)
    } else {
        let k = r / WIDE.marker_r;
        (
            x0 + (20.0 * k).round() as i32,
            x0 + (40.0 * k).round() as i32,
        )
    };
    let half_seg = (13.0 * r / WIDE.marker_r).round();
    let bar = (7.0 * r / WIDE.marker_r).round() as i32;
    let cap = (0.9 * r).round() as i32;
    let text = |s: &str, y: i32| {
        Text::new(
            s.to_string(),
            (xt, y),
            ("sans-serif", font)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        )
    };
    let mut y_line = top + 4 + gap / 2 + line_h / 2;
    for (i, lines) in wrapped.iter().enumerate() {
        let y = y_line;
        match entries
            .get(i)
            .map(|c| (c.style.draw, c.style.colour, &c.errors))
        {
            Some((Draw::Line(dash), colour, _)) => {
                let seg = vec![vec![
                    (xm as f64 - half_seg, y as f64),
                    (xm as f64 + half_seg, y as f64),
                ]];
                for s in dashed(&seg, dash, l.dash_scale) {
                    root.draw(&PathElement::new(s, colour.stroke_width(l.line_w)))
                        .map_err(drawing_error)?;
                }
            }
            Some((Draw::Markers(m), colour, errors)) => {
                if errors.iter().any(|e| e.is_finite() && *e > 0.0) {
                    let st = colour.stroke_width(1);
                    root.draw(&PathElement::new(vec![(xm, y - bar), (xm, y + bar)], st))
                        .map_err(drawing_error)?;
                    for yy in [y - bar, y + bar] {
                        root.draw(&PathElement::new(vec![(xm - cap, yy), (xm + cap, yy)], st))
                            .map_err(drawing_error)?;
                    }
                }
                draw_marker(root, (xm as f64, y as f64), m, colour, true, r)?;
            }
            // The line for |y| of negative values: an open circle.
            None => draw_marker(root, (xm as f64, y as f64), Marker::Circle, BLACK, false, r)?,
        }
        for (k, line) in lines.iter().enumerate() {
            root.draw(&text(line, y + k as i32 * line_h))
                .map_err(drawing_error)?;
        }
        y_line += line_h * lines.len() as i32 + gap;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(t: &[(f64, String)]) -> Vec<&str> {
        t.iter().map(|(_, l)| l.as_str()).collect()
    }

    fn distinct(l: &[&str]) -> bool {
        let mut v = l.to_vec();
        v.sort_unstable();
        v.dedup();
        v.len() == l.len()
    }

    #[test]
    fn tick_labels_take_their_digits_from_the_spacing() {
        assert_eq!(
            labels(&linear_ticks(0.0, 0.3, 0.1)),
            ["0.0", "0.1", "0.2", "0.3"]
        );
        assert_eq!(
            labels(&linear_ticks(-0.05, 0.25, 0.05)),
            ["−0.05", "0.00", "0.05", "0.10", "0.15", "0.20", "0.25"]
        );
        assert_eq!(
            labels(&linear_ticks(0.0, 20.0, 5.0)),
            ["0", "5", "10", "15", "20"]
        );
        assert_eq!(
            labels(&linear_ticks(0.0035, 0.0125, nice_step(0.009, 7))),
            ["0.004", "0.006", "0.008", "0.010", "0.012"]
        );
        assert_eq!(
            labels(&linear_ticks(0.0, 3e-5, 1e-5)),
            ["0", "1×10⁻⁵", "2×10⁻⁵", "3×10⁻⁵"]
        );
        assert_eq!(nice_step(0.3, 3), 0.1);
        assert_eq!(nice_step(17.0, 7), 5.0);
        // No range gives two equal labels.
        for (lo, hi) in [
            (0.0, 1.0),
            (0.9, 1.1),
            (0.999, 1.001),
            (-3.0, 1e6),
            (1e-7, 2e-7),
            (0.0041, 0.0148),
            (1.0, 1.0 + 1e-6),
        ] {
            for max in [3, 5, 7, 10] {
                let t = linear_ticks(lo, hi, nice_step(hi - lo, max));
                assert!(t.len() >= 2, "{lo}..{hi}: {t:?}");
                assert!(distinct(&labels(&t)), "{lo}..{hi} by {max}: {t:?}");
            }
        }
        let (major, minor) = log_ticks(0.045, 550.0);
        assert_eq!(labels(&major), ["0.1", "1", "10", "100"]);
        // 0.05 … 0.09, then 2 … 9 in three decades, then 200 … 500.
        assert_eq!(minor.len(), 5 + 8 * 3 + 4);
        let (major, _) = log_ticks(2e-6, 3.0);
        assert_eq!(
            labels(&major),
            ["10⁻⁵", "10⁻⁴", "10⁻³", "10⁻²", "10⁻¹", "10⁰"]
        );
        let (major, _) = log_ticks(0.3, 2.5);
        assert_eq!(labels(&major), ["0.5", "1", "2"]);
        for (lo, hi) in [(1.1, 1.3), (1e-30, 1e30), (0.02, 0.07), (3.0, 3.5)] {
            let (major, _) = log_ticks(lo, hi);
            assert!(
                major.len() >= 2 && distinct(&labels(&major)),
                "{lo}..{hi}: {major:?}"
            );
            assert!(major
                .iter()
                .all(|(v, _)| *v >= lo * 0.999 && *v <= hi * 1.001));
        }
        // Bad ranges give no ticks rather than a panic.
        assert!(linear_ticks(f64::NAN, 1.0, 0.1).is_empty());
        assert!(linear_ticks(0.0, 1.0, 0.0).is_empty());
        assert!(log_ticks(-1.0, 1.0).0.is_empty());
    }

    #[test]
    fn series_styles_differ_in_colour_for_ten_and_in_colour_and_marker_for_forty() {
        for n in [8, 10] {
            let mut c: Vec<RGBColor> = (0..n).map(|i| Style::series(i).colour).collect();
            c.sort_by_key(|c| (c.0, c.1, c.2));
            c.dedup();
            assert_eq!(c.len(), n, "{n} series need {n} colours");
        }
        assert!((0..10).all(|i| Style::series(i).colour != BLACK));
        let pairs: Vec<(RGBColor, Draw)> = (0..40)
            .map(|i| (Style::series(i).colour, Style::series(i).draw))
            .collect();
        for i in 0..40 {
            for j in 0..i {
                assert_ne!(pairs[i], pairs[j], "series {i} and {j}");
            }
        }
        let methods: Vec<Style> = Method::ALL.iter().map(|&m| Style::method(m)).collect();
        assert!(methods[0] != methods[1] && methods[1] != methods[2] && methods[0] != methods[2]);
    }

    fn figure(curves: Vec<Curve>, scales: (Scale, Scale)) -> Figure {
        let mut p = Panel::new("t / τ", "C(t)", scales, curves);
        p.quantity = "C_v".into();
        Figure {
            title: "test".into(),
            panels: vec![p],
        }
    }

    #[test]
    fn negative_values_on_a_log_axis_are_drawn_as_their_magnitude_with_open_markers() {
        let pts: Vec<(f64, f64)> = (1..40)
            .map(|k| {
                let t = k as f64;
                (t, (-t / 5.0).exp() * if k % 7 == 0 { -1.0 } else { 1.0 })
            })
            .collect();
        let negative = pts.iter().filter(|p| p.1 < 0.0).count();
        assert_eq!(negative, 5);
        let open_circles = |svg: &str| {
            svg.split("<circle")
                .skip(1)
                .filter(|e| e.split('>').next().unwrap().contains("fill=\"none\""))
                .count()
        };
        let c = Curve::new("run", pts.clone(), Style::series(0));
        let log = svg(&figure(vec![c.clone()], (Scale::Log, Scale::Log))).unwrap();
        assert!(
            log.contains("open: |C_v| where C_v &lt; 0"),
            "no legend line for |C|"
        );
        // One open circle per negative point and one in the legend.
        assert_eq!(open_circles(&log), negative + 1);
        // On a linear axis the values are drawn as they are: no open markers, no |C| line.
        let lin = svg(&figure(vec![c], (Scale::Log, Scale::Linear))).unwrap();
        assert!(!lin.contains("|C_v|"));
        assert_eq!(open_circles(&lin), 0);
    }

    #[test]
    fn a_figure_without_data_or_with_bad_values_draws_without_panicking() {
        for pts in [
            vec![],
            vec![(f64::NAN, 1.0), (1.0, f64::INFINITY)],
            vec![(0.0, 0.0)],
            vec![(-1.0, -1.0), (1.0, 1.0)],
            vec![(1.0, 5.0), (1.0, 5.0)],
        ] {
            for scales in [
                (Scale::Linear, Scale::Linear),
                (Scale::Log, Scale::Log),
                (Scale::LogWithZero, Scale::Linear),
            ] {
                let c = Curve::with_errors(
                    "x",
                    &pts.iter().map(|&(x, y)| (x, y, 0.5)).collect::<Vec<_>>(),
                    Style::series(0),
                );
                let l = Curve::new("line", pts.clone(), Style::theory(1));
                let s = svg(&figure(vec![c, l], scales)).unwrap();
                assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
            }
        }
    }

    #[test]
    fn lines_are_clipped_to_the_plot_and_dashed() {
        let r = Rect {
            x0: 0.0,
            x1: 10.0,
            y0: 0.0,
            y1: 10.0,
        };
        let pieces = clip_polyline(&[(-5.0, 5.0), (5.0, 5.0), (15.0, 5.0)], &r);
        assert_eq!(pieces, vec![vec![(0.0, 5.0), (5.0, 5.0), (10.0, 5.0)]]);
        let pieces = clip_polyline(&[(5.0, -5.0), (5.0, -1.0)], &r);
        assert!(pieces.is_empty());
        let d = dashed(&[vec![(0.0, 0.0), (32.0, 0.0)]], Dash::Dashed, 1.0);
        assert_eq!(d, vec![vec![(0, 0), (10, 0)], vec![(16, 0), (26, 0)]]);
    }

    #[test]
    fn the_legend_leaves_out_empty_curves_and_repeats() {
        let theory = |_| {
            Curve::new(
                "no slip: η = 1.23 m/(στ)",
                vec![(1.0, 2.0), (3.0, 2.0)],
                Style::theory(1),
            )
        };
        let curves = vec![
            Curve::new("data", vec![(1.0, 1.0), (2.0, 3.0)], Style::series(0)),
            Curve::new("no data", vec![(f64::NAN, 1.0)], Style::series(1)),
            theory(0),
            theory(1),
        ];
        let s = svg(&figure(curves, (Scale::Linear, Scale::Linear))).unwrap();
        assert_eq!(s.matches("no slip: η = 1.23 m/(στ)").count(), 1);
        assert_eq!(s.matches("data").count(), 1, "the empty curve is listed");
    }

    #[test]
    fn legend_numbers_have_no_trailing_zeros() {
        assert_eq!(number(25.0), "25");
        assert_eq!(number(100.0), "100");
        assert_eq!(number(0.5), "0.5");
        assert_eq!(number(1.2345), "1.23");
        assert_eq!(number(1234.0), "1234");
    }

    #[test]
    fn long_legend_labels_are_wrapped_at_spaces() {
        let label =
            "t^(−3/2) tail (Alder–Wainwright), γ = 0, L = 14: η = 1.23 m/(στ), D = 0.0137 σ²/τ";
        let lines = wrap(label, LEGEND_CHARS);
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines[0].ends_with("L = 14:"), "{lines:?}");
        assert!(lines.iter().all(|l| l.chars().count() <= LEGEND_CHARS));
        assert_eq!(lines.join(" "), label);
        assert_eq!(wrap("MSD", LEGEND_CHARS), ["MSD"]);
        // What is left after a break at a comma is measured again with the next word.
        let a = "x, aaaaaaaaaaaaaaaaaaaa bbbbbbbbbbbbbbbbbbbb cccccccccccccccccccc";
        let lines = wrap(a, 48);
        assert!(lines.iter().all(|l| l.chars().count() <= 48), "{lines:?}");
        assert_eq!(lines.join(" "), a);
    }

    /// The text elements of an SVG: (x, anchor, font-size, rotated, content).
    fn texts(svg: &str) -> Vec<(f64, String, f64, bool, String)> {
        let attr = |head: &str, name: &str| -> Option<String> {
            let at = head.find(&format!(" {name}=\""))? + name.len() + 3;
            Some(head[at..].split('"').next()?.to_string())
        };
        svg.split("<text")
            .skip(1)
            .map(|t| {
                let head = &t[..t.find('>').unwrap()];
                let body = &t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()];
                (
                    attr(head, "x").unwrap().parse().unwrap(),
                    attr(head, "text-anchor").unwrap_or_default(),
                    attr(head, "font-size").unwrap().parse().unwrap(),
                    head.contains("rotate("),
                    body.trim().to_string(),
                )
            })
            .collect()
    }

    /// The column layout prints at a journal's column width: the SVG is 324 px wide (3.375 in
    /// at 96 px per inch, the PDF page's size), no text is smaller than 6.5 pt there, and no
    /// line of text runs past the figure's edges (its width estimated at 0.62 em per character:
    /// DejaVu Sans' digits are 0.636 em and `m` 0.974, but text like these labels averages
    /// about 0.5 em), even with long legend labels and a long subtitle, which are wrapped; the
    /// legend stands below the plot. The wide layout keeps its title and side legend.
    #[test]
    fn a_column_figure_prints_at_column_width_with_legible_text() {
        let long =
            "t^(−3/2) tail (Alder–Wainwright), γ = 0, L = 14: η = 1.23 m/(στ), D = 0.0137 σ²/τ";
        let curves = vec![
            Curve::with_errors(
                "γ = 5, L = 20",
                &[(1.0, 0.5, 0.1), (10.0, 0.05, 0.01), (100.0, -0.004, 0.002)],
                Style::series(0),
            ),
            Curve::new(long, vec![(1.0, 1.0), (100.0, 0.001)], Style::theory(1)),
        ];
        let mut p = Panel::new(
            "t / τ",
            "C_v(t) = ⟨v(0)·v(t)⟩ / ⟨v²⟩",
            (Scale::Log, Scale::Log),
            curves,
        );
        p.quantity = "C_v".into();
        p.subtitle =
            "Running Green–Kubo integral (●) and rotation-vector MSD/6t (■) of the colloid".into();
        let fig = Figure {
            title: "A title the column layout leaves to the caption".into(),
            panels: vec![p.clone(), p],
        };
        let col = svg_in(&fig, &COLUMN).unwrap();
        let head = &col[..col.find('>').unwrap()];
        assert!(head.contains("width=\"324\""), "{head}");
        let t = texts(&col);
        assert!(t.len() > 20, "{} texts", t.len());
        assert!(
            !t.iter().any(|x| x.4.contains("caption")),
            "the title is drawn"
        );
        for (x, anchor, size, rotated, body) in &t {
            assert!(size * 0.75 >= 6.5, "{body:?}: {:.2} pt", size * 0.75);
            if *rotated {
                continue;
            }
            let w = 0.62 * size * body.chars().count() as f64;
            let (a, b) = match anchor.as_str() {
                "middle" => (x - w / 2.0, x + w / 2.0),
                "end" => (x - w, *x),
                _ => (*x, x + w),
            };
            assert!(
                a >= 0.0 && b <= 324.0,
                "{body:?} spans {a:.0}–{b:.0} px of 324"
            );
        }
        // The long label and the subtitle are wrapped, the legend is below the plot: its
        // first line starts left of the plot's middle.
        assert_eq!(
            t.iter()
                .filter(|x| x.4.starts_with("t^(−3/2) tail"))
                .count(),
            2
        );
        assert!(
            !t.iter().any(|x| x.4 == long),
            "the long label is not wrapped"
        );
        assert!(t
            .iter()
            .any(|x| x.4.ends_with("D = 0.0137 σ²/τ") && !x.4.starts_with("t^")));
        assert!(!t
            .iter()
            .any(|x| x.4.starts_with("Running") && x.4.ends_with("colloid")));
        let legend_x = t.iter().find(|x| x.4 == "γ = 5, L = 20").unwrap().0;
        assert!(legend_x < 162.0, "legend at x = {legend_x}");
        // The wide layout: 1200 px, the title drawn, the legend beside the plot.
        let wide = svg(&fig).unwrap();
        assert!(wide[..wide.find('>').unwrap()].contains("width=\"1200\""));
        let tw = texts(&wide);
        assert!(tw.iter().any(|x| x.4 == fig.title));
        assert!(tw.iter().find(|x| x.4 == "γ = 5, L = 20").unwrap().0 > 600.0);
    }

    #[test]
    fn zero_sits_left_of_the_decades_on_a_log_axis_with_zero() {
        let c = Coord::new(Scale::LogWithZero, &[0.0, 0.5, 1.0, 20.0]);
        let (z, half) = (c.u(0.0).unwrap(), c.u(0.5).unwrap());
        assert!(c.lo < z && z < c.break_u && c.break_u < half);
        assert_eq!(c.major[0], (0.0, "0".to_string()));
        assert!(labels(&c.major).contains(&"1") && labels(&c.major).contains(&"10"));
        assert!(c.u(-1.0).is_none());
    }
}
