//! The one style every figure shares: the embedded font, colours, sizes, and the renderer that
//! draws a figure once into an SVG and once into a PNG.
//!
//! The font (DejaVu Sans, `assets/`) is compiled into the binary and registered with plotters'
//! `ab_glyph` backend, so the PNGs look the same on a machine without system fonts. The SVGs
//! name the family `sans-serif` and let the viewer's fonts draw the text.

use crate::output::write_atomic;
use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::ranged1d::AsRangedCoord;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::path::Path;
use std::sync::Once;

/// DejaVu Sans (licence in `assets/LICENSE-DejaVu.txt`).
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// The family name every text style uses.
pub const FAMILY: &str = "sans-serif";

/// Registers the embedded font once (before the first text is laid out).
pub fn init() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is a valid TrueType file compiled in; failure would be a build defect.
        if register_font(FAMILY, FontStyle::Normal, FONT).is_err() {
            panic!("the embedded DejaVu Sans font could not be parsed");
        }
    });
}

/// The true state.
pub const TRUE: RGBColor = RGBColor(31, 119, 180);
/// The estimate.
pub const ESTIMATE: RGBColor = RGBColor(255, 127, 14);
/// Errors.
pub const ERROR: RGBColor = RGBColor(214, 39, 40);
/// A third series.
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
/// A fourth series.
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
/// Reference lines (identity, unit circle, thresholds).
pub const REFERENCE: RGBColor = RGBColor(90, 90, 90);
/// Impact markers.
pub const IMPACT: RGBColor = RGBColor(170, 170, 170);
/// Mesh lines.
pub const GRID: RGBColor = RGBColor(215, 215, 215);
/// Fine mesh lines.
pub const GRID_LIGHT: RGBColor = RGBColor(240, 240, 240);

/// Line width of data series (px).
pub const LINE: u32 = 2;

/// Size of a single-panel figure (px).
pub const SINGLE: (u32, u32) = (960, 620);
/// Size of a two-panel figure stacked vertically (px).
pub const DOUBLE: (u32, u32) = (960, 820);
/// Size of a wide figure (stick figures, three panels side by side).
pub const WIDE: (u32, u32) = (1500, 560);

/// Figure titles.
pub fn title_font() -> TextStyle<'static> {
    (FAMILY, 22).into_font().color(&BLACK)
}

/// Panel titles.
pub fn panel_font() -> TextStyle<'static> {
    (FAMILY, 18).into_font().color(&BLACK)
}

/// Axis descriptions.
pub fn axis_font() -> TextStyle<'static> {
    (FAMILY, 17).into_font().color(&BLACK)
}

/// Tick labels.
pub fn tick_font() -> TextStyle<'static> {
    (FAMILY, 14).into_font().color(&BLACK)
}

/// Legend entries and annotations.
pub fn legend_font() -> TextStyle<'static> {
    (FAMILY, 15).into_font().color(&BLACK)
}

/// A thin line for noisy data: the bitmap backend joins wide polylines with unclipped miters,
/// which draws spikes at sharp corners.
pub fn noisy(c: RGBColor) -> ShapeStyle {
    c.stroke_width(1)
}

/// A line style of width [`LINE`].
pub fn line(c: RGBColor) -> ShapeStyle {
    c.stroke_width(LINE)
}

/// A thin line.
pub fn thin(c: RGBColor) -> ShapeStyle {
    c.stroke_width(1)
}

/// A filled style.
pub fn fill(c: RGBColor) -> ShapeStyle {
    c.filled()
}

/// The legend box drawn on a chart (upper right unless told otherwise).
#[macro_export]
macro_rules! legend {
    ($chart:expr) => {
        $crate::legend!($chart, plotters::chart::SeriesLabelPosition::UpperRight)
    };
    ($chart:expr, $pos:expr) => {
        $chart
            .configure_series_labels()
            .position($pos)
            .label_font($crate::figures::style::legend_font())
            .background_style(plotters::style::WHITE.mix(0.85))
            .border_style(plotters::style::BLACK.mix(0.4))
            .draw()?
    };
}

/// The mesh with axis descriptions, in the shared style.
#[macro_export]
macro_rules! mesh {
    ($chart:expr, $x:expr, $y:expr) => {
        $crate::mesh!(
            $chart,
            $x,
            $y,
            xfmt = &$crate::figures::style::tick,
            yfmt = &$crate::figures::style::tick
        )
    };
    ($chart:expr, $x:expr, $y:expr, yfmt = $f:expr) => {
        $crate::mesh!(
            $chart,
            $x,
            $y,
            xfmt = &$crate::figures::style::tick,
            yfmt = $f
        )
    };
    ($chart:expr, $x:expr, $y:expr, xfmt = $fx:expr, yfmt = $f:expr) => {
        $chart
            .configure_mesh()
            .x_desc($x)
            .y_desc($y)
            .x_label_formatter($fx)
            .y_label_formatter($f)
            .label_style($crate::figures::style::tick_font())
            .axis_desc_style($crate::figures::style::axis_font())
            .bold_line_style($crate::figures::style::GRID)
            .light_line_style($crate::figures::style::GRID_LIGHT)
            .draw()?
    };
}

