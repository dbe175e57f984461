//! User studies (Sections 4.1 and 5.3): viewer ratings and their analysis.
//!
//! Ratings are a CSV with columns `participant,clip,emotion,expressiveness`,
//! `emotion` one of `happy`, `angry`, `sad`, `na` (nonforced choice) and
//! `expressiveness` 1–10, the format of real study ratings and of the
//! simulated panel alike. [`povs`] turns them into Perceptual Outcome Vectors (Eq. 1).

pub mod analysis;
pub mod anova;
mod plot;
mod pov;
mod ratings;
mod recognition;

pub use plot::fig11;
pub use pov::{Pov, povs};
pub use ratings::{Perceived, Rating, parse_ratings, read_ratings, write_ratings};
pub use recognition::{CREMA_D_FACE, Level, Recognition, plurality, recognition};
