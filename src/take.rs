//! A motion-capture take: marker trajectories at a fixed frame rate, with
//! per-sample validity (gaps), metadata and an optional phoneme alignment.
//!
//! Positions are stored flat, frame-major (`frames × markers × xyz`, mm), so a
//! run of frames is one contiguous slice that later stages can read without
//! copying. Invalid samples hold 0.0 and are flagged in the validity mask.

use crate::phoneme::Alignment;
use serde::{Deserialize, Serialize};

pub use crate::emotion::Emotion;

/// What is known about a take besides its motion.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TakeMeta {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actor: Option<String>,
    /// Sentence identifier within the recording script.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sentence: Option<String>,
    /// The spoken text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub text: Option<String>,
    /// The intended (directed) emotion label.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emotion: Option<Emotion>,
    /// True for generated (not recorded) motion; carried into every output.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub synthetic: bool,
}

/// Marker trajectories of one take.
#[derive(Debug, Clone, PartialEq)]
pub struct Take {
    fps: f64,
    labels: Vec<String>,
    positions: Vec<f64>,
    valid: Vec<bool>,
    pub meta: TakeMeta,
    pub alignment: Option<Alignment>,
}

/// How far an alignment may run past the end of its take, seconds.
pub const ALIGNMENT_SLACK_S: f64 = 0.1;

/// No capture volume is larger than this (100 m): a coordinate beyond it is
/// a unit error or a corrupt file, and would overflow the arithmetic.
pub const MAX_COORDINATE_MM: f64 = 1e5;