/// Tick labels of a linear axis: the shortest decimal of the value rounded to 1e-9 relative to
/// 1, and never `-0`.
pub fn tick(v: &f64) -> String {
    let r = (v * 1e9).round() / 1e9;
    if r == 0.0 { "0".into() } else { format!("{r}") }
}

/// Tick labels of a log axis: `1e-6`.
pub fn log_label(v: &f64) -> String {
    let e = v.log10().round();
    if (v.log10() - e).abs() < 1e-6 {
        format!("1e{}", e as i32)
    } else {
        format!("{v:.0e}")
    }
}

/// A 2-D chart on `DB` with coordinates `X`, `Y`.
pub type Chart<'a, DB, X, Y> = ChartContext<'a, DB, Cartesian2d<X, Y>>;

/// A chart area with the shared margins and a caption.
pub fn chart<'a, DB: DrawingBackend, X: AsRangedCoord, Y: AsRangedCoord>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: X,
    y: Y,
) -> Result<Chart<'a, DB, X::CoordDescType, Y::CoordDescType>>
where
    DB::ErrorType: 'static,
{
    chart_with_y_labels(area, caption, x, y, 78)
}

/// [`chart`] with a wider (or narrower) area for the y tick labels (pixels): for names rather
/// than numbers.
pub fn chart_with_y_labels<'a, DB: DrawingBackend, X: AsRangedCoord, Y: AsRangedCoord>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: X,
    y: Y,
    y_label_area: u32,
) -> Result<Chart<'a, DB, X::CoordDescType, Y::CoordDescType>>
where
    DB::ErrorType: 'static,
{
    let mut b = ChartBuilder::on(area);
    b.margin(12)
        .margin_right(24)
        .x_label_area_size(52)
        .y_label_area_size(y_label_area);
    if !caption.is_empty() {
        b.caption(caption, panel_font());
    }
    Ok(b.build_cartesian_2d(x, y)?)
}

/// Draws a figure's title at the top of `root` and returns the area below it.
pub fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>>
where
    DB::ErrorType: 'static,
{
    Ok(root.titled(title, title_font())?)
}

/// Range of finite values, padded by `pad` of its width (a zero width gets a unit window).
pub fn range(values: impl IntoIterator<Item = f64>, pad: f64) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let w = hi - lo;
    if w <= 1e-12 * (1.0 + lo.abs()) {
        let d = if lo.abs() > 0.0 { 0.1 * lo.abs() } else { 1.0 };
        return (lo - d)..(hi + d);
    }
    (lo - pad * w)..(hi + pad * w)
}

/// Range of positive finite values for a log axis, widened to whole decades; values at or below
/// `floor` are clamped to it.
pub fn log_range(values: impl IntoIterator<Item = f64>, floor: f64) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        let v = v.max(floor);
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return floor..1.0;
    }
    let lo = 10f64.powf(lo.log10().floor());
    let mut hi = 10f64.powf(hi.log10().ceil());
    if hi <= lo {
        hi = lo * 10.0;
    }
    lo..hi
}

/// Renders a figure into `dir/stem.svg` and `dir/stem.png` (same drawing code, two backends).
pub fn render(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    svg: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<()>,
    png: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    init();
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE)?;
        svg(&root).with_context(|| format!("{stem}.svg"))?;
        root.present()?;
    }
    write_atomic(&dir.join(format!("{stem}.svg")), text.as_bytes())?;
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE)?;
        png(&root).with_context(|| format!("{stem}.png"))?;
        root.present()?;
    }
    write_atomic(&dir.join(format!("{stem}.png")), &encode_png(&rgb, size)?)?;
    Ok(())
}

/// Encodes an RGB buffer as PNG (no timestamp or other varying chunk: same pixels, same bytes).
pub fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        let mut wr = enc.write_header().map_err(|e| anyhow!("png: {e}"))?;
        wr.write_image_data(rgb).map_err(|e| anyhow!("png: {e}"))?;
        wr.finish().map_err(|e| anyhow!("png: {e}"))?;
    }
    Ok(out)
}

/// Vertical dashed lines at the given abscissas, spanning `y`.
pub fn vlines<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    xs: &[f64],
    y: (Y::ValueType, Y::ValueType),
    style: ShapeStyle,
) -> Result<()>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged,
    Y::ValueType: Clone + 'static,
{
    for &x in xs {
        chart.draw_series(DashedLineSeries::new(
            [(x, y.0.clone()), (x, y.1.clone())],
            6,
            4,
            style,
        ))?;
    }
    Ok(())
}
