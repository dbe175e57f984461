//! The virtual actor's face rig: articulatory parameters, action-unit
//! activations and eyelid closure to marker positions (face-local, mm).
//!
//! Per frame: rest face + marker placement error + linear fields (rounding,
//! spreading, lip tuck, action units, blink); then the jaw rotates about the
//! temporomandibular axis, each marker following by its jaw weight; then the
//! inner lips are set to the aperture (contact at 0), the outer lips following;
//! finally the actor's proportions scale the face.

use super::actor::{AUS, Actor};
use super::articulation::{APERTURE, JAW, N_PARAMS, ROUND, SPREAD, TUCK};
use super::expression::{Field, au_field, blink_field};
use crate::layout::{MarkerLayout, Region, Role};

/// The jaw hinge (a line along x near the temporomandibular joints), mm.
pub(crate) const JAW_PIVOT: [f64; 3] = [0.0, 5.0, 0.0];
/// Distance from the hinge to the lower incisors: jaw mm → radians.
pub(crate) const INCISOR_RADIUS_MM: f64 = 94.0;
/// Share of a lip closure made by the upper lip (the lower lip, on the jaw, does more).
const UPPER_LIP_SHARE: f64 = 0.35;

/// Which part of the lips a marker is on.
#[derive(Clone, Copy, PartialEq)]
enum Lip {
    UpperInner,
    LowerInner,
    UpperOuter,
    LowerOuter,
    UpperSide,
    LowerSide,
    Corner,
    Philtrum,
    /// The nose base, pulled by the upper lip.
    Subnasale,
    Ala,
}

fn lip_part(name: &str) -> Option<Lip> {
    let p = [
        ("ULIP_IN", Lip::UpperInner),
        ("LLIP_IN", Lip::LowerInner),
        ("ULIP_OUT", Lip::UpperOuter),
        ("LLIP_OUT", Lip::LowerOuter),
        ("ULIP_SIDE", Lip::UpperSide),
        ("LLIP_SIDE", Lip::LowerSide),
        ("MOUTH_CORNER", Lip::Corner),
        ("PHILTRUM", Lip::Philtrum),
        ("SUBNASALE", Lip::Subnasale),
        ("ALA", Lip::Ala),
    ];
    p.iter()
        .find(|(prefix, _)| name.starts_with(prefix))
        .map(|(_, l)| *l)
}

/// Lip rounding (x from the rest position): purse towards the midline, protrude.
fn rounding(lip: Lip, x: f64) -> [f64; 3] {
    match lip {
        Lip::UpperInner | Lip::LowerInner | Lip::UpperOuter | Lip::LowerOuter => {
            [-0.25 * x, 0.0, 4.5]
        }
        Lip::UpperSide | Lip::LowerSide => [-0.2 * x, 0.0, 3.0],
        Lip::Corner => [-0.24 * x, 0.0, 2.0],
        Lip::Philtrum => [0.0, 0.0, 1.5],
        Lip::Subnasale => [0.0, -0.3, 0.8],
        Lip::Ala => [-0.04 * x, -0.2, 0.3],
    }
}

fn spreading(lip: Lip, x: f64) -> [f64; 3] {
    match lip {
        Lip::Corner => [0.14 * x, 0.5, -1.5],
        Lip::UpperSide | Lip::LowerSide => [0.1 * x, 0.3, -0.8],
        Lip::Philtrum | Lip::Subnasale => [0.0; 3],
        Lip::Ala => [0.04 * x, 0.2, 0.0],
        _ => [0.08 * x, 0.0, -0.5],
    }
}

/// Labiodentals: the lower lip is drawn up and back to the upper teeth.
fn tucking(lip: Lip) -> [f64; 3] {
    match lip {
        Lip::LowerInner => [0.0, 1.0, -3.0],
        Lip::LowerOuter => [0.0, 0.5, -2.5],
        Lip::LowerSide => [0.0, 0.3, -1.5],
        _ => [0.0; 3],
    }
}

