//! `facepem view TAKE --out clip.html`

use super::{AlignmentArgs, TakeInputArgs};
use facepem::audio::Audio;
use facepem::clip::{ClipFormat, ClipOptions, write_clip};
use facepem::error::{Error, Result};
use facepem::mocap;
use facepem::phoneme::formats::attach_alignment;
use facepem::phoneme::formats::find_beside;
use std::path::{Path, PathBuf};

/// An alignment file beside `take` with the same stem.
fn beside(take: &Path) -> Option<PathBuf> {
    let dir = take.parent().filter(|d| !d.as_os_str().is_empty());
    find_beside(dir.unwrap_or(Path::new(".")), take.file_stem()?.to_str()?)
}

#[derive(clap::Args)]
pub struct ViewArgs {
    /// The take to show (C3D, TRC, CSV, JSON, or OpenFace CSV with --from openface).
    take: PathBuf,
    /// The HTML file to write.
    #[arg(long)]
    out: PathBuf,
    /// A WAV file to play along.
    #[arg(long, value_name = "WAV")]
    audio: Option<PathBuf>,
    /// Phoneme alignment to show (default: the take's own, or STEM.TextGrid/.lab/.PHN beside it).
    #[arg(long, value_name = "FILE")]
    alignment: Option<PathBuf>,
    #[command(flatten)]
    input_args: TakeInputArgs,
    #[command(flatten)]
    alignment_args: AlignmentArgs,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(a: ViewArgs) -> Result<()> {
    if ClipFormat::from_path(&a.out) != Some(ClipFormat::Html) {
        return Err(Error::setting(
            "out",
            format!("{}: the viewer is an .html file", a.out.display()),
        ));
    }
    let (from, opts) = a.input_args.resolve()?;
    let mut take = mocap::read_take(&a.take, from, &opts)?;
    let align_path = a
        .alignment
        .clone()
        .or_else(|| take.alignment.is_none().then(|| beside(&a.take)).flatten());
    if let Some(p) = &align_path {
        attach_alignment(&mut take, p, &a.alignment_args.options()?)?;
        if a.alignment.is_none() {
            eprintln!("facepem: showing the alignment in {}", p.display());
        }
    }
    let audio_wav = match &a.audio {
        Some(p) => {
            Audio::read(p)?; // a readable WAV, checked before embedding
            Some(std::fs::read(p).map_err(|e| Error::io(p, e))?)
        }
        None => None,
    };
    let title = a
        .take
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let opts = ClipOptions {
        audio_wav,
        title,
        ..ClipOptions::default()
    };
    write_clip(&a.out, &take, &opts)?;
    if a.json {
        return super::print_json(&serde_json::json!({
            "out": a.out, "frames": take.n_frames(), "duration_s": take.duration(),
            "alignment": align_path, "audio": a.audio,
        }));
    }
    println!(
        "wrote {} ({} frames, {:.1} s)",
        a.out.display(),
        take.n_frames(),
        take.duration()
    );
    Ok(())
}
