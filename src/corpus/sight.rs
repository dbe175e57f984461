//! What the simulated viewers see of each emotion in *any* motion — a clip
//! synthesised, edited or recorded — from its markers alone.
//!
//! The generator knows what each expression added to a take
//! ([`super::take_gen::GeneratedTake::visible`]); a viewer of another clip
//! does not, but knows the person's face at rest. So here the evidence of
//! emotion `e` is the mean projection of the face's displacement from the
//! actor's neutral face on the emotion's prototype, against how much the
//! actor's neutral speech moves along it anyway and a glance's resolution:
//! `mean((x − n)·p_e) / √(sd_neutral(x·p_e)² + GLANCE²)` — the generator's
//! measure with the neutral take standing in for the same speech without
//! the expression. The actor is the one whose neutral face is nearest the
//! clip's mean face: a viewer recognises the person, not the condition.
//! Both takes are normalised by the same model ([`crate::metric::FacePem::normalise`]).

use super::take_gen::{GLANCE_MM, prototypes};
use crate::emotion::EmotionScores;
use crate::layout::{MarkerLayout, Role};
use crate::take::Take;

/// One actor's face at rest and the spread of their neutral speech along
/// each prototype.
struct Rest {
    actor: String,
    face: Vec<[f64; 3]>,
    spread: [f64; 3],
}

/// The viewers' sight: prototypes and the actors they know.
pub struct Sight {
    prototypes: [Vec<[f64; 3]>; 3],
    face: Vec<usize>,
    rests: Vec<Rest>,
}

impl Sight {
    /// From each actor's normalised neutral take.
    pub fn new(layout: &MarkerLayout, neutrals: &[(String, Take)]) -> Sight {
        let prototypes = prototypes(layout);
        let face: Vec<usize> = (0..layout.len())
            .filter(|&j| layout.markers[j].role == Role::Face)
            .collect();
        let rests = neutrals
            .iter()
            .map(|(actor, t)| {
                let rest = mean_frame(t);
                let proj: Vec<[f64; 3]> = (0..t.n_frames())
                    .map(|f| std::array::from_fn(|k| project(t, f, &prototypes[k], None)))
                    .collect();
                let n = proj.len().max(1) as f64;
                let spread = std::array::from_fn(|k| {
                    let m = proj.iter().map(|p| p[k]).sum::<f64>() / n;
                    (proj.iter().map(|p| (p[k] - m).powi(2)).sum::<f64>() / n).sqrt()
                });
                Rest {
                    actor: actor.clone(),
                    face: rest,
                    spread,
                }
            })
            .collect();
        Sight {
            prototypes,
            face,
            rests,
        }
    }

    /// The actor recognised in `take` (normalised) and how visible each
    /// emotion is in it; `None` when no actor is known.
    pub fn visible(&self, take: &Take) -> Option<(&str, EmotionScores)> {
        let mean = mean_frame(take);
        let rest = self.rests.iter().min_by(|a, b| {
            let d = |r: &Rest| {
                self.face
                    .iter()
                    .map(|&j| {
                        (0..3)
                            .map(|c| (mean[j][c] - r.face[j][c]).powi(2))
                            .sum::<f64>()
                    })
                    .sum::<f64>()
            };
            d(a).total_cmp(&d(b))
        })?;
        let n = take.n_frames().max(1) as f64;
        let x = std::array::from_fn(|k| {
            let p = &self.prototypes[k];
            let signal = (0..take.n_frames())
                .map(|f| project(take, f, p, Some(&rest.face)))
                .sum::<f64>()
                / n;
            signal / (rest.spread[k].powi(2) + GLANCE_MM * GLANCE_MM).sqrt()
        });
        Some((&rest.actor, EmotionScores::from_array(x)))
    }
}

/// Frame `f`'s projection on `p` (less `rest`'s); missing markers count as at rest.
fn project(t: &Take, f: usize, p: &[[f64; 3]], rest: Option<&[[f64; 3]]>) -> f64 {
    (0..t.n_markers().min(p.len()))
        .filter(|&j| t.is_valid(f, j))
        .map(|j| {
            let x = t.point(f, j);
            let r = rest.map_or([0.0; 3], |r| r[j]);
            (0..3).map(|c| (x[c] - r[c]) * p[j][c]).sum::<f64>()
        })
        .sum()
}

fn mean_frame(t: &Take) -> Vec<[f64; 3]> {
    (0..t.n_markers())
        .map(|j| {
            let (mut s, mut n) = ([0.0; 3], 0.0);
            for f in (0..t.n_frames()).filter(|&f| t.is_valid(f, j)) {
                let p = t.point(f, j);
                (0..3).for_each(|c| s[c] += p[c]);
                n += 1.0;
            }
            s.map(|v| v / f64::max(n, 1.0))
        })
        .collect()
}
