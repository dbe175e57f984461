//! Fig. 11 of the paper: per application, each condition's mean score per
//! target emotion with its 95% confidence interval, and the ANOVA's p, as SVG.

use super::analysis::{Analysis, Comparison};
use crate::error::{Error, Result};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

const COLOURS: [RGBColor; 4] = [
    RGBColor(70, 110, 190),
    RGBColor(220, 130, 40),
    RGBColor(80, 160, 90),
    RGBColor(170, 70, 150),
];

/// Writes `fig11_APPLICATION.svg` into `dir` for each application.
pub fn fig11(analysis: &Analysis, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut apps: Vec<&str> = analysis
        .anova
        .iter()
        .map(|c| c.application.as_str())
        .collect();
    apps.dedup();
    let mut out = Vec::new();
    for app in apps {
        let rows: Vec<&Comparison> = analysis
            .anova
            .iter()
            .filter(|c| c.application == app)
            .collect();
        let mut svg = String::new();
        draw(app, &rows, &mut svg).map_err(|e| Error::Internal(format!("plotting: {e}")))?;
        let path = dir.join(format!("fig11_{app}.svg"));
        crate::output::write_bytes_atomic(&path, svg.as_bytes())?;
        out.push(path);
    }
    Ok(out)
}

fn draw(
    app: &str,
    rows: &[&Comparison],
    svg: &mut String,
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::with_string(svg, (620, 380)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut conditions: Vec<&str> = rows
        .iter()
        .flat_map(|r| r.means.keys().map(|k| k.as_str()))
        .collect();
    conditions.sort();
    conditions.dedup();
    let width = conditions.len().max(1) as f64 + 1.0;
    let top = rows
        .iter()
        .flat_map(|r| r.means.iter().map(|(c, m)| m + r.ci95[c]))
        .fold(1.0f64, f64::max)
        * 1.4;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{app}: mean score per condition, 95% CI (Fig. 11)"),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(40)
        // Room on the right for the legend.
        .build_cartesian_2d(0f64..width * rows.len().max(1) as f64 + 1.8, 0f64..top)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc("score (expressiveness if recognised, else 0)")
        .draw()?;
    // Each group's emotion and p-value above it.
    let style = TextStyle::from(("sans-serif", 14).into_font()).pos(
        plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        ),
    );
    for (g, r) in rows.iter().enumerate() {
        let centre = g as f64 * width + width / 2.0;
        chart.draw_series([Text::new(
            match r.p < 0.001 {
                true => format!("{} (p < 0.001)", r.emotion),
                false => format!("{} (p = {:.3})", r.emotion, r.p),
            },
            (centre, top * 0.97),
            style.clone(),
        )])?;
    }
    for (g, r) in rows.iter().enumerate() {
        for (i, c) in conditions.iter().enumerate() {
            let (Some(&m), Some(&ci)) = (r.means.get(*c), r.ci95.get(*c)) else {
                continue;
            };
            let x0 = g as f64 * width + 0.5 + i as f64;
            let colour = COLOURS[i % COLOURS.len()];
            let bar = chart.draw_series([Rectangle::new(
                [(x0 + 0.1, 0.0), (x0 + 0.9, m)],
                colour.filled(),
            )])?;
            if g == 0 {
                bar.label(*c).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 10, y + 5)], colour.filled())
                });
            }
            let xc = x0 + 0.5;
            chart.draw_series([PathElement::new(
                vec![(xc, m - ci), (xc, m + ci)],
                BLACK.stroke_width(2),
            )])?;
            for y in [m - ci, m + ci] {
                chart.draw_series([PathElement::new(
                    vec![(xc - 0.15, y), (xc + 0.15, y)],
                    BLACK,
                )])?;
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
