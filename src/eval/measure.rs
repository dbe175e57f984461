//! What a viewer of lip sync notices, as numbers computed on a clip against
//! its ground truth: the mouth's shape (lip-vertex error), how far the lips
//! part (inner-lip aperture), and whether they meet on /p b m/.
//!
//! ```
//! use facepem::eval::measure::{pearson, rmse};
//! assert!((pearson(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.5]) - 0.99795).abs() < 1e-4);
//! assert!((rmse(&[0.0, 0.0], &[3.0, 4.0]) - 12.5f64.sqrt()).abs() < 1e-12);
//! ```

use crate::layout::Lips;
use crate::phoneme::Segment;

/// A clip to measure: every layout marker of every frame (normalised frame,
/// frame-major) and the rest face of the actor it is shown on.
pub struct Clip {
    pub positions: Vec<f64>,
    pub rest: Vec<f64>,
    /// The actor's neutral face, which FacePEM reads the clip against.
    pub neutral: Vec<[f64; 3]>,
}

impl Clip {
    pub fn frames(&self) -> usize {
        self.positions.len() / self.rest.len().max(1)
    }

    pub fn frame(&self, f: usize) -> &[f64] {
        let w = self.rest.len();
        &self.positions[f * w..(f + 1) * w]
    }

    /// Inner-lip aperture of every frame, mm.
    pub fn aperture(&self, lips: &Lips) -> Vec<f64> {
        (0..self.frames())
            .map(|f| lips.aperture(self.frame(f)))
            .collect()
    }
}

/// Lip-vertex error: per frame the largest distance between the two clips'
/// `markers`, each taken as displacement from its own rest face (so that
/// the face shape of different actors is not counted), mean over the common
/// frames, mm.
pub fn lve(a: &Clip, b: &Clip, markers: &[usize]) -> f64 {
    let e = lve_frames(a, b, markers);
    e.iter().sum::<f64>() / e.len().max(1) as f64
}

/// The lip-vertex error of each common frame (see [`lve`]), mm.
pub fn lve_frames(a: &Clip, b: &Clip, markers: &[usize]) -> Vec<f64> {
    let n = a.frames().min(b.frames());
    let worst = |f: usize| {
        let (x, y) = (a.frame(f), b.frame(f));
        markers
            .iter()
            .map(|&j| {
                (0..3)
                    .map(|c| {
                        let i = 3 * j + c;
                        ((x[i] - a.rest[i]) - (y[i] - b.rest[i])).powi(2)
                    })
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
    };
    (0..n).map(worst).collect()
}

/// Root-mean-square difference over the common length.
pub fn rmse(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let s: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    (s / n.max(1) as f64).sqrt()
}

/// Pearson correlation over the common length (NaN when either is constant).
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mean = |x: &[f64]| x.iter().sum::<f64>() / n as f64;
    let (ma, mb) = (mean(a), mean(b));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    sab / (saa * sbb).sqrt()
}

/// Output frames `[a, b)` of a segment at `fps`, within `n` frames.
pub fn frames_of(s: &Segment, fps: f64, n: usize) -> std::ops::Range<usize> {
    let f = |t: f64| ((t * fps).round().max(0.0) as usize).min(n);
    f(s.start)..f(s.end)
}

/// The lips are closed in a bilabial when their smallest aperture inside the
/// segment is at most this, mm.
pub const CLOSED_MM: f64 = 1.0;

/// Lips have passed through each other where the aperture is below this, mm.
pub const CROSSED_MM: f64 = -1.0;

/// For each segment `is_bilabial` accepts, the aperture of its frame closest
/// to closed (smallest in magnitude).
pub fn closure_gaps(
    aperture: &[f64],
    segments: &[Segment],
    fps: f64,
    is_bilabial: impl Fn(&Segment) -> bool,
) -> Vec<f64> {
    segments
        .iter()
        .filter(|s| is_bilabial(s))
        .filter_map(|s| {
            aperture[frames_of(s, fps, aperture.len())]
                .iter()
                .map(|a| a.abs())
                .reduce(f64::min)
        })
        .collect()
}

/// Mean aperture over the frames of the segments `keep` accepts (NaN if none).
pub fn mean_aperture(
    aperture: &[f64],
    segments: &[Segment],
    fps: f64,
    keep: impl Fn(&Segment) -> bool,
) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for seg in segments.iter().filter(|s| keep(s)) {
        for &x in &aperture[frames_of(seg, fps, aperture.len())] {
            s += x;
            n += 1;
        }
    }
    s / n as f64
}

/// RMS over `markers` (mm per marker) of the difference between two frames.
pub fn step(a: &[f64], b: &[f64], markers: &[usize]) -> f64 {
    let s: f64 = markers
        .iter()
        .flat_map(|&j| (0..3).map(move |c| (a[3 * j + c] - b[3 * j + c]).powi(2)))
        .sum();
    (s / markers.len().max(1) as f64).sqrt()
}

/// RMS over `markers` of the second difference `a − 2b + c`.
pub fn bend(a: &[f64], b: &[f64], c: &[f64], markers: &[usize]) -> f64 {
    let s: f64 = markers
        .iter()
        .flat_map(|&j| {
            (0..3).map(move |k| {
                let i = 3 * j + k;
                (a[i] - 2.0 * b[i] + c[i]).powi(2)
            })
        })
        .sum();
    (s / markers.len().max(1) as f64).sqrt()
}

/// The value at quantile `q` (0–1) of `v`, by the nearest rank below.
pub fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q) as usize]
}
