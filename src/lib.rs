//! # facepem
//!
//! Perceptually guided expressive facial animation after Deng & Ma,
//! "Perceptually Guided Expressive Facial Animation" (SCA 2008).
//!
//! The library follows the paper's pipeline, top to bottom:
//!
//! 1. **Mocap in** — [`layout`] (which markers, which of the six facial
//!    regions), [`take`] (marker trajectories with gaps and metadata),
//!    [`mocap`] (C3D, TRC, CSV, JSON, OpenFace CSV), [`phoneme`] (inventory,
//!    visemes, alignments in TextGrid, HTK `.lab`, TIMIT `.PHN`, JSON) and
//!    [`audio`] (WAV).
//! 2. **Preprocessing** (Section 3) — [`preprocess`]: head-motion removal,
//!    gap filling and cross-actor alignment with Horn's closed form \[HHN88\].
//! 3. **Virtual actors** — [`corpus`]: the embedded, synthetic stand-in for the
//!    paper's capture session and viewer study: takes, alignments, emotion
//!    labels and a rater panel; [`study`] reads ratings and computes the
//!    Perceptual Outcome Vectors of Eq. 1. [`emotion`] names the three
//!    emotions and holds one score per emotion ([`emotion::EmotionScores`],
//!    the one POV type everything reports).
//! 4. **FacePEM** (Section 4) — [`regions`] (region PCA, the LRC), [`lds`]
//!    (Eq. 2 and the closeness of Eqs. 3–4), [`metric`] (the OMV, or FacePEM+'s
//!    features read against each actor's neutral face; the regressors to the
//!    POV compared by Eq. 5, training, the model file, scoring) and
//!    [`segment`] (motion-based face segmentation after \[JTDP03\]).
//! 5. **Synthesis** (Section 5.1) — [`synth`]: the motion-node database with
//!    each node's cached FacePEM POV, targets from transcripts or text, the
//!    search cost of Eq. 6 with the pluggable emotion costs of Eqs. 7–8, the
//!    exact Viterbi search, and the blend of the chosen nodes' own markers
//!    with every lip closure kept; [`synth::job`] is one synthesis from
//!    options to written clip (which `synth`, `compare` and
//!    [`synth::batch`] share); [`eval`] measures it against ground truth
//!    (lip-vertex error, aperture, closure) beside the baselines a user would
//!    otherwise pick.
//! 6. **Editing** (Section 5.2) — [`edit`]: operations on a take's LRC
//!    (emotion, scale, weight, move, copy) with FacePEM's POV as a live cue
//!    after each, as an operation list or a page in the browser.
//! 7. **User studies** (Sections 4.1, 5.3) — [`study`]: a plan's clips exported
//!    as blind stimuli with counterbalanced orders, the rating page on
//!    SQLite, a rehearsal with simulated viewers who see only the motion,
//!    and the analysis of Fig. 11 (Eq. 1, one-way ANOVA).
//!
//! [`view`] writes the 3D HTML viewer, [`gltf`] glTF 2.0 for animation tools,
//! and [`clip`] every format a clip is written in; [`sample`] makes small synthetic takes
//! for tests and benchmarks; [`output`] writes files atomically; [`error`]
//! holds the typed errors.

pub mod arkit;
pub mod audio;
pub mod clip;
pub mod corpus;
pub mod edit;
pub mod emotion;
pub mod error;
pub mod eval;
pub mod gltf;
mod http;
pub mod input;
pub mod layout;
pub mod lds;
pub mod metric;
pub mod mocap;
pub mod output;
pub mod phoneme;
pub mod preprocess;
pub mod regions;
pub mod sample;
pub mod segment;
pub mod study;
pub mod synth;
pub mod take;
pub mod view;

pub use error::{Error, Result};
pub use layout::{MarkerLayout, Region};
pub use take::{Emotion, Take, TakeMeta};
