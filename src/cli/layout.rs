//! `facepem layout infer|show`

use super::print_json;
use facepem::error::{Error, Result};
use facepem::layout::MarkerLayout;
use facepem::layout::infer::{InferSpec, infer};
use std::path::PathBuf;

#[derive(clap::Subcommand)]
pub enum LayoutCommand {
    /// Propose a layout for an unknown marker set from one take: rest face
    /// from its first frames, regions from the motion segmentation.
    Infer(InferArgs),
    /// Describe a layout (built-in name or file): markers, roles, regions.
    Show(ShowArgs),
}

#[derive(clap::Args)]
pub struct InferArgs {
    /// A take of the marker set (C3D, TRC, CSV, JSON, OpenFace CSV).
    take: PathBuf,
    /// Markers rigid with the skull, comma-separated (three or more; none: head motion stays in).
    #[arg(long, value_delimiter = ',')]
    head: Vec<String>,
    /// Markers on the neck, comma-separated.
    #[arg(long, value_delimiter = ',')]
    neck: Vec<String>,
    /// Motion distance (1 − correlation) that joins neighbouring markers.
    #[arg(long, default_value_t = 0.3)]
    threshold: f64,
    /// Name of the layout (default: the take's file stem).
    #[arg(long)]
    name: Option<String>,
    /// Output layout file (.json).
    #[arg(long)]
    out: PathBuf,
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct ShowArgs {
    /// A built-in layout's name or a layout file.
    layout: String,
    #[arg(long)]
    json: bool,
}

#[derive(serde::Serialize)]
struct LayoutSummary {
    name: String,
    markers: usize,
    face: usize,
    head: Vec<String>,
    regions: Vec<(String, usize)>,
    lips: bool,
}

fn summary(l: &MarkerLayout) -> LayoutSummary {
    LayoutSummary {
        name: l.name.clone(),
        markers: l.len(),
        face: l.face_markers().len(),
        head: l
            .head_reference
            .iter()
            .map(|&j| l.markers[j].name.clone())
            .collect(),
        regions: l
            .regions()
            .iter()
            .map(|r| (r.name().to_string(), l.region_markers(r).len()))
            .collect(),
        lips: l.lips.is_some(),
    }
}

fn print_summary(s: &LayoutSummary) {
    let regions: Vec<String> = s.regions.iter().map(|(r, n)| format!("{r} {n}")).collect();
    println!(
        "{}: {} markers ({} face), head {}, regions: {}{}",
        s.name,
        s.markers,
        s.face,
        if s.head.is_empty() {
            "none (head motion is not removed)".to_string()
        } else {
            s.head.join(",")
        },
        regions.join(", "),
        if s.lips { "; lips named" } else { "" }
    );
}

pub fn run(c: LayoutCommand) -> Result<()> {
    match c {
        LayoutCommand::Infer(a) => run_infer(a),
        LayoutCommand::Show(a) => {
            let l = MarkerLayout::resolve(&a.layout)?;
            let s = summary(&l);
            if a.json {
                return print_json(&s);
            }
            print_summary(&s);
            Ok(())
        }
    }
}

fn run_infer(a: InferArgs) -> Result<()> {
    if a.out.extension().and_then(|e| e.to_str()) != Some("json") {
        return Err(Error::invalid(format!(
            "--out {}: a layout file ends in .json",
            a.out.display()
        )));
    }
    let take = facepem::mocap::read_take(&a.take, None, &Default::default())?;
    let name = a.name.unwrap_or_else(|| {
        a.take
            .file_stem()
            .map_or("inferred".into(), |s| s.to_string_lossy().into_owned())
    });
    let spec = InferSpec {
        name,
        head: a.head,
        neck: a.neck,
        threshold: a.threshold,
        ..InferSpec::default()
    };
    let layout = infer(&take, &spec)?;
    let json =
        serde_json::to_vec_pretty(&layout.to_spec()).map_err(|e| Error::Internal(e.to_string()))?;
    let mut out = facepem::output::Outputs::new();
    out.add(&a.out, &json)?;
    out.commit()?;
    let s = summary(&layout);
    if a.json {
        return print_json(&s);
    }
    print_summary(&s);
    println!(
        "wrote {} (edit its regions, lips and holes by hand)",
        a.out.display()
    );
    Ok(())
}
