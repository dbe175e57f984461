//! Fig. 8 of the paper: for each POV component, the rated (dotted red) and
//! predicted (solid blue) values over the held-out takes, as SVG.

use super::train::TrainReport;
use crate::emotion::Emotion;
use crate::error::{Error, Result};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Writes `fig8_happy.svg`, `fig8_angry.svg` and `fig8_sad.svg` into `dir`.
pub fn fig8(report: &TrainReport, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = Vec::new();
    for (k, name) in ["happy", "angry", "sad"].iter().enumerate() {
        let mut svg = String::new();
        draw(report, k, name, &mut svg).map_err(|e| Error::Internal(format!("plotting: {e}")))?;
        let path = dir.join(format!("fig8_{name}.svg"));
        crate::output::write_bytes_atomic(&path, svg.as_bytes())?;
        out.push(path);
    }
    Ok(out)
}

fn draw(
    report: &TrainReport,
    k: usize,
    name: &str,
    svg: &mut String,
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::with_string(svg, (560, 360)).into_drawing_area();
    root.fill(&WHITE)?;
    let n = report.heldout.len().max(2);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{name}: rated (dotted) vs FacePEM (solid), held-out takes"),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(32)
        .y_label_area_size(36)
        .build_cartesian_2d(1f64..n as f64, 0f64..10f64)?;
    chart
        .configure_mesh()
        .x_desc("held-out take")
        .y_desc(format!("POV {name}"))
        .draw()?;
    let pts = |rated: bool| -> Vec<(f64, f64)> {
        report
            .heldout
            .iter()
            .enumerate()
            .map(|(i, h)| {
                (
                    (i + 1) as f64,
                    if rated {
                        h.rated[Emotion::ALL[k]]
                    } else {
                        h.predicted[Emotion::ALL[k]]
                    },
                )
            })
            .collect()
    };
    let rated = pts(true);
    // Dotted: short segments between alternate points of a finely resampled line.
    let fine: Vec<(f64, f64)> = rated
        .windows(2)
        .flat_map(|w| {
            (0..10).map(move |s| {
                (
                    w[0].0 + (w[1].0 - w[0].0) * s as f64 / 10.0,
                    w[0].1 + (w[1].1 - w[0].1) * s as f64 / 10.0,
                )
            })
        })
        .collect();
    for seg in fine.chunks(2) {
        chart.draw_series(LineSeries::new(seg.to_vec(), RED.stroke_width(2)))?;
    }
    chart.draw_series(rated.iter().map(|p| Circle::new(*p, 3, RED.filled())))?;
    chart.draw_series(LineSeries::new(pts(false), BLUE.stroke_width(2)))?;
    root.present()?;
    Ok(())
}
