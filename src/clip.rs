//! Every format a clip — a take, recorded or synthesised — can be written
//! in, behind one type: the take formats of [`crate::mocap`] and the 3D
//! viewer page of [`crate::view`], each saying what it keeps.
//!
//! ```
//! use facepem::clip::ClipFormat;
//! use std::path::Path;
//! let html = ClipFormat::for_path(Path::new("clip.html")).unwrap();
//! assert!(html.plays_audio() && html.keeps_alignment());
//! let trc = ClipFormat::for_path(Path::new("clip.trc")).unwrap();
//! assert!(!trc.keeps_metadata() && !trc.keeps_alignment());
//! assert!(ClipFormat::for_path(Path::new("clip.xyz")).is_err());
//! ```

use crate::error::{Error, Result};
use crate::mocap::{PointStorage, TakeFormat, WriteOptions};
use crate::take::Take;
use crate::view::{ViewOptions, render_html};
use std::path::Path;

/// A format a clip can be written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClipFormat {
    /// C3D, TRC, CSV or facepem JSON.
    Take(TakeFormat),
    /// The self-contained 3D viewer page.
    Html,
    /// glTF 2.0 with morph-target animation ([`crate::gltf`]): `.glb`
    /// (binary) or `.gltf` (JSON with the buffer inline).
    Gltf { binary: bool },
    /// ARKit blendshape curves in the Live Link Face CSV layout
    /// ([`crate::arkit`]): a path ending `.arkit.csv`.
    Arkit,
}

impl std::str::FromStr for ClipFormat {
    type Err = Error;

    fn from_str(name: &str) -> Result<ClipFormat> {
        ClipFormat::from_name(name).ok_or_else(|| {
            Error::setting(
                "format",
                format!("'{name}': expected html, glb, gltf, arkit, c3d, trc, csv or json"),
            )
        })
    }
}

/// What writing a clip may use besides the take.
#[derive(Debug, Clone, Default)]
pub struct ClipOptions {
    pub c3d_storage: PointStorage,
    /// WAV bytes, played by the formats that can ([`ClipFormat::plays_audio`]).
    pub audio_wav: Option<Vec<u8>>,
    /// The title a page shows.
    pub title: String,
    /// For ARKit curves: the clip's neutral face at rest, one position per
    /// marker of the take ([`crate::arkit::Neutral::AtRest`]); `None`: the
    /// clip's own ([`crate::arkit::Neutral::Estimated`]).
    pub neutral: Option<Vec<[f64; 3]>>,
}

/// The extensions [`ClipFormat::for_path`] knows, for messages.
pub const EXTENSIONS: &str = ".html, .glb, .gltf, .arkit.csv, .c3d, .trc, .csv or .json";

impl ClipFormat {
    /// The format of a path by its extension (case-insensitive), if it is one.
    pub fn from_path(path: &Path) -> Option<ClipFormat> {
        let name = path.file_name()?.to_str()?.to_ascii_lowercase();
        if name.len() > ".arkit.csv".len() && name.ends_with(".arkit.csv") {
            return Some(ClipFormat::Arkit);
        }
        Self::from_name(path.extension()?.to_str()?)
    }

    /// The format of a path, or an error naming the extensions known.
    pub fn for_path(path: &Path) -> Result<ClipFormat> {
        Self::from_path(path)
            .ok_or_else(|| Error::invalid(format!("{}: expected {EXTENSIONS}", path.display())))
    }

    /// A format by name (`html`, `glb`, `gltf`, `arkit`, `c3d`, `trc`, `csv`, `json`).
    pub fn from_name(name: &str) -> Option<ClipFormat> {
        if name.eq_ignore_ascii_case("html") {
            return Some(ClipFormat::Html);
        }
        if name.eq_ignore_ascii_case("arkit") {
            return Some(ClipFormat::Arkit);
        }
        for (ext, binary) in [("glb", true), ("gltf", false)] {
            if name.eq_ignore_ascii_case(ext) {
                return Some(ClipFormat::Gltf { binary });
            }
        }
        TakeFormat::from_name(name)
            .filter(|f| *f != TakeFormat::OpenFace)
            .map(ClipFormat::Take)
    }

