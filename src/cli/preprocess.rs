//! `facepem preprocess INPUT... --out DIR`

use super::{AlignmentArgs, TakeInputArgs, print_json};
use facepem::error::{Error, Result};
use facepem::layout::MarkerLayout;
use facepem::mocap::{self, TakeFormat, WriteOptions};
use facepem::phoneme::formats::{AlignmentFormat, AlignmentOptions, attach_alignment, find_beside};
use facepem::preprocess::{GapPolicy, PreprocessConfig, TakeReport, preprocess, reference_face_of};
use facepem::take::Take;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct PreprocessArgs {
    /// Take files (C3D, TRC, CSV, JSON). None: the embedded synthetic sample takes.
    inputs: Vec<PathBuf>,
    /// Output folder for the normalised takes and their reports.
    #[arg(long)]
    out: PathBuf,
    /// Actor whose mean face is the reference (default: the first input's actor).
    #[arg(long, value_name = "ACTOR")]
    reference: Option<String>,
    /// Align to the mean face of this already normalised take instead.
    #[arg(long, value_name = "FILE", conflicts_with = "reference")]
    reference_take: Option<PathBuf>,
    /// Actor name for takes whose file names none.
    #[arg(long, value_name = "NAME")]
    actor: Option<String>,
    /// Marker layout: a built-in name (facepem-103, ibug-68, mediapipe-169) or a layout file. Default: detected.
    #[arg(long)]
    layout: Option<String>,
    /// Longest marker dropout to fill, seconds.
    #[arg(long, default_value_t = 0.25, value_name = "SECONDS")]
    max_gap: f64,
    /// Keep longer dropouts as gaps instead of failing.
    #[arg(long)]
    allow_gaps: bool,
    /// Output take format.
    /// Output take format; alignments go beside non-JSON takes as STEM.TextGrid.
    #[arg(long, default_value = "c3d", value_name = "FORMAT", value_parser = output_format)]
    format: TakeFormat,
    /// Folder with alignments named like the takes (STEM.TextGrid, .lab, .PHN or .align.json).
    #[arg(long, value_name = "DIR")]
    alignments: Option<PathBuf>,
    #[command(flatten)]
    input_args: TakeInputArgs,
    #[command(flatten)]
    alignment_args: AlignmentArgs,
    /// Print the reports as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// A format takes can be written in (OpenFace CSV is read-only).
fn output_format(name: &str) -> std::result::Result<TakeFormat, String> {
    TakeFormat::from_name(name)
        .filter(|f| *f != TakeFormat::OpenFace)
        .ok_or_else(|| format!("'{name}' is not one of json, c3d, trc, csv"))
}

/// Validated flags: everything is checked before any file is read.
struct Plan {
    config: PreprocessConfig,
    format: TakeFormat,
    out: PathBuf,
}

fn validate(a: &PreprocessArgs) -> Result<Plan> {
    let layout = a.layout.as_deref().map(MarkerLayout::resolve).transpose()?;
    let config = PreprocessConfig {
        layout,
        gaps: GapPolicy {
            max_gap_s: a.max_gap,
            allow_long: a.allow_gaps,
        },
        reference_actor: a.reference.clone(),
        reference_face: None,
        default_actor: a.actor.clone(),
    };
    config.check()?;
    Ok(Plan {
        config,
        format: a.format,
        out: a.out.clone(),
    })
}

pub fn run(a: PreprocessArgs) -> Result<()> {
    let mut job = validate(&a)?;
    let takes = load_inputs(&a)?;
    if let Some(path) = &a.reference_take {
        let (from, opts) = a.input_args.resolve()?;
        let take = mocap::read_take(path, from, &opts)?;
        let layout = match &job.config.layout {
            Some(l) => l.clone(),
            None => MarkerLayout::detect(take.labels())
                .cloned()
                .ok_or_else(|| {
                    Error::invalid(format!(
                        "{}: its markers match no built-in layout; pass --layout",
                        path.display()
                    ))
                })?,
        };
        job.config.reference_face = Some(reference_face_of(
            &take,
            &layout,
            &path.display().to_string(),
        )?);
    }
    let results = preprocess(takes, &job.config)?;
    write_outputs(&job, &results)?;
    let has_meta = results
        .iter()
        .any(|(t, _)| t.meta != facepem::TakeMeta::default());
    if has_meta && !job.format.keeps_metadata() {
        eprintln!(
            "facepem: note: {} output does not hold take metadata; use --format c3d or json to keep it",
            job.format.name()
        );
    }
    let reports: Vec<&TakeReport> = results.iter().map(|(_, r)| r).collect();
    if a.json {
        return print_json(&reports);
    }
    for r in reports {
        println!(
            "{}: actor {}, {} frames, head rotation up to {:.2}°, scale {:.4} to '{}', {} gap(s) filled",
            r.take,
            r.actor,
            r.frames,
            r.head_motion.rotation_max_deg,
            r.alignment.transform.scale,
            r.alignment.reference_actor,
            r.gaps.len()
        );
    }
    println!(
        "wrote {} take(s) and reports to {}",
        results.len(),
        job.out.display()
    );
    Ok(())
}

fn load_inputs(a: &PreprocessArgs) -> Result<Vec<(String, Take)>> {
    if a.inputs.is_empty() {
        let corpus = super::corpus::default_corpus()?;
        eprintln!(
            "facepem: no input given: preprocessing the embedded virtual-actor corpus (synthetic, {} takes)",
            corpus.manifest.takes.len()
        );
        return corpus
            .manifest
            .takes
            .iter()
            .map(|e| Ok((e.id.clone(), corpus.take(e)?)))
            .collect();
    }
    let (from, opts) = a.input_args.resolve()?;
    let align_opts = a.alignment_args.options()?;
    let mut seen = std::collections::HashSet::new();
    let mut takes = Vec::new();
    for path in &a.inputs {
        let stem = stem_of(path)?;
        // Each input writes STEM.FORMAT and STEM.report.json: no two may share a name.
        let outputs = [
            format!("{stem}.{}", a.format.name()),
            format!("{stem}.report.json"),
        ];
        if outputs.iter().any(|o| !seen.insert(o.clone())) {
            return Err(Error::invalid(format!(
                "{}: its outputs would overwrite another input's ({})",
                path.display(),
                outputs.join(", ")
            )));
        }
        let mut take = mocap::read_take(path, from, &opts)?;
        if let Some(dir) = &a.alignments {
            if let Some(al_path) = find_beside(dir, &stem) {
                attach_alignment(&mut take, &al_path, &align_opts)?;
            }
        }
        takes.push((stem, take));
    }
    Ok(takes)
}

fn stem_of(path: &Path) -> Result<String> {
    path.file_stem()
        .and_then(|s| s.to_str())
        .map(String::from)
        .ok_or_else(|| Error::invalid(format!("{}: not a file name", path.display())))
}

/// Serialises everything first, then writes: a failure leaves no partial set.
fn write_outputs(job: &Plan, results: &[(Take, TakeReport)]) -> Result<()> {
    std::fs::create_dir_all(&job.out).map_err(|e| Error::Io {
        path: job.out.clone(),
        source: e,
    })?;
    let mut files = Vec::new();
    for (take, report) in results {
        let path = job
            .out
            .join(format!("{}.{}", report.take, job.format.name()));
        let mut bytes = Vec::new();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("take");
        job.format
            .write(take, name, &WriteOptions::default(), &mut bytes)
            .map_err(|m| Error::invalid(format!("{}: {m}", path.display())))?;
        files.push((path, bytes));
        if let Some(al) = take
            .alignment
            .as_ref()
            .filter(|_| !job.format.keeps_alignment())
        {
            let mut grid = Vec::new();
            AlignmentFormat::TextGrid
                .write(al, &AlignmentOptions::default(), &mut grid)
                .map_err(|e| Error::Internal(e.to_string()))?;
            files.push((job.out.join(format!("{}.TextGrid", report.take)), grid));
        }
        let report_json =
            serde_json::to_vec_pretty(report).map_err(|e| Error::Internal(e.to_string()))?;
        files.push((
            job.out.join(format!("{}.report.json", report.take)),
            report_json,
        ));
    }
    let mut outputs = facepem::output::Outputs::new();
    for (path, bytes) in files {
        outputs.add(&path, &bytes)?;
    }
    outputs.commit()
}
