//! Command-line interface: one module per command, each turning its flags
//! into validated library configuration and calling the library.

mod arkit;
mod batch;
mod convert;
mod corpus;
mod edit;
mod eval;
mod info;
mod layout;
mod pov;
mod preprocess;
mod progress;
mod study;
mod synth;
mod train;
mod view;

use clap::{Parser, Subcommand};
use facepem::Result;

#[derive(Parser)]
#[command(
    name = "facepem",
    version,
    about = "Perceptually guided expressive facial animation (Deng & Ma, SCA 2008)"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Convert a take (C3D, TRC, CSV, JSON; OpenFace CSV in) or an alignment (TextGrid, .lab, .PHN, JSON).
    Convert(convert::ConvertArgs),
    /// Remove head motion, fill short gaps and align actors to a reference face (Section 3).
    Preprocess(preprocess::PreprocessArgs),
    /// Describe a take or alignment file.
    Info(info::InfoArgs),
    /// Corpora: generate the virtual actors' (synthetic), import recorded takes, or summarise one.
    #[command(subcommand)]
    Corpus(corpus::CorpusCommand),
    /// Marker layouts: infer one for an unknown marker set, or describe one.
    #[command(subcommand)]
    Layout(layout::LayoutCommand),
    /// Perceptual Outcome Vectors (Eq. 1) from viewer ratings.
    Pov(pov::PovArgs),
    /// Write a self-contained HTML page that plays a take in 3D.
    View(view::ViewArgs),
    /// Build FacePEM (Section 4) from a corpus and its ratings.
    Train(train::TrainArgs),
    /// Score takes with FacePEM: perceived emotion and expressiveness.
    Score(train::ScoreArgs),
    /// Segment the face by how alike its markers move \[JTDP03\], against the layout's regions.
    Segment(train::SegmentArgs),
    /// The motion-node database of the synthesis (Section 5.1).
    #[command(subcommand)]
    Db(synth::DbCommand),
    /// Synthesise expressive speech motion from a transcript or text (Section 5.1, Eq. 6).
    Synth(Box<synth::SynthArgs>),
    /// Synthesise with both emotion costs (Eq. 7 label, Eq. 8 FacePEM) and compare.
    Compare(Box<synth::CompareArgs>),
    /// User studies (Section 5.3): the analysis of Fig. 11.
    #[command(subcommand)]
    Study(study::StudyCommand),
    /// Edit a take with a live expressiveness cue (Section 5.2): apply an operation list, or --serve the editor page.
    Edit(Box<edit::EditArgs>),
    /// Measure the synthesis against ground truth: lip-vertex error, aperture, closure, emotion.
    Eval(Box<eval::EvalArgs>),
    /// ARKit blendshapes: build the basis clips are solved on (`convert clip.arkit.csv` solves).
    #[command(subcommand)]
    Arkit(arkit::ArkitCommand),
}

pub fn run(cli: Cli) -> Result<()> {
    // Runs killed outright (SIGKILL, power loss) leave temporaries in the cache.
    facepem::output::remove_stale_temporaries(&facepem::corpus::cache_root());
    match cli.command {
        Command::Convert(a) => convert::run(a),
        Command::Preprocess(a) => preprocess::run(a),
        Command::Info(a) => info::run(a),
        Command::Corpus(c) => corpus::run(c),
        Command::Layout(c) => layout::run(c),
        Command::Pov(a) => pov::run(a),
        Command::View(a) => view::run(a),
        Command::Train(a) => train::run_train(a),
        Command::Score(a) => train::run_score(a),
        Command::Segment(a) => train::run_segment(a),
        Command::Db(c) => synth::run_db(c),
        Command::Synth(a) => synth::run_synth(*a),
        Command::Compare(a) => synth::run_compare(*a),
        Command::Eval(a) => eval::run(*a),
        Command::Edit(a) => edit::run(*a),
        Command::Study(c) => study::run(c),
        Command::Arkit(c) => arkit::run(c),
    }
}