    pub fn name(self) -> &'static str {
        match self {
            ClipFormat::Take(f) => f.name(),
            ClipFormat::Html => "html",
            ClipFormat::Gltf { binary: true } => "glb",
            ClipFormat::Gltf { binary: false } => "gltf",
            ClipFormat::Arkit => "arkit",
        }
    }

    /// The file name extension it is written with (`arkit.csv` for ARKit curves).
    pub fn extension(self) -> &'static str {
        match self {
            ClipFormat::Arkit => "arkit.csv",
            f => f.name(),
        }
    }

    /// Whether the take's metadata (actor, sentence, text, emotion) survives.
    pub fn keeps_metadata(self) -> bool {
        match self {
            ClipFormat::Take(f) => f.keeps_metadata(),
            ClipFormat::Html | ClipFormat::Gltf { .. } => true,
            ClipFormat::Arkit => false,
        }
    }

    /// Whether the phoneme alignment survives (the page shows it).
    pub fn keeps_alignment(self) -> bool {
        match self {
            ClipFormat::Take(f) => f.keeps_alignment(),
            ClipFormat::Html | ClipFormat::Gltf { .. } => true,
            ClipFormat::Arkit => false,
        }
    }

    pub fn plays_audio(self) -> bool {
        self == ClipFormat::Html
    }

    /// Whether a clip's audio is written beside the file (glTF and the
    /// curves have none).
    pub fn audio_beside(self) -> bool {
        matches!(self, ClipFormat::Gltf { .. } | ClipFormat::Arkit)
    }

    /// What of `take` this format cannot hold (`"alignment"`, `"metadata"`).
    pub fn drops(self, take: &Take) -> Vec<&'static str> {
        let mut out = Vec::new();
        if take.alignment.is_some() && !self.keeps_alignment() {
            out.push("alignment");
        }
        if take.meta != crate::TakeMeta::default() && !self.keeps_metadata() {
            out.push("metadata");
        }
        out
    }

    /// The clip's bytes; `name` is the file name some formats record.
    pub fn to_bytes(self, take: &Take, name: &str, opts: &ClipOptions) -> Result<Vec<u8>> {
        match self {
            ClipFormat::Html => {
                let view = ViewOptions {
                    audio_wav: opts.audio_wav.clone(),
                    title: opts.title.clone(),
                };
                Ok(render_html(take, &view)?.into_bytes())
            }
            ClipFormat::Gltf { binary } => {
                let stem = Path::new(name)
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or(name);
                match binary {
                    true => crate::gltf::to_glb(take, stem),
                    false => crate::gltf::to_gltf_json(take, stem),
                }
            }
            ClipFormat::Arkit => {
                // The shipped basis (`convert --arkit-basis` takes another).
                let arkit = crate::arkit::ArkitOptions {
                    basis: crate::arkit::Basis::shipped(),
                    smoothness: crate::arkit::SMOOTHNESS,
                    neutral: match &opts.neutral {
                        Some(n) => crate::arkit::Neutral::AtRest(n),
                        None => crate::arkit::Neutral::Estimated,
                    },
                };
                let curves = crate::arkit::curves(take, &arkit)?;
                Ok(crate::arkit::to_live_link_csv(&curves).into_bytes())
            }
            ClipFormat::Take(f) => {
                let mut out = Vec::new();
                let opts = WriteOptions {
                    c3d_storage: opts.c3d_storage,
                };
                f.write(take, name, &opts, &mut out)?;
                Ok(out)
            }
        }
    }
}

/// Writes a clip in the format of its path's extension, atomically.
pub fn write_clip(path: &Path, take: &Take, opts: &ClipOptions) -> Result<()> {
    let format = ClipFormat::for_path(path)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("take");
    let bytes = format.to_bytes(take, name, opts).map_err(|e| match e {
        Error::Invalid(m) => Error::invalid(format!("{}: {m}", path.display())),
        e => e,
    })?;
    crate::output::write_bytes_atomic(path, &bytes)
}
