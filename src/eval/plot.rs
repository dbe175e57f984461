//! Inner-lip aperture over time — ground truth, the synthesis and the
//! viseme baseline — with the bilabial segments shaded, as SVG.

use super::ApertureSeries;
use crate::error::{Error, Result};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Writes `aperture_CLIP.svg` for each series into `dir`.
pub fn apertures(series: &[ApertureSeries], dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = Vec::new();
    for s in series {
        let mut svg = String::new();
        draw(s, &mut svg).map_err(|e| Error::Internal(format!("plotting: {e}")))?;
        let path = dir.join(format!("aperture_{}.svg", s.clip));
        crate::output::write_bytes_atomic(&path, svg.as_bytes())?;
        out.push(path);
    }
    Ok(out)
}

fn draw(
    s: &ApertureSeries,
    svg: &mut String,
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::with_string(svg, (900, 320)).into_drawing_area();
    root.fill(&WHITE)?;
    let n = s.lines.iter().map(|l| l.1.len()).max().unwrap_or(1);
    let top = s
        .lines
        .iter()
        .flat_map(|l| l.1.iter().copied())
        .fold(1.0f64, f64::max)
        * 1.05;
    let end = n as f64 / s.fps;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{}: inner-lip aperture (bilabials shaded)", s.clip),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(32)
        .y_label_area_size(40)
        .build_cartesian_2d(0f64..end, 0f64..top)?;
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc("aperture, mm")
        .draw()?;
    let band = RGBColor(255, 220, 150).filled();
    chart.draw_series(
        s.bilabials
            .iter()
            .map(|&(a, b)| Rectangle::new([(a, 0.0), (b, top)], band)),
    )?;
    let colours = [BLACK, BLUE, RED, GREEN];
    for ((name, line), colour) in s.lines.iter().zip(colours) {
        let pts: Vec<(f64, f64)> = line
            .iter()
            .enumerate()
            .map(|(f, &v)| (f as f64 / s.fps, v))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(2)))?
            .label(*name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
