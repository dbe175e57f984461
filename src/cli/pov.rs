//! `facepem pov RATINGS`

use super::print_json;
use facepem::error::Result;
use facepem::study::{Pov, povs, read_ratings};
use serde::Serialize;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct PovArgs {
    /// Ratings CSV (participant,clip,emotion,expressiveness); default: the embedded corpus's.
    ratings: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct ClipPov {
    clip: String,
    pov: Pov,
}

pub fn run(a: PovArgs) -> Result<()> {
    let ratings = match &a.ratings {
        Some(p) => read_ratings(p)?,
        None => super::corpus::default_corpus()?.ratings()?,
    };
    let out: Vec<ClipPov> = povs(&ratings)
        .into_iter()
        .map(|(clip, pov)| ClipPov { clip, pov })
        .collect();
    if a.json {
        return print_json(&out);
    }
    println!(
        "{:<28} {:>6} {:>6} {:>6} {:>6}",
        "clip", "happy", "angry", "sad", "n/a"
    );
    for c in &out {
        println!(
            "{:<28} {:>6.2} {:>6.2} {:>6.2} {:>6.2}",
            c.clip, c.pov.emotions.happy, c.pov.emotions.angry, c.pov.emotions.sad, c.pov.na
        );
    }
    Ok(())
}
