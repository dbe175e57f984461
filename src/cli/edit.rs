//! `facepem edit TAKE --ops OPS.json --out OUT` and `facepem edit TAKE --serve`

use super::print_json;
use facepem::clip::ClipFormat;
use facepem::edit::serve::{self, ServeConfig};
use facepem::edit::{EditReport, Editor, ops::OpList};
use facepem::emotion::EmotionScores;
use facepem::error::{Error, Result};
use facepem::metric::FacePem;
use facepem::mocap::{self, WriteOptions};
use facepem::phoneme::formats::attach_alignment;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(clap::Args)]
pub struct EditArgs {
    /// The take to edit (its markers those of the model's layout).
    take: PathBuf,
    /// The operation list to apply (`facepem-edit-ops` version 1); with
    /// --serve, the edit to start from.
    #[arg(long, value_name = "OPS.json")]
    ops: Option<PathBuf>,
    /// The edited take; its extension picks the format. With --serve, where
    /// Save writes it, and its operation list beside it (`OUT.ops.json`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// FacePEM model giving the basis and the cue [default: the shipped model].
    #[arg(long)]
    model: Option<PathBuf>,
    /// The actor's neutral take, which FacePEM+ reads the take against.
    #[arg(long)]
    neutral: Option<PathBuf>,
    /// The take's phoneme alignment (for the timeline and for copies).
    #[arg(long, value_name = "FILE")]
    alignment: Option<PathBuf>,
    #[command(flatten)]
    alignment_args: super::AlignmentArgs,
    #[command(flatten)]
    input_args: super::TakeInputArgs,
    /// Write integer C3D with this many mm per unit (default: float C3D).
    #[arg(long, value_name = "MM")]
    c3d_scale: Option<f64>,
    /// Open the editor page on a local server instead of applying --ops.
    #[arg(long)]
    serve: bool,
    /// Address to serve on (loopback unless you say otherwise).
    #[arg(long, default_value = "127.0.0.1:8700")]
    addr: String,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(a: EditArgs) -> Result<()> {
    let out = a
        .out
        .clone()
        .ok_or_else(|| Error::invalid("--out is required (where the edited take is written)"))?;
    // glTF and ARKit curves are clips, written from the edited take.
    let gltf = matches!(
        ClipFormat::from_path(&out),
        Some(ClipFormat::Gltf { .. } | ClipFormat::Arkit)
    );
    if gltf && a.serve {
        return Err(Error::invalid(
            "--serve saves a take (.c3d, .trc, .csv or .json); convert it to glTF or ARKit curves afterwards",
        ));
    }
    let format = match gltf {
        true => mocap::TakeFormat::Json,
        false => mocap::format_for(&out, None)?,
    };
    let write = WriteOptions {
        c3d_storage: super::c3d_storage(a.c3d_scale)?,
    };
    let ops = a.ops.as_deref().map(OpList::load).transpose()?;
    let (from, read_opts) = a.input_args.resolve()?;
    let align_opts = a.alignment_args.options()?;
    let mut take = mocap::read_take(&a.take, from, &read_opts)?;
    if let Some(p) = &a.alignment {
        attach_alignment(&mut take, p, &align_opts)?;
    }
    let model = Arc::new(match &a.model {
        Some(p) => FacePem::load(p)?,
        None => FacePem::shipped()?,
    });
    let neutral = a
        .neutral
        .as_deref()
        .map(|p| mocap::read_take(p, None, &Default::default()))
        .transpose()?;
    let no_neutral =
        neutral.is_none() && model.features == facepem::metric::features::Features::Plus;
    let editor = Editor::new(model, take, neutral.as_ref(), &a.take.display().to_string())?;
    if a.serve {
        let config = ServeConfig {
            addr: a.addr.clone(),
            out,
            format,
            write,
            start: ops.unwrap_or_default(),
            title: a.take.display().to_string(),
        };
        // Ctrl-C and SIGTERM end it as they end every command (exit 130, 143).
        let listening = |url: &str| {
            eprintln!(
                "facepem: editing {} at {url} (Ctrl-C to stop)",
                a.take.display()
            )
        };
        return serve::serve(editor, config, listening, std::future::pending());
    }
    let ops = ops
        .ok_or_else(|| Error::invalid("give --ops OPS.json, or --serve to edit in the browser"))?;
    let mut editor = editor;
    let report = editor.apply_all(&ops.ops)?;
    match gltf {
        true => facepem::clip::write_clip(&out, &editor.edited_take(), &Default::default())?,
        false => mocap::write_take(&out, &editor.edited_take(), Some(format), &write)?,
    }
    if no_neutral {
        eprintln!(
            "facepem: note: no --neutral take: the cue read the take against the model's own neutral face, less reliably for a face unlike it"
        );
    }
    if a.json {
        return print_json(&report);
    }
    print_report(&report);
    println!("wrote {}", out.display());
    Ok(())
}

fn print_report(r: &EditReport) {
    let pov = |p: &EmotionScores| {
        format!(
            "happy {:.2}, angry {:.2}, sad {:.2}",
            p.happy, p.angry, p.sad
        )
    };
    println!("before: {}", pov(&r.before));
    for (i, s) in r.steps.iter().enumerate() {
        let aim = s
            .target
            .map_or(String::new(), |t| format!(" (aimed at {t:.2})"));
        println!("{:>3} {:<8} {}{aim}", i + 1, s.op.name(), pov(&s.pov));
    }
    println!("after:  {}", pov(&r.pov));
}
