//! Drawing a figure to PNG and SVG with one piece of code, the embedded font, and the
//! report's colours and text sizes.

use crate::ReportError;
use plotters::chart::MeshStyle;
use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// DejaVu Sans (Bitstream Vera licence, see `assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
/// The family every text of a figure uses.
pub(crate) const FAMILY: &str = "sans-serif";

/// The result of drawing on a backend.
pub(crate) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure that draws itself on any backend.
pub(crate) trait Figure {
    /// Pixel size.
    fn size(&self) -> (u32, u32) {
        (1400, 900)
    }
    /// Draws on `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is compiled in; a failure here is a broken build, reported on first draw.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Writes `dir/stem.png` and `dir/stem.svg`; returns their paths.
pub(crate) fn render(
    figure: &impl Figure,
    dir: &Path,
    stem: &str,
) -> Result<[std::path::PathBuf; 2], ReportError> {
    register_font();
    let size = figure.size();
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    let fail = |path: &Path, message: String| ReportError::Draw {
        path: path.to_path_buf(),
        message,
    };
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&png, e.to_string()))?;
        figure.draw(&root).map_err(|e| fail(&png, e.to_string()))?;
        root.present().map_err(|e| fail(&png, e.to_string()))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&svg, e.to_string()))?;
        figure.draw(&root).map_err(|e| fail(&svg, e.to_string()))?;
        root.present().map_err(|e| fail(&svg, e.to_string()))?;
    }
    Ok([png, svg])
}

/// Text styles.
pub(crate) fn title() -> TextStyle<'static> {
    (FAMILY, 30).into_font().into()
}
pub(crate) fn panel_title() -> TextStyle<'static> {
    (FAMILY, 22).into_font().into()
}
pub(crate) fn label() -> TextStyle<'static> {
    (FAMILY, 17).into_font().into()
}
pub(crate) fn axis_desc() -> TextStyle<'static> {
    (FAMILY, 19).into_font().into()
}

/// The flown path's colour (single-run figures).
pub(crate) const FLOWN: RGBColor = RGBColor(31, 119, 180);
/// The reference's colour.
pub(crate) const REFERENCE: RGBColor = RGBColor(40, 40, 40);
/// Limits and bounds.
pub(crate) const LIMIT: RGBColor = RGBColor(214, 39, 40);
/// Obstacles.
pub(crate) const OBSTACLE: RGBColor = RGBColor(200, 60, 50);
/// Marks of non-tracking ticks.
pub(crate) const FALLBACK: RGBColor = RGBColor(255, 127, 14);

/// Distinct colours for series (tab10).
pub(crate) const PALETTE: [RGBColor; 10] = [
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

/// The `i`-th series colour.
pub(crate) fn series(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// A range `[lo, hi]` of `values` with a relative margin; never empty.
pub(crate) fn span(values: impl IntoIterator<Item = f64>, margin: f64) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * margin).max(1e-6);
    (lo - pad)..(hi + pad)
}

/// A legend entry's sample line.
pub(crate) fn legend_line<C: Color + Copy>(
    color: C,
    width: u32,
) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(width))
}

/// The mesh of a 2-D chart in the report's style (label and axis-description fonts, a faint
/// grid); the caller adds the axis descriptions and draws it.
pub(crate) fn styled_mesh<'a, 'b, DB, X, Y>(
    chart: &'b mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
) -> MeshStyle<'a, 'b, X, Y, DB>
where
    DB: DrawingBackend,
    X: Ranged + ValueFormatter<X::ValueType>,
    Y: Ranged + ValueFormatter<Y::ValueType>,
{
    let mut mesh = chart.configure_mesh();
    mesh.axis_desc_style(axis_desc())
        .label_style(label())
        .light_line_style(BLACK.mix(0.06));
    mesh
}

/// Draws the legend of `chart` in the upper right.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(label())
        .draw()
}
