//! Small sample takes for tests, examples and benchmarks (synthetic).
//!
//! Simpler than the virtual-actor corpus ([`crate::corpus`]) and fully
//! controllable: the `facepem-103` rest face with a rhythmic jaw rotation (about the temporomandibular axis, up to
//! `jaw_deg`), an actor-specific similarity (size, pose), smooth rigid head
//! motion carried by the head band, marker noise and short dropouts. Every
//! take it makes is marked synthetic. Deterministic for a given spec.

use crate::layout::MarkerLayout;
use crate::preprocess::Similarity;
use crate::take::{Take, TakeMeta};
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Parameters of one sample take.
#[derive(Debug, Clone)]
pub struct SampleSpec {
    pub seed: u64,
    pub seconds: f64,
    pub fps: f64,
    pub actor: String,
    /// Maps the rest face into this actor's face and pose.
    pub actor_transform: Similarity,
    /// Amplitude of the head's rotation about each axis, degrees.
    pub head_rotation_deg: f64,
    /// Amplitude of the head's translation along each axis, mm.
    pub head_translation_mm: f64,
    /// Largest jaw rotation, degrees (about 12 mm at the incisors for 8°).
    pub jaw_deg: f64,
    /// Marker noise standard deviation, mm.
    pub noise_mm: f64,
    /// Number of dropouts, each 2–12 frames of one face marker.
    pub dropouts: usize,
}

impl Default for SampleSpec {
    fn default() -> Self {
        SampleSpec {
            seed: 1,
            seconds: 3.0,
            fps: 120.0,
            actor: "sample-a".into(),
            actor_transform: Similarity::identity(),
            head_rotation_deg: 4.0,
            head_translation_mm: 6.0,
            jaw_deg: 7.0,
            noise_mm: 0.0,
            dropouts: 0,
        }
    }
}

/// A generated take and its motion before head motion, noise and dropouts.
pub struct SampleTake {
    pub take: Take,
    pub head_fixed: Take,
}

/// The jaw's hinge: a line along x, near the temporomandibular joints (mm).
const JAW_PIVOT: [f64; 3] = [0.0, 5.0, 0.0];

/// How much of the jaw rotation a marker follows, from its rest height:
/// fully below the lower lip, half at the mouth corners, none above the lips.
fn jaw_weight(rest: [f64; 3], region_is_mouth_or_cheek: bool) -> f64 {
    if !region_is_mouth_or_cheek {
        return 0.0;
    }
    ((-26.0 - rest[1]) / 10.0).clamp(0.0, 1.0)
}

/// Generates one sample take.
pub fn sample_take(spec: &SampleSpec) -> SampleTake {
    let layout = MarkerLayout::default_103();
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let n = (spec.seconds * spec.fps).round().max(1.0) as usize;
    let phases: Vec<f64> = (0..7)
        .map(|_| rng.random_range(0.0..std::f64::consts::TAU))
        .collect();
    let rest: Vec<[f64; 3]> = layout
        .markers
        .iter()
        .map(|m| m.rest.unwrap_or([0.0; 3]))
        .collect();
    let weights: Vec<f64> = layout
        .markers
        .iter()
        .zip(&rest)
        .map(|(m, r)| {
            let region = m.region.as_ref().map(|r| r.name());
            jaw_weight(
                *r,
                matches!(region, Some("mouth" | "left_cheek" | "right_cheek")),
            ) + if m.role == crate::layout::Role::Neck {
                0.3
            } else {
                0.0
            }
        })
        .collect();
    let mut head_fixed = Vec::with_capacity(n * rest.len() * 3);
    let mut raw = Vec::with_capacity(n * rest.len() * 3);
    let noise = Normal::new(0.0, spec.noise_mm.max(0.0)).expect("finite noise");
    for f in 0..n {
        let t = f as f64 / spec.fps;
        // Syllable-rate jaw cycles (about 4–5 Hz) under a slower phrase envelope.
        let open = 0.5 - 0.5 * (std::f64::consts::TAU * 4.3 * t + phases[0]).cos();
        let phrase = 0.6 + 0.4 * (std::f64::consts::TAU * 0.4 * t + phases[1]).sin();
        let jaw = spec.jaw_deg.to_radians() * open * phrase;
        let head = head_pose(spec, t, &phases[1..]);
        for (r, w) in rest.iter().zip(&weights) {
            let local = rotate_about_x(*r, JAW_PIVOT, -jaw * w.min(1.0));
            let p = spec.actor_transform.apply(local);
            head_fixed.extend(p);
            let q = head.apply(p);
            raw.extend(q.map(|c| c + noise.sample(&mut rng)));
        }
    }
    let m = rest.len();
    let mut valid = vec![true; n * m];
    let face = layout.face_markers();
    for _ in 0..spec.dropouts {
        let j = face[rng.random_range(0..face.len())];
        let len = rng.random_range(2..=12usize).min(n.saturating_sub(2));
        if n > len + 2 {
            let start = rng.random_range(1..n - len - 1);
            (start..start + len).for_each(|f| valid[f * m + j] = false);
        }
    }
    let meta = TakeMeta {
        actor: Some(spec.actor.clone()),
        synthetic: true,
        ..TakeMeta::default()
    };
    let build = |pos: Vec<f64>, valid: Vec<bool>| {
        let mut t =
            Take::new(spec.fps, layout.names(), pos, valid).expect("sample take is well-formed");
        t.meta = meta.clone();
        t
    };
    SampleTake {
        take: build(raw, valid),
        head_fixed: build(head_fixed, vec![true; n * m]),
    }
}

/// Smooth head pose at time `t`: slow sinusoids per axis, zero at t = 0 plus a phase.
fn head_pose(spec: &SampleSpec, t: f64, phases: &[f64]) -> Similarity {
    let w = |k: usize, hz: f64| (std::f64::consts::TAU * hz * t + phases[k]).sin();
    let a = spec.head_rotation_deg.to_radians();
    let rot = Rotation3::from_euler_angles(a * w(0, 0.31), a * w(1, 0.23), 0.5 * a * w(2, 0.17));
    let d = spec.head_translation_mm;
    Similarity {
        scale: 1.0,
        rotation: *rot.matrix(),
        translation: Vector3::new(d * w(3, 0.13), 0.5 * d * w(4, 0.29), d * w(5, 0.19)),
    }
}

fn rotate_about_x(p: [f64; 3], pivot: [f64; 3], angle: f64) -> [f64; 3] {
    let r: Matrix3<f64> = *Rotation3::from_axis_angle(&Vector3::x_axis(), angle).matrix();
    let v = r * (Vector3::from(p) - Vector3::from(pivot)) + Vector3::from(pivot);
    [v.x, v.y, v.z]
}
