//! `facepem study analyze DIR`: Eq. 1 per clip and the ANOVAs of Fig. 11.

use super::print_json;
use facepem::error::Result;
use facepem::study::analysis::{StudyKey, analyze};
use facepem::study::{fig11, read_ratings};
use std::path::PathBuf;

#[derive(clap::Subcommand)]
pub enum StudyCommand {
    /// POV per clip (Eq. 1) and a one-way ANOVA between conditions per application and emotion (Fig. 11).
    Analyze(AnalyzeArgs),
}

#[derive(clap::Args)]
pub struct AnalyzeArgs {
    /// The study folder: its private `key.json` (`facepem-study-key` 1).
    dir: PathBuf,
    /// The ratings (`participant,clip,emotion,expressiveness`) [default: DIR/ratings.csv].
    #[arg(long)]
    ratings: Option<PathBuf>,
    /// Write the Fig. 11 plots (SVG) into this folder.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// Print the analysis as JSON on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(c: StudyCommand) -> Result<()> {
    let StudyCommand::Analyze(a) = c;
    let key = StudyKey::load(&a.dir.join("key.json"))?;
    let ratings = read_ratings(
        &a.ratings
            .clone()
            .unwrap_or_else(|| a.dir.join("ratings.csv")),
    )?;
    let analysis = analyze(&key, &ratings)?;
    let plots = a.plot.as_deref().map(|d| fig11(&analysis, d)).transpose()?;
    if a.json {
        return print_json(&analysis);
    }
    println!(
        "{:<10} {:<6} {:<28} {:>8} {:>8} {:>10} {:>6}",
        "application", "emotion", "mean score per condition", "F", "df", "p", "eta2"
    );
    for c in &analysis.anova {
        let means: Vec<String> = c.means.iter().map(|(k, m)| format!("{k} {m:.2}")).collect();
        println!(
            "{:<10} {:<6} {:<28} {:>8.3} {:>8} {:>10.4} {:>6.3}",
            c.application,
            c.emotion.name(),
            means.join(", "),
            c.f,
            format!("{},{}", c.df[0], c.df[1]),
            c.p,
            c.eta2
        );
    }
    println!("{} clips, {} ratings", analysis.pov.len(), ratings.len());
    for p in plots.iter().flatten() {
        println!("wrote {}", p.display());
    }
    Ok(())
}
