//! SVG line plots (plotters' SVG backend: text needs no font files).

use std::path::Path;

use plotters::prelude::*;

use crate::common::CliError;

/// One curve: name, colour, points (x, y).
pub struct Curve<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Line colour.
    pub colour: RGBColor,
    /// The points (NaN y values are left out).
    pub points: Vec<(f64, f64)>,
}

/// A panel: title, axis labels, curves.
pub struct Panel<'a> {
    /// Caption above the panel.
    pub title: &'a str,
    /// x-axis label.
    pub x_label: &'a str,
    /// y-axis label.
    pub y_label: &'a str,
    /// Curves.
    pub curves: Vec<Curve<'a>>,
}

/// Keeps at most `max` points (every k-th).
pub fn thin(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    let k = points.len().div_ceil(max.max(1)).max(1);
    points
        .into_iter()
        .step_by(k)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect()
}

fn range(it: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = it.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
        (l.min(v), h.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

/// Writes the panels, stacked, into an SVG file.
pub fn svg(path: &Path, panels: &[Panel<'_>]) -> Result<(), CliError> {
    let err =
        |e: &dyn std::fmt::Display| CliError::data(format!("{}: plotting: {e}", path.display()));
    let h = 360 * panels.len() as u32;
    let root = SVGBackend::new(path, (1000, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, p) in areas.iter().zip(panels) {
        let (x0, x1) = range(p.curves.iter().flat_map(|c| c.points.iter().map(|q| q.0)));
        let (y0, y1) = range(p.curves.iter().flat_map(|c| c.points.iter().map(|q| q.1)));
        let mut chart = ChartBuilder::on(area)
            .caption(p.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(p.x_label)
            .y_desc(p.y_label)
            .draw()
            .map_err(|e| err(&e))?;
        for c in &p.curves {
            let colour = c.colour;
            chart
                .draw_series(LineSeries::new(c.points.iter().copied(), colour))
                .map_err(|e| err(&e))?
                .label(c.name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
