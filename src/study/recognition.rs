//! Recognition: how often viewers, by plurality vote, name the emotion a
//! clip was meant to show — per emotion and intended level, the figure
//! CREMA-D reports for its face-only ratings.
//!
//! ```
//! use facepem::study::{Perceived, Rating, plurality};
//! let r = |p: &str, e| Rating { participant: p.into(), clip: "c".into(), emotion: e, expressiveness: 5 };
//! let votes = plurality(&[r("a", Perceived::Sad), r("b", Perceived::Na), r("c", Perceived::Na)]);
//! assert_eq!(votes["c"], Some(Perceived::Na));
//! let tie = plurality(&[r("a", Perceived::Sad), r("b", Perceived::Na)]);
//! assert_eq!(tie["c"], None);
//! ```

use super::{Perceived, Rating};
use crate::take::Emotion;
use serde::Serialize;
use std::collections::BTreeMap;

/// Per clip, the answer most viewers gave (`None` on a tie).
pub fn plurality(ratings: &[Rating]) -> BTreeMap<String, Option<Perceived>> {
    let mut votes: BTreeMap<&str, [usize; 4]> = BTreeMap::new();
    for r in ratings {
        let k = match r.emotion {
            Perceived::Happy => 0,
            Perceived::Angry => 1,
            Perceived::Sad => 2,
            Perceived::Na => 3,
        };
        votes.entry(&r.clip).or_default()[k] += 1;
    }
    let answers = [
        Perceived::Happy,
        Perceived::Angry,
        Perceived::Sad,
        Perceived::Na,
    ];
    votes
        .into_iter()
        .map(|(clip, v)| {
            let max = *v.iter().max().unwrap_or(&0);
            let at: Vec<usize> = (0..4).filter(|&k| v[k] == max).collect();
            (clip.to_string(), (at.len() == 1).then(|| answers[at[0]]))
        })
        .collect()
}

/// Intended level classes, as CREMA-D's LO / MD / HI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    Low,
    Medium,
    High,
}

impl Level {
    pub const ALL: [Level; 3] = [Level::Low, Level::Medium, Level::High];

    /// The class of an intended level on 0–1: below 0.45, below 0.75, above.
    pub fn of(level: f64) -> Level {
        if level < 0.45 {
            Level::Low
        } else if level < 0.75 {
            Level::Medium
        } else {
            Level::High
        }
    }
}

/// Recognition rates (0–1) by emotion (happy, angry, sad) and level, and overall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Recognition {
    pub by_level: [[f64; 3]; 3],
    pub all: [f64; 3],
}

/// The share of `clips` (id, intended emotion, intended level 0–1) whose
/// plurality answer is the intended emotion.
pub fn recognition(ratings: &[Rating], clips: &[(String, Emotion, f64)]) -> Recognition {
    let votes = plurality(ratings);
    let mut cells = [[(0usize, 0usize); 4]; 3];
    for (id, e, level) in clips {
        let hit = votes.get(id).copied().flatten() == Some(Perceived::from(*e));
        for slot in [Level::of(*level) as usize, 3] {
            let c = &mut cells[*e as usize][slot];
            c.0 += 1;
            c.1 += usize::from(hit);
        }
    }
    let rate = |c: (usize, usize)| c.1 as f64 / c.0.max(1) as f64;
    Recognition {
        by_level: cells.map(|row| [rate(row[0]), rate(row[1]), rate(row[2])]),
        all: cells.map(|row| rate(row[3])),
    }
}

/// CREMA-D's face-only ratings (Cao et al. 2014; ODbL 1.0 / DbCL 1.0), the
/// same figure: clips whose plurality vote is the intended emotion, the
/// votes for neutral, disgust and fear pooled into N/A (the paper's four
/// answers), happy / angry / sad by LO / MD / HI, and over all their clips.
/// Derived from `tabulatedVotes.csv` (rows whose id starts with 2, the
/// face-only modality); a test recomputes it where `../shared/data` is present.
pub const CREMA_D_FACE: Recognition = Recognition {
    by_level: [[0.92, 0.98, 0.98], [0.12, 0.44, 0.87], [0.15, 0.23, 0.29]],
    all: [0.95, 0.58, 0.23],
};
