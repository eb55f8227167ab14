//! Figures with plotters on a bitmap backend. The font (DejaVu Sans) is compiled in, so no
//! system font or fontconfig is needed.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

pub struct Line<'a> {
    pub label: String,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub color: RGBColor,
    pub dashed: bool,
    pub width: u32,
}

pub struct Panel<'a> {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_range: (f64, f64),
    /// `None`: from the data.
    pub y_range: Option<(f64, f64)>,
    pub lines: Vec<Line<'a>>,
}

pub const BLUE: RGBColor = RGBColor(31, 119, 180);
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
pub const RED: RGBColor = RGBColor(214, 39, 40);
pub const GREY: RGBColor = RGBColor(120, 120, 120);
pub const DARK: RGBColor = RGBColor(30, 30, 30);

fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

/// At most `max` points per line (every n-th sample, the last one kept).
fn thin<'a>(x: &'a [f64], y: &'a [f64], x_range: (f64, f64), max: usize) -> Vec<(f64, f64)> {
    let idx: Vec<usize> = (0..x.len().min(y.len())).filter(|&i| x[i] >= x_range.0 && x[i] <= x_range.1).collect();
    let stride = idx.len().div_ceil(max.max(1)).max(1);
    let mut pts: Vec<(f64, f64)> = idx.iter().step_by(stride).map(|&i| (x[i], y[i])).collect();
    if let Some(&l) = idx.last()
        && pts.last() != Some(&(x[l], y[l]))
    {
        pts.push((x[l], y[l]));
    }
    pts
}

fn data_range(panel: &Panel<'_>) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for l in &panel.lines {
        for (x, y) in l.x.iter().zip(l.y) {
            if *x >= panel.x_range.0 && *x <= panel.x_range.1 && y.is_finite() {
                lo = lo.min(*y);
                hi = hi.max(*y);
            }
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

/// One panel of [`draw`]: its axes, its lines (thinned, clamped to the view) and its legend.
fn draw_panel(area: &DrawingArea<BitMapBackend<'_>, Shift>, panel: &Panel<'_>) -> Result<(), String> {
    let (y0, y1) = panel.y_range.unwrap_or_else(|| data_range(panel));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 17))
        .margin(10)
        .x_label_area_size(38)
        .y_label_area_size(62)
        .build_cartesian_2d(panel.x_range.0..panel.x_range.1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .label_style(("sans-serif", 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    for l in &panel.lines {
        let pts: Vec<(f64, f64)> =
            thin(l.x, l.y, panel.x_range, 4000).into_iter().map(|(x, y)| (x, y.clamp(y0 - (y1 - y0), y1 + (y1 - y0)))).collect();
        let style = l.color.stroke_width(l.width);
        let color = l.color;
        let anno = if l.dashed {
            chart.draw_series(DashedLineSeries::new(pts, 8, 5, style)).map_err(|e| e.to_string())?
        } else {
            chart.draw_series(LineSeries::new(pts, style)).map_err(|e| e.to_string())?
        };
        if !l.label.is_empty() {
            anno.label(&l.label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
        }
    }
    if panel.lines.iter().any(|l| !l.label.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(GREY)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Draws `panels` in a grid of `rows` x `cols` under a title, written atomically as PNG.
pub fn draw(path: &Path, title: &str, panels: &[Panel<'_>], rows: usize, cols: usize, size: (u32, u32)) -> Result<(), String> {
    register_fonts();
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{stem}."))
        .suffix(".png")
        .tempfile_in(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    let tmp_path = tmp.path().to_path_buf();
    {
        let root = BitMapBackend::new(&tmp_path, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let root = root.titled(title, ("sans-serif", 24).into_font().color(&DARK)).map_err(|e| e.to_string())?;
        for (area, panel) in root.split_evenly((rows, cols)).iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        root.present().map_err(|e| e.to_string())?;
    }
    tmp.persist(path).map_err(|e| format!("{}: {e}", path.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o644));
    }
    Ok(())
}
