//! `facepem arkit basis`

use super::print_json;
use facepem::arkit::Basis;
use facepem::error::Result;
use facepem::layout::MarkerLayout;
use std::path::PathBuf;

#[derive(clap::Subcommand)]
pub enum ArkitCommand {
    /// Build the ARKit blendshape basis of the default layout from the
    /// virtual actors' rig (the shipped models/arkit-facepem-103.json).
    Basis(BasisArgs),
}

#[derive(clap::Args)]
pub struct BasisArgs {
    /// Output basis file (.json).
    #[arg(long)]
    out: PathBuf,
    #[arg(long)]
    json: bool,
}

#[derive(serde::Serialize)]
struct BasisSummary {
    out: PathBuf,
    layout: String,
    markers: usize,
    shapes: usize,
    /// Shapes that move no marker (gaze, tongue).
    unseen: Vec<String>,
}

pub fn run(c: ArkitCommand) -> Result<()> {
    let ArkitCommand::Basis(a) = c;
    let basis = Basis::build(MarkerLayout::default_103());
    facepem::output::write_bytes_atomic(&a.out, &basis.to_json()?)?;
    let summary = BasisSummary {
        out: a.out,
        layout: basis.layout.clone(),
        markers: basis.markers.len(),
        shapes: basis.shapes.len(),
        unseen: basis
            .shapes
            .iter()
            .filter(|s| s.field.iter().all(|d| *d == [0.0; 3]))
            .map(|s| s.name.clone())
            .collect(),
    };
    if a.json {
        return print_json(&summary);
    }
    println!(
        "{}: {} shapes over {} face markers of {} ({} move no marker)",
        summary.out.display(),
        summary.shapes,
        summary.markers,
        summary.layout,
        summary.unseen.len()
    );
    Ok(())
}
