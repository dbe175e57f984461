//! Articulation: per-phoneme targets (`phonemes/articulation.txt`) blended by
//! Cohen–Massaro dominance functions, then driven through a critically damped
//! second-order system per articulator (muscle and tissue dynamics).
//!
//! For parameter `p`, segment `s` with target `T[s,p]`, centre `c[s]` and
//! dominance `D[s,p](t) = α[s,p] · exp(−|t − c[s]| / reach)` (the reach is the
//! segment's anticipatory one before its centre and its carry-over one after),
//! the blended target is `Σ D·T / Σ D`. High lip dominance on P/B/M and
//! a pressed-lips target below zero make the lips meet in every bilabial.

use super::script::TimedPhone;
use crate::phoneme::{Phoneme, inventory};
use std::sync::OnceLock;

/// Articulatory parameters, in this order.
pub const JAW: usize = 0;
pub const APERTURE: usize = 1;
pub const ROUND: usize = 2;
pub const SPREAD: usize = 3;
pub const TUCK: usize = 4;
pub const N_PARAMS: usize = 5;

/// Values at rest (silence): jaw 1 mm, lips 1 mm apart, neutral.
pub const REST: [f64; N_PARAMS] = [1.0, 1.0, 0.0, 0.0, 0.0];

/// One phoneme's line of the articulation table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArticulatoryTarget {
    pub value: [f64; N_PARAMS],
    pub dominance_lips: f64,
    pub dominance_shape: f64,
    pub dominance_jaw: f64,
    pub reach_before_s: f64,
    pub reach_after_s: f64,
}

impl ArticulatoryTarget {
    fn dominance(&self, param: usize) -> f64 {
        match param {
            JAW => self.dominance_jaw,
            ROUND | SPREAD => self.dominance_shape,
            _ => self.dominance_lips,
        }
    }
}

/// The articulation table, indexed by [`Phoneme::index`].
pub fn table() -> &'static [ArticulatoryTarget] {
    static T: OnceLock<Vec<ArticulatoryTarget>> = OnceLock::new();
    T.get_or_init(|| {
        parse(include_str!("../../phonemes/articulation.txt"))
            .unwrap_or_else(|e| panic!("articulation.txt: {e}"))
    })
}

fn parse(text: &str) -> Result<Vec<ArticulatoryTarget>, String> {
    let mut lines = text.lines();
    if lines.next() != Some("format facepem-articulation 1") {
        return Err("first line must be 'format facepem-articulation 1'".into());
    }
    let mut table: Vec<Option<ArticulatoryTarget>> = vec![None; inventory().len()];
    for line in lines.filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#')) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let p = Phoneme::parse(f[0]).ok_or(format!("unknown phoneme {}", f[0]))?;
        let v: Vec<f64> = f[1..]
            .iter()
            .map(|x| {
                x.parse::<f64>()
                    .map_err(|_| format!("bad number in: {line}"))
            })
            .collect::<Result<_, _>>()?;
        let [
            jaw,
            aper,
            round,
            spread,
            tuck,
            dlip,
            dshape,
            djaw,
            pre,
            post,
        ] = v[..]
        else {
            return Err(format!("expected 10 numbers: {line}"));
        };
        table[p.index()] = Some(ArticulatoryTarget {
            value: [jaw, aper, round, spread, tuck],
            dominance_lips: dlip,
            dominance_shape: dshape,
            dominance_jaw: djaw,
            reach_before_s: pre / 1000.0,
            reach_after_s: post / 1000.0,
        });
    }
    table
        .into_iter()
        .enumerate()
        .map(|(i, t)| t.ok_or(format!("no line for phoneme #{i}")))
        .collect()
}

/// Blends the targets of `phones` into per-frame parameter tracks.
/// `target_of(i)` gives segment `i`'s (possibly emotion-adjusted) target.
pub fn coarticulate(
    phones: &[TimedPhone],
    n_frames: usize,
    fps: f64,
    target_of: impl Fn(usize) -> [f64; N_PARAMS],
) -> [Vec<f64>; N_PARAMS] {
    let targets: Vec<[f64; N_PARAMS]> = (0..phones.len()).map(target_of).collect();
    let info: Vec<&ArticulatoryTarget> =
        phones.iter().map(|p| &table()[p.phoneme.index()]).collect();
    let mut out: [Vec<f64>; N_PARAMS] = std::array::from_fn(|_| Vec::with_capacity(n_frames));
    let mut first = 0;
    for f in 0..n_frames {
        let t = f as f64 / fps;
        // Only segments within a second matter: exp(−1 s / 140 ms) is negligible.
        while first < phones.len() && phones[first].end < t - 1.0 {
            first += 1;
        }
        let mut num = [0.0; N_PARAMS];
        let mut den = [0.0; N_PARAMS];
        for s in first..phones.len() {
            if phones[s].start > t + 1.0 {
                break;
            }
            let tau = t - phones[s].centre();
            let reach = if tau < 0.0 {
                info[s].reach_before_s
            } else {
                info[s].reach_after_s
            };
            let shape = (-tau.abs() / reach).exp();
            for p in 0..N_PARAMS {
                let d = info[s].dominance(p) * shape;
                num[p] += d * targets[s][p];
                den[p] += d;
            }
        }
        for p in 0..N_PARAMS {
            out[p].push(if den[p] > 1e-12 {
                num[p] / den[p]
            } else {
                REST[p]
            });
        }
    }
    out
}

/// Drives `target` through `x'' = ω²(u − x) − 2ω x'` (critically damped, natural
/// frequency `hz`), starting at rest on the first target.
pub fn muscle_filter(target: &[f64], fps: f64, hz: f64) -> Vec<f64> {
    const SUBSTEPS: usize = 8;
    let w = std::f64::consts::TAU * hz;
    let dt = 1.0 / (fps * SUBSTEPS as f64);
    let mut x = target.first().copied().unwrap_or(0.0);
    let mut v = 0.0;
    target
        .iter()
        .map(|&u| {
            for _ in 0..SUBSTEPS {
                v += dt * (w * w * (u - x) - 2.0 * w * v);
                x += dt * v;
            }
            x
        })
        .collect()
}