impl Take {
    /// Builds a take; checks sizes, the frame rate, unique labels and that
    /// every valid coordinate is finite and within [`MAX_COORDINATE_MM`].
    /// Invalid samples are zeroed.
    pub fn new(
        fps: f64,
        labels: Vec<String>,
        mut positions: Vec<f64>,
        valid: Vec<bool>,
    ) -> Result<Take, String> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(format!("frame rate must be positive, found {fps}"));
        }
        let m = labels.len();
        if m == 0 {
            return Err("the take has no markers".into());
        }
        let mut seen = std::collections::HashSet::new();
        if let Some(dup) = labels.iter().find(|l| !seen.insert(l.as_str())) {
            return Err(format!("marker '{dup}' appears twice"));
        }
        if valid.is_empty() {
            return Err("the take has no frames".into());
        }
        if valid.len() % m != 0 || positions.len() != valid.len() * 3 {
            return Err(format!(
                "{} coordinates and {} validity flags do not fit {m} markers",
                positions.len(),
                valid.len()
            ));
        }
        for (k, &ok) in valid.iter().enumerate() {
            let p = &mut positions[3 * k..3 * k + 3];
            if !ok {
                p.fill(0.0);
            } else if let Some(bad) = p
                .iter()
                .find(|x| !x.is_finite() || x.abs() > MAX_COORDINATE_MM)
            {
                return Err(format!(
                    "frame {}, marker '{}': coordinate is {bad:.6e} mm (expected a finite number within ±{MAX_COORDINATE_MM:e} mm)",
                    k / m + 1,
                    labels[k % m]
                ));
            }
        }
        Ok(Take {
            fps,
            labels,
            positions,
            valid,
            meta: TakeMeta::default(),
            alignment: None,
        })
    }

    pub fn fps(&self) -> f64 {
        self.fps
    }

    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    pub fn n_markers(&self) -> usize {
        self.labels.len()
    }

    pub fn n_frames(&self) -> usize {
        self.valid.len() / self.labels.len()
    }

    /// Duration in seconds (frames / fps).
    pub fn duration(&self) -> f64 {
        self.n_frames() as f64 / self.fps
    }

    /// Attaches a phoneme alignment, which must end within the take (up to
    /// [`ALIGNMENT_SLACK_S`] later: audio often runs a little past the capture).
    pub fn attach_alignment(&mut self, alignment: Alignment) -> Result<(), String> {
        let (end, d) = (alignment.end(), self.duration());
        if end > d + ALIGNMENT_SLACK_S {
            return Err(format!(
                "the alignment ends at {end:.3} s, after the take ({d:.3} s)"
            ));
        }
        self.alignment = Some(alignment);
        Ok(())
    }

    pub fn marker_index(&self, name: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == name)
    }

    /// All coordinates, frame-major.
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }

    /// All validity flags, frame-major.
    pub fn validity(&self) -> &[bool] {
        &self.valid
    }

    /// Coordinates of frame `f` (`markers × 3`).
    pub fn frame(&self, f: usize) -> &[f64] {
        let w = 3 * self.labels.len();
        &self.positions[f * w..(f + 1) * w]
    }

    /// Coordinates of frames `range` (contiguous, `len × markers × 3`).
    pub fn frames(&self, range: std::ops::Range<usize>) -> &[f64] {
        let w = 3 * self.labels.len();
        &self.positions[range.start * w..range.end * w]
    }

    pub fn point(&self, f: usize, m: usize) -> [f64; 3] {
        let k = 3 * (f * self.labels.len() + m);
        [
            self.positions[k],
            self.positions[k + 1],
            self.positions[k + 2],
        ]
    }

    pub fn is_valid(&self, f: usize, m: usize) -> bool {
        self.valid[f * self.labels.len() + m]
    }

    /// Sets a sample and marks it valid.
    pub fn set_point(&mut self, f: usize, m: usize, p: [f64; 3]) {
        let k = f * self.labels.len() + m;
        self.positions[3 * k..3 * k + 3].copy_from_slice(&p);
        self.valid[k] = true;
    }

    /// Marks a sample as missing.
    pub fn clear_point(&mut self, f: usize, m: usize) {
        let k = f * self.labels.len() + m;
        self.positions[3 * k..3 * k + 3].fill(0.0);
        self.valid[k] = false;
    }

    /// Number of missing samples.
    pub fn n_missing(&self) -> usize {
        self.valid.iter().filter(|v| !**v).count()
    }

    /// The same take with markers in the order of `order` (column indices).
    pub fn select_markers(&self, order: &[usize]) -> Take {
        let (n, m) = (self.n_frames(), self.n_markers());
        let mut positions = Vec::with_capacity(n * order.len() * 3);
        let mut valid = Vec::with_capacity(n * order.len());
        for f in 0..n {
            for &j in order {
                let k = f * m + j;
                positions.extend_from_slice(&self.positions[3 * k..3 * k + 3]);
                valid.push(self.valid[k]);
            }
        }
        Take {
            fps: self.fps,
            labels: order.iter().map(|&j| self.labels[j].clone()).collect(),
            positions,
            valid,
            meta: self.meta.clone(),
            alignment: self.alignment.clone(),
        }
    }

    /// Frames `range` as a take of their own; the alignment is shifted to
    /// start with the range and keeps the segments inside it.
    pub fn slice_frames(&self, range: std::ops::Range<usize>) -> Take {
        let m = self.n_markers();
        let t0 = range.start as f64 / self.fps;
        let t1 = range.end as f64 / self.fps;
        let alignment = self.alignment.as_ref().and_then(|a| {
            let segs: Vec<_> = a
                .segments()
                .iter()
                .filter(|s| s.end > t0 && s.start < t1)
                .map(|s| crate::phoneme::Segment {
                    phoneme: s.phoneme,
                    start: (s.start - t0).max(0.0),
                    end: (s.end - t0).min(t1 - t0),
                })
                .filter(|s| s.end > s.start)
                .collect();
            Alignment::new(segs).ok()
        });
        Take {
            fps: self.fps,
            labels: self.labels.clone(),
            positions: self.positions[range.start * m * 3..range.end * m * 3].to_vec(),
            valid: self.valid[range.start * m..range.end * m].to_vec(),
            meta: self.meta.clone(),
            alignment,
        }
    }

    /// Applies `map` to every valid point of every frame (frame index, point).
    pub fn map_points(&mut self, mut map: impl FnMut(usize, [f64; 3]) -> [f64; 3]) {
        let m = self.labels.len();
        for (k, p) in self.positions.chunks_exact_mut(3).enumerate() {
            if self.valid[k] {
                let q = map(k / m, [p[0], p[1], p[2]]);
                p.copy_from_slice(&q);
            }
        }
    }
}