/// How much of the jaw rotation a marker follows.
pub(crate) fn jaw_weight(role: Role, region: Option<&Region>, rest: [f64; 3]) -> f64 {
    match (role, region.map(|r| r.name())) {
        (Role::Neck, _) => 0.3,
        (Role::Face, Some("mouth")) if rest[1] <= -30.25 => 1.0,
        (Role::Face, Some("mouth")) if rest[1] <= -29.75 => 0.5,
        (Role::Face, Some("left_cheek" | "right_cheek")) => {
            ((-10.0 - rest[1]) / 50.0).clamp(0.0, 0.75)
        }
        _ => 0.0,
    }
}

/// One frame's controls.
pub struct Controls<'a> {
    pub articulation: [f64; N_PARAMS],
    /// Activation per action unit, in the order of [`AUS`].
    pub au: &'a [f64; super::actor::N_AUS],
    pub blink: f64,
}

/// An actor's face, ready to pose.
pub struct FaceRig {
    base: Vec<[f64; 3]>,
    jaw_w: Vec<f64>,
    fields: [Field; 3],
    au_fields: Vec<Field>,
    blink: Field,
    /// Inner and outer lip markers per column: (upper in, lower in, upper out, lower out).
    columns: Vec<[usize; 4]>,
    roles: Vec<Role>,
    /// Markers that follow the upper lip's closing motion, with their share.
    upper_followers: Vec<(usize, f64)>,
    /// Side markers of the upper and lower lip, which follow half the closing.
    sides: [Vec<usize>; 2],
    /// (upper, lower) eyelid markers of each eye.
    lids: Vec<(usize, usize)>,
}

impl FaceRig {
    pub fn new(layout: &MarkerLayout, actor: &Actor) -> FaceRig {
        Self::with_placement(layout, &actor.placement)
    }

    /// The rig of the layout's nominal face: every marker where it should be.
    pub fn nominal(layout: &MarkerLayout) -> FaceRig {
        Self::with_placement(layout, &vec![[0.0; 3]; layout.len()])
    }

    fn with_placement(layout: &MarkerLayout, placement: &[[f64; 3]]) -> FaceRig {
        let rest: Vec<[f64; 3]> = layout
            .markers
            .iter()
            .map(|m| m.rest.expect("rest positions"))
            .collect();
        let base = rest
            .iter()
            .zip(placement)
            .map(|(r, d)| [r[0] + d[0], r[1] + d[1], r[2] + d[2]])
            .collect();
        let parts: Vec<Option<Lip>> = layout.markers.iter().map(|m| lip_part(&m.name)).collect();
        let field = |f: &dyn Fn(Lip, f64) -> [f64; 3]| -> Field {
            parts
                .iter()
                .zip(&rest)
                .map(|(p, r)| p.map_or([0.0; 3], |l| f(l, r[0])))
                .collect()
        };
        let fields = [
            field(&rounding),
            field(&spreading),
            field(&|l, _| tucking(l)),
        ];
        let col = |k: usize| {
            ["ULIP_IN", "LLIP_IN", "ULIP_OUT", "LLIP_OUT"]
                .map(|p| layout.index_of(&format!("{p}{k}")).expect("lip marker"))
        };
        FaceRig {
            base,
            jaw_w: layout
                .markers
                .iter()
                .zip(&rest)
                .map(|(m, r)| jaw_weight(m.role, m.region.as_ref(), *r))
                .collect(),
            fields,
            au_fields: AUS.iter().map(|&au| au_field(layout, au)).collect(),
            blink: blink_field(layout),
            columns: (1..=3).map(col).collect(),
            roles: layout.markers.iter().map(|m| m.role).collect(),
            upper_followers: [
                ("PHILTRUM", 0.4),
                ("SUBNASALE", 0.15),
                ("ALA_L", 0.08),
                ("ALA_R", 0.08),
            ]
            .iter()
            .filter_map(|(n, w)| layout.index_of(n).map(|i| (i, *w)))
            .collect(),
            sides: ["ULIP_SIDE", "LLIP_SIDE"].map(|p| {
                ["_L", "_R"]
                    .iter()
                    .filter_map(|s| layout.index_of(&format!("{p}{s}")))
                    .collect()
            }),
            lids: ["_L", "_R"]
                .iter()
                .filter_map(|s| {
                    Some((
                        layout.index_of(&format!("LID_UP{s}"))?,
                        layout.index_of(&format!("LID_LO{s}"))?,
                    ))
                })
                .collect(),
        }
    }