/// The flag of each library setting, for error messages.
pub const FLAGS: &[(&str, &str)] = &[
    ("actors", "--actors"),
    ("raters", "--raters"),
    ("sentences", "--sentences"),
    ("order", "--order"),
    ("step", "--step"),
    ("gaps.max_gap_s", "--max-gap"),
    ("blend_s", "--blend"),
    ("shift_s", "--shift"),
    ("spread_s", "--spread"),
    ("weights.phoneme", "--w-phoneme"),
    ("weights.emotion", "--c"),
    ("weights.key", "--w-key"),
    ("weights.smooth", "--w-smooth"),
    ("weights.velocity_s", "--velocity-time"),
    ("weights.max_candidates", "--max-candidates"),
    ("emotion", "--emotion"),
    ("text", "--text"),
    ("window_s", "--window"),
    ("out", "--out"),
    ("report", "--report"),
    ("key_shape", "--key-shape"),
    ("shard", "--shard"),
    ("format", "--format"),
    ("emotion_cost", "--emotion-cost"),
    ("tier", "--tier"),
    ("fps", "--fps"),
    ("c3d_storage", "--c3d-scale"),
    ("truth", "--truth"),
    ("gaps.allow_long", "--allow-gaps"),
    ("layout", "--layout"),
    ("default_actor", "--actor"),
    ("db", "--db"),
    ("force", "--force"),
    ("threshold", "--threshold"),
    ("model", "--model"),
];

/// Prints a report as pretty JSON on stdout.
fn print_json<T: serde::Serialize>(value: &T) -> Result<()> {
    let s =
        serde_json::to_string_pretty(value).map_err(|e| facepem::Error::Internal(e.to_string()))?;
    println!("{s}");
    Ok(())
}

/// Flags for reading takes, shared by every command that reads them.
#[derive(clap::Args)]
struct TakeInputArgs {
    /// Input take format when the extension does not tell (`openface` for OpenFace 2.x CSV).
    #[arg(long, value_name = "FORMAT")]
    from: Option<String>,
    /// Frame rate for CSV input instead of deriving it from the time column.
    #[arg(long, allow_negative_numbers = true)]
    fps: Option<f64>,
}

impl TakeInputArgs {
    fn resolve(
        &self,
    ) -> Result<(
        Option<facepem::mocap::TakeFormat>,
        facepem::mocap::ReadOptions,
    )> {
        use facepem::Error;
        let from = self
            .from
            .as_deref()
            .map(|f| {
                facepem::mocap::TakeFormat::from_name(f).ok_or_else(|| {
                    Error::invalid(format!(
                        "--from: unknown format '{f}' (c3d, trc, csv, json, openface)"
                    ))
                })
            })
            .transpose()?;
        if let Some(fps) = self.fps.filter(|f| !(f.is_finite() && *f > 0.0)) {
            return Err(Error::invalid(format!("--fps must be positive, got {fps}")));
        }
        Ok((from, facepem::mocap::ReadOptions { fps: self.fps }))
    }
}

/// `--c3d-scale MM`: integer C3D with that many mm per unit, else float.
fn c3d_storage(scale: Option<f64>) -> Result<facepem::mocap::PointStorage> {
    use facepem::mocap::PointStorage;
    match scale {
        Some(s) if s.is_finite() && s > 0.0 => Ok(PointStorage::Integer(s)),
        Some(s) => Err(facepem::Error::invalid(format!(
            "--c3d-scale must be positive, got {s}"
        ))),
        None => Ok(PointStorage::Float),
    }
}

/// Flags for reading alignments.
#[derive(clap::Args)]
struct AlignmentArgs {
    /// TextGrid tier holding the phones [default: phones, or a grid's only tier].
    #[arg(long)]
    tier: Option<String>,
    /// Sample rate of TIMIT .PHN offsets, Hz.
    #[arg(long, default_value_t = 16000.0)]
    sample_rate: f64,
}

impl AlignmentArgs {
    fn options(&self) -> Result<facepem::phoneme::formats::AlignmentOptions> {
        if !(self.sample_rate.is_finite() && self.sample_rate > 0.0) {
            return Err(facepem::Error::invalid(format!(
                "--sample-rate must be positive, got {}",
                self.sample_rate
            )));
        }
        Ok(facepem::phoneme::formats::AlignmentOptions {
            tier: self.tier.clone(),
            sample_rate: self.sample_rate,
        })
    }
}

/// A message as one short, printable line: control characters (from a
/// binary file's bytes) escaped, and at most 400 characters.
pub fn printable(msg: &str) -> String {
    let escaped: String = msg
        .chars()
        .flat_map(|c| {
            if c.is_control() {
                c.escape_default().collect::<Vec<_>>()
            } else {
                vec![c]
            }
        })
        .collect();
    match escaped.char_indices().nth(400) {
        Some((i, _)) => format!("{}…", &escaped[..i]),
        None => escaped,
    }
}
