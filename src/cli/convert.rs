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
    /// For .arkit.csv: a neutral take of the same face (its bilabial closures
    /// where it carries an alignment, else all its frames) that the
    /// blendshapes are measured from [default: the clip's own closures].
    #[arg(long, value_name = "TAKE")]
    neutral: Option<PathBuf>,
    /// For .arkit.csv: the blendshape basis [default: the shipped
    /// models/arkit-facepem-103.json].
    #[arg(long, value_name = "FILE")]
    arkit_basis: Option<PathBuf>,
    /// For .arkit.csv: weight of the temporal smoothness term, mm² per unit step.
    #[arg(long, value_name = "MM2", default_value_t = facepem::arkit::SMOOTHNESS)]
    smoothness: f64,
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
    /// For ARKit curves: how well the weights reproduce the face markers.
    #[serde(skip_serializing_if = "Option::is_none")]
    arkit: Option<ArkitSummary>,
}

#[derive(Serialize)]
struct ArkitSummary {
    /// `given` (--neutral) or `estimated` (the clip's own closures or mean).
    neutral: &'static str,
    /// Mean over frames of the face markers' RMS distance from their
    /// position through the weights, mm.
    residual_rms_mm: f64,
    residual_rms_mm_max: f64,
    steps: usize,
    converged: bool,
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
        arkit: None,
    })
}

fn convert_take(a: ConvertArgs, align_opts: &AlignmentOptions) -> Result<ConvertSummary> {
    let (from, read_opts) = a.input_args.resolve()?;
    let storage = super::c3d_storage(a.c3d_scale)?;
    let clip = ClipFormat::from_path(&a.output)
        .filter(|f| matches!(f, ClipFormat::Gltf { .. } | ClipFormat::Arkit));
    if clip != Some(ClipFormat::Arkit) {
        for (given, flag) in [
            (a.neutral.is_some(), "--neutral"),
            (a.arkit_basis.is_some(), "--arkit-basis"),
        ] {
            if given {
                return Err(Error::invalid(format!(
                    "{flag} is for ARKit curves (an output ending .arkit.csv)"
                )));
            }
        }
    }
    let out_format = match clip {
        Some(f) => f,
        None => match ClipFormat::for_path(&a.output)? {
            ClipFormat::Html => ClipFormat::Html,
            _ => ClipFormat::Take(mocap::format_for(&a.output, None)?),
        },
    };
    let mut take = mocap::read_take(&a.input, from, &read_opts)?;
    if let Some(p) = &a.alignment {
        attach_alignment(&mut take, p, align_opts)?;
    }
    let mut arkit = None;
    match out_format {
        ClipFormat::Arkit => arkit = Some(write_arkit(&a, &take)?),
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
        arkit,
    })
}

fn write_arkit(a: &ConvertArgs, take: &facepem::Take) -> Result<ArkitSummary> {
    use facepem::arkit::{self, ArkitOptions, Basis};
    let loaded = a.arkit_basis.as_deref().map(Basis::load).transpose()?;
    let basis = loaded.as_ref().unwrap_or_else(|| Basis::shipped());
    let neutral = match &a.neutral {
        Some(p) => {
            let (from, read_opts) = a.input_args.resolve()?;
            let n = mocap::read_take(p, from, &read_opts)?;
            Some(arkit::neutral_for(take, &n, basis).map_err(|e| match e {
                Error::Invalid(m) => Error::invalid(format!("{}: {m}", p.display())),
                e => e,
            })?)
        }
        None => None,
    };
    let opts = ArkitOptions {
        basis,
        smoothness: a.smoothness,
        neutral: match &neutral {
            Some(n) => arkit::Neutral::AtRest(n),
            None => arkit::Neutral::Estimated,
        },
    };
    let c = arkit::curves(take, &opts).map_err(|e| match e {
        Error::Invalid(m) => Error::invalid(format!("{}: {m}", a.input.display())),
        Error::Setting { msg, .. } => Error::setting("--smoothness", msg),
        e => e,
    })?;
    facepem::output::write_bytes_atomic(&a.output, arkit::to_live_link_csv(&c).as_bytes())?;
    let n = c.residual_mm.len().max(1) as f64;
    Ok(ArkitSummary {
        neutral: if a.neutral.is_some() {
            "given"
        } else {
            "estimated"
        },
        residual_rms_mm: c.residual_mm.iter().sum::<f64>() / n,
        residual_rms_mm_max: c.residual_mm.iter().copied().fold(0.0, f64::max),
        steps: c.steps,
        converged: c.converged,
    })
}