    /// Marker positions for one frame, face-local, before the actor's proportions.
    pub fn pose(&self, c: &Controls, out: &mut Vec<[f64; 3]>) {
        out.clear();
        out.extend_from_slice(&self.base);
        let a = &c.articulation;
        let weights = [
            (a[ROUND], &self.fields[0]),
            (a[SPREAD], &self.fields[1]),
            (a[TUCK], &self.fields[2]),
            (c.blink, &self.blink),
        ];
        for (w, f) in weights
            .into_iter()
            .chain(c.au.iter().copied().zip(&self.au_fields))
        {
            if w != 0.0 {
                for (p, d) in out.iter_mut().zip(f) {
                    (0..3).for_each(|k| p[k] += w * d[k]);
                }
            }
        }
        // Lids meet in a blink but never cross, whatever AU6/AU7 do to the lower lid.
        for &(up, lo) in &self.lids {
            out[up][1] = out[up][1].max(out[lo][1] + 0.5);
        }
        let theta = (a[JAW] / INCISOR_RADIUS_MM).max(0.0);
        for (p, &w) in out.iter_mut().zip(&self.jaw_w) {
            if w > 0.0 {
                *p = rotate_about_x(*p, JAW_PIVOT, w * theta);
            }
        }
        self.set_aperture(out, a[APERTURE].max(0.0));
    }

    /// Moves each inner-lip pair along its gap until the gap is `aperture` mm.
    fn set_aperture(&self, p: &mut [[f64; 3]], aperture: f64) {
        let (mut upper, mut lower) = ([0.0; 3], [0.0; 3]);
        for &[ui, li, uo, lo] in &self.columns {
            let g: [f64; 3] = [0, 1, 2].map(|k| p[ui][k] - p[li][k]);
            let len = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            if len < 1e-9 {
                continue;
            }
            let close = 1.0 - aperture / len;
            for k in 0..3 {
                let du = -UPPER_LIP_SHARE * close * g[k];
                let dl = (1.0 - UPPER_LIP_SHARE) * close * g[k];
                p[ui][k] += du;
                p[uo][k] += 0.6 * du;
                upper[k] += du / self.columns.len() as f64;
                lower[k] += dl / self.columns.len() as f64;
                p[li][k] += dl;
                p[lo][k] += 0.6 * dl;
            }
        }
        for &(i, w) in &self.upper_followers {
            (0..3).for_each(|k| p[i][k] += w * upper[k]);
        }
        for (side, d) in self.sides.iter().zip([upper, lower]) {
            for &i in side {
                (0..3).for_each(|k| p[i][k] += 0.5 * d[k]);
            }
        }
    }

    pub fn role(&self, m: usize) -> Role {
        self.roles[m]
    }
}

/// Opening rotation about the jaw hinge: the chin goes down and back.
pub(crate) fn rotate_about_x(p: [f64; 3], pivot: [f64; 3], angle: f64) -> [f64; 3] {
    let (s, c) = angle.sin_cos();
    let (y, z) = (p[1] - pivot[1], p[2] - pivot[2]);
    [p[0], pivot[1] + y * c - z * s, pivot[2] + y * s + z * c]
}
