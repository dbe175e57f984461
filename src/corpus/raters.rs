//! The simulated viewer panel of Section 4.1: each participant names the
//! emotion they perceive (happy, angry, sad or N/A, nonforced) and rates its
//! expressiveness 1–10.
//!
//! Viewers respond to what the motion shows, not to what was meant: the
//! evidence `x_e` of each emotion is its visibility in the rendered take
//! ([`super::take_gen::GeneratedTake::visible`]: the displacement the
//! expression produced on that actor's face, along the emotion's FACS
//! prototype, against the speech and noise moving along it anyway). A
//! Thurstonian choice model: viewer `j` gathers `z_e = legibility_e ·
//! sensitivity_j · x_e + ε` for each emotion against an N/A criterion
//! `τ_j`; the largest wins, if it clears the criterion. Lapses add the
//! occasional inattentive answer; the expressiveness given grows with the
//! visibility of the emotion named and saturates.
//!
//! The constants were set by a grid search so that the plurality vote of
//! the panel names the intended emotion as often, per emotion and intended
//! level, as CREMA-D's face-only raters do (Cao et al., IEEE Trans.
//! Affective Computing 2014; ODbL 1.0 / DbCL 1.0), with neutral, disgust and
//! fear pooled into N/A, the paper's fourth answer (`study::CREMA_D_FACE`),
//! over four virtual corpora (seeds 1–4, 288 takes). On the default corpus
//! (`facepem corpus stats`), low / medium / high:
//!
//! | | this panel | CREMA-D face-only |
//! |---|---|---|
//! | happy | 88 / 100 / 100% | 92 / 98 / 98% |
//! | angry | 0 / 50 / 75% | 12 / 44 / 87% |
//! | sad | 0 / 12 / 25% | 15 / 23 / 29% |
//!
//! Happy is legible at any level, anger needs a medium level, sadness is
//! mostly seen as no emotion: as in CREMA-D, and unlike the paper's own
//! study (Fig. 4, sad read at 9.7 of 10), whose rendering is not known.

use super::rng::{stream, tag};
use crate::emotion::{Emotion, EmotionScores};
use crate::study::{Perceived, Rating};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The constants of the panel (see the module documentation for how they
/// were set).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanelParams {
    /// Evidence per unit of visibility, per emotion.
    pub legibility: EmotionScores,
    /// Per-judgement evidence noise (s.d.).
    pub noise: f64,
    /// Mean N/A criterion: below it the viewer sees no emotion.
    pub criterion: f64,
    /// Spread of the criterion between viewers, relative (s.d. / mean).
    pub criterion_spread: f64,
    /// Spread of the viewers' sensitivity (s.d. around 1).
    pub sensitivity_sd: f64,
    pub na_lapse: f64,
    pub other_lapse: f64,
    /// Visibility at which the expressiveness a viewer gives is 1 − 1/e of the way up the scale.
    pub intensity_scale: f64,
}

impl Default for PanelParams {
    fn default() -> Self {
        PanelParams {
            legibility: EmotionScores::new(0.25, 0.02, 0.021),
            noise: 0.2,
            criterion: 0.2,
            criterion_spread: 0.6,
            sensitivity_sd: 0.3,
            na_lapse: 0.06,
            other_lapse: 0.02,
            intensity_scale: 5.0,
        }
    }
}

/// One simulated participant.
#[derive(Debug, Clone)]
pub struct Viewer {
    pub id: String,
    sensitivity: f64,
    criterion: f64,
    /// Personal offset of the expressiveness scale.
    bias: f64,
}

/// The panel of viewers.
#[derive(Debug, Clone)]
pub struct Panel {
    pub viewers: Vec<Viewer>,
    seed: u64,
    params: PanelParams,
}

impl Panel {
    pub fn new(seed: u64, n: usize) -> Panel {
        Panel::with_params(seed, n, PanelParams::default())
    }

    pub fn with_params(seed: u64, n: usize, params: PanelParams) -> Panel {
        // A spread is a size: a negative or non-finite one means none.
        let sd = |x: f64| if x.is_finite() { x.abs() } else { 0.0 };
        let mut rng = stream(seed, &[tag::PANEL]);
        let viewers = (0..n)
            .map(|j| Viewer {
                id: format!("p{:02}", j + 1),
                sensitivity: Normal::new(1.0f64, sd(params.sensitivity_sd))
                    .expect("finite")
                    .sample(&mut rng)
                    .max(0.3),
                criterion: Normal::new(
                    params.criterion,
                    sd(params.criterion_spread * params.criterion),
                )
                .expect("finite")
                .sample(&mut rng)
                .max(0.02),
                bias: Normal::new(0.0, 0.6).expect("finite").sample(&mut rng),
            })
            .collect();
        Panel {
            viewers,
            seed,
            params,
        }
    }

    /// Every viewer's rating of one clip whose expressed intensities
    /// (happy, angry, sad) are `x`. `clip_index` keys the random stream.
    pub fn rate(&self, clip: &str, clip_index: usize, x: EmotionScores) -> Vec<Rating> {
        let mut rng = stream(self.seed, &[tag::RATERS, clip_index as u64]);
        self.viewers
            .iter()
            .map(|v| rate_one(v, &self.params, clip, x, &mut rng))
            .collect()
    }
    /// Viewer `viewer`'s rating of one clip, on a random stream of its own
    /// (clip and viewer), so that viewers answering in any order, on any
    /// thread, give the same answers.
    pub fn rate_by(
        &self,
        viewer: usize,
        clip: &str,
        clip_index: usize,
        x: EmotionScores,
    ) -> Option<Rating> {
        let v = self.viewers.get(viewer)?;
        let mut rng = stream(
            self.seed,
            &[tag::RATERS, clip_index as u64, 1 + viewer as u64],
        );
        Some(rate_one(v, &self.params, clip, x, &mut rng))
    }
}

fn rate_one(
    v: &Viewer,
    p: &PanelParams,
    clip: &str,
    x: EmotionScores,
    rng: &mut ChaCha8Rng,
) -> Rating {
    let noise = Normal::new(0.0, p.noise).expect("finite");
    let (x, legibility) = (x.to_array(), p.legibility.to_array());
    let z: Vec<f64> = (0..3)
        .map(|k| legibility[k] * v.sensitivity * x[k] + noise.sample(rng))
        .collect();
    let best = (0..3).fold(0, |b, k| if z[k] > z[b] { k } else { b });
    let lapse = rng.random::<f64>();
    let choice = if lapse < p.na_lapse {
        None
    } else if lapse < p.na_lapse + p.other_lapse {
        Some((best + rng.random_range(1..3)) % 3)
    } else if z[best] > v.criterion {
        Some(best)
    } else {
        None
    };
    let jitter = Normal::new(0.0, 0.9).expect("finite").sample(rng);
    // How strong an emotion looks grows with how visible it is, saturating.
    let strength = |k: usize| 1.0 - (-x[k].max(0.0) * v.sensitivity / p.intensity_scale).exp();
    let (emotion, scale) = match choice {
        Some(k) => (
            Perceived::from(Emotion::ALL[k]),
            2.0 + 8.0 * strength(k) + v.bias + jitter,
        ),
        // "Very little emotion": N/A answers sit low on the scale.
        None => (Perceived::Na, 1.0 + 2.5 * strength(best) + v.bias + jitter),
    };
    Rating {
        participant: v.id.clone(),
        clip: clip.to_string(),
        emotion,
        expressiveness: scale.round().clamp(1.0, 10.0) as u8,
    }
}
