//! `facepem convert IN OUT`

use super::print_json;
use facepem::clip::ClipFormat;
use facepem::error::{Error, Result};
use facepem::mocap::{self, WriteOptions};
use facepem::phoneme::formats::{
    AlignmentFormat, AlignmentOptions, attach_alignment, is_alignment_file, read_alignment,
    write_alignment,
};
use serde::Serialize;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ConvertArgs {
    /// Input file; its extension picks the format.
    input: PathBuf,
    /// Output file; its extension picks the format.
    output: PathBuf,
    #[command(flatten)]
    input_args: super::TakeInputArgs,
    /// Attach this phoneme alignment to the take (kept by .json output).
    #[arg(long, value_name = "FILE")]
    alignment: Option<PathBuf>,
    #[command(flatten)]
    alignment_args: super::AlignmentArgs,
    /// Write integer C3D with this many mm per unit (default: float C3D).
    #[arg(long, value_name = "MM")]
    c3d_scale: Option<f64>,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct ConvertSummary {
    input: PathBuf,
    output: PathBuf,
    kind: &'static str,
    frames: Option<usize>,
    markers: Option<usize>,
    fps: Option<f64>,
    missing_samples: Option<usize>,
    segments: Option<usize>,
    /// What the output format cannot hold and was left out.
    dropped: Vec<&'static str>,
}

pub fn run(a: ConvertArgs) -> Result<()> {
    let json = a.json;
    let align_opts = a.alignment_args.options()?;
    // An alignment job when either side is an alignment (a .json output follows its input).
    let out_is_alignment =
        matches!(AlignmentFormat::from_path(&a.output), Some(f) if f != AlignmentFormat::Json);
    let in_is_alignment = is_alignment_file(&a.input);
    if out_is_alignment != in_is_alignment
        && AlignmentFormat::from_path(&a.output) != Some(AlignmentFormat::Json)
    {
        let (what, other) = if in_is_alignment {
            ("an alignment", "a take")
        } else {
            ("a take", "an alignment")
        };
        return Err(Error::invalid(format!(
            "{} is {what} and cannot be converted to {other} ({})",
            a.input.display(),
            a.output.display()
        )));
    }
    let alignment_job = in_is_alignment || out_is_alignment;
    let summary = if alignment_job {
        convert_alignment(a, &align_opts)?
    } else {
        convert_take(a, &align_opts)?
    };
    for d in &summary.dropped {
        eprintln!(
            "facepem: note: {} does not hold the {d}; write .json to keep it",
            summary.output.display()
        );
    }
    if json {
        return print_json(&summary);
    }
    let what = match (summary.frames, summary.markers, summary.segments) {
        (Some(f), Some(m), _) => format!(
            "{f} frames, {m} markers, {} fps",
            summary.fps.unwrap_or(0.0)
        ),
        (_, _, Some(s)) => format!("{s} segments"),
        _ => String::new(),
    };
    println!(
        "{} -> {}: {what}",
        summary.input.display(),
        summary.output.display()
    );
    Ok(())
}

fn convert_alignment(a: ConvertArgs, opts: &AlignmentOptions) -> Result<ConvertSummary> {
    let al = read_alignment(&a.input, opts)?;
    write_alignment(&a.output, &al, opts)?;
    Ok(ConvertSummary {
        input: a.input,
        output: a.output,
        kind: "alignment",
        frames: None,
        markers: None,
        fps: None,
        missing_samples: None,
        segments: Some(al.len()),
        dropped: vec![],
    })
}

fn convert_take(a: ConvertArgs, align_opts: &AlignmentOptions) -> Result<ConvertSummary> {
    let (from, read_opts) = a.input_args.resolve()?;
    let storage = super::c3d_storage(a.c3d_scale)?;
    let gltf = ClipFormat::from_path(&a.output).filter(|f| matches!(f, ClipFormat::Gltf { .. }));
    let out_format = match gltf {
        Some(f) => f,
        None => ClipFormat::Take(mocap::format_for(&a.output, None)?),
    };
    let mut take = mocap::read_take(&a.input, from, &read_opts)?;
    if let Some(p) = &a.alignment {
        attach_alignment(&mut take, p, align_opts)?;
    }
    match out_format {
        ClipFormat::Take(f) => mocap::write_take(
            &a.output,
            &take,
            Some(f),
            &WriteOptions {
                c3d_storage: storage,
            },
        )?,
        _ => facepem::clip::write_clip(&a.output, &take, &Default::default())?,
    }
    let dropped = out_format.drops(&take);
    Ok(ConvertSummary {
        input: a.input,
        output: a.output,
        kind: "take",
        frames: Some(take.n_frames()),
        markers: Some(take.n_markers()),
        fps: Some(take.fps()),
        missing_samples: Some(take.n_missing()),
        segments: take.alignment.as_ref().map(|al| al.len()),
        dropped,
    })
}
