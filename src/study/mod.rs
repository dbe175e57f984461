//! User studies (Sections 4.1 and 5.3): a plan's stimuli, their viewers'
//! ratings and the analysis.
//!
//! [`plan`] → [`export`] (blind stimuli, [`order`]s, the private key) →
//! [`serve`] (the rating page, answers in [`responses`]) or [`simulate`] (a
//! rehearsal) → the ratings → [`analysis`] (Eq. 1, [`anova`], Fig. 11).
//!
//! Ratings are a CSV with columns `participant,clip,emotion,expressiveness`,
//! `emotion` one of `happy`, `angry`, `sad`, `na` (nonforced choice) and
//! `expressiveness` 1–10, the format of real study ratings and of the
//! simulated panel alike. [`povs`] turns them into Perceptual Outcome Vectors (Eq. 1).

pub mod analysis;
pub mod anova;
pub mod export;
pub mod order;
pub mod plan;
mod plot;
mod pov;
mod ratings;
mod recognition;
pub mod responses;
pub mod serve;
pub mod simulate;

pub use plot::fig11;
pub use pov::{Pov, povs};
pub use ratings::{Perceived, Rating, parse_ratings, read_ratings, write_ratings};
pub use recognition::{CREMA_D_FACE, Level, Recognition, plurality, recognition};
