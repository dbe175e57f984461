//! Viewer ratings CSV.

use crate::error::{ParseError, Result};
use crate::take::Emotion;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::io::Write;
use std::path::Path;

/// What a viewer saw: one of the three emotions or none (N/A).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Perceived {
    Happy,
    Angry,
    Sad,
    Na,
}

impl Perceived {
    pub const ALL: [Perceived; 4] = [
        Perceived::Happy,
        Perceived::Angry,
        Perceived::Sad,
        Perceived::Na,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Perceived::Happy => "happy",
            Perceived::Angry => "angry",
            Perceived::Sad => "sad",
            Perceived::Na => "na",
        }
    }

    pub fn parse(s: &str) -> Option<Perceived> {
        match s.trim().to_ascii_lowercase().as_str() {
            "na" | "n/a" | "none" => Some(Perceived::Na),
            other => Emotion::parse(other).map(Perceived::from),
        }
    }
}

impl From<Emotion> for Perceived {
    fn from(e: Emotion) -> Self {
        match e {
            Emotion::Happy => Perceived::Happy,
            Emotion::Angry => Perceived::Angry,
            Emotion::Sad => Perceived::Sad,
        }
    }
}

/// One viewer's judgement of one clip.
#[derive(Debug, Clone, PartialEq)]
pub struct Rating {
    pub participant: String,
    pub clip: String,
    pub emotion: Perceived,
    /// 1 ("very little emotion") to 10 ("full emotion").
    pub expressiveness: u8,
}

/// Reads a ratings CSV; each participant rates each clip at most once.
pub fn read_ratings(path: &Path) -> Result<Vec<Rating>> {
    let bytes = crate::input::read_limited(path, crate::input::MAX_DATA_BYTES)?;
    parse_ratings(&bytes).map_err(|e| e.in_file(path))
}

/// Ratings from a CSV file's bytes.
pub fn parse_ratings(bytes: &[u8]) -> Result<Vec<Rating>, ParseError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let mut lines = crate::input::Lines::new(bytes);
    let header = rdr
        .headers()
        .map_err(|e| ParseError::at_line(1, e.to_string()))?
        .clone();
    let col = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            ParseError::at_line(
                1,
                format!("no '{name}' column (expected participant,clip,emotion,expressiveness)"),
            )
        })
    };
    let (p, c, e, x) = (
        col("participant")?,
        col("clip")?,
        col("emotion")?,
        col("expressiveness")?,
    );
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = rec?;
        let line = lines.of(rec.position());
        let field = |i: usize| rec.get(i).unwrap_or("");
        let emotion = Perceived::parse(field(e)).ok_or_else(|| {
            ParseError::at_line(
                line,
                format!("emotion '{}' is not happy, angry, sad or na", field(e)),
            )
        })?;
        let expressiveness = field(x)
            .parse::<u8>()
            .ok()
            .filter(|v| (1..=10).contains(v))
            .ok_or_else(|| {
                ParseError::at_line(
                    line,
                    format!(
                        "expressiveness '{}' is not a whole number from 1 to 10",
                        field(x)
                    ),
                )
            })?;
        let (participant, clip) = (field(p).to_string(), field(c).to_string());
        if participant.is_empty() || clip.is_empty() {
            return Err(ParseError::at_line(
                line,
                "participant and clip must not be empty",
            ));
        }
        if !seen.insert((participant.clone(), clip.clone())) {
            return Err(ParseError::at_line(
                line,
                format!("participant '{participant}' rates clip '{clip}' twice"),
            ));
        }
        out.push(Rating {
            participant,
            clip,
            emotion,
            expressiveness,
        });
    }
    if out.is_empty() {
        return Err(ParseError::at_line(
            2,
            "no ratings: the file has a header but no rows",
        ));
    }
    Ok(out)
}

/// Writes ratings as CSV (fields quoted where they need it).
pub fn write_ratings(ratings: &[Rating], w: &mut dyn Write) -> std::io::Result<()> {
    let mut out = csv::Writer::from_writer(w);
    out.write_record(["participant", "clip", "emotion", "expressiveness"])?;
    for r in ratings {
        out.write_record([
            r.participant.as_str(),
            r.clip.as_str(),
            r.emotion.name(),
            &r.expressiveness.to_string(),
        ])?;
    }
    out.flush()
}
