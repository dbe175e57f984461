//! Gap filling: short marker dropouts are bridged by cubic Hermite
//! interpolation; gaps longer than the limit are refused (or, when the user
//! allows it, left as gaps). Nothing is filled silently: every gap is reported.

use crate::error::{Error, Result};
use crate::take::Take;
use serde::Serialize;

/// How gaps are treated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GapPolicy {
    /// Longest gap filled, seconds.
    pub max_gap_s: f64,
    /// Leave longer gaps as gaps instead of failing.
    pub allow_long: bool,
}

impl Default for GapPolicy {
    fn default() -> Self {
        GapPolicy {
            max_gap_s: 0.25,
            allow_long: false,
        }
    }
}

/// How a gap was handled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GapFill {
    /// Interior gap, cubic Hermite between the samples either side.
    Cubic,
    /// Gap at the start or end of the take, held at the nearest sample.
    Held,
    /// Longer than the limit and allowed: still missing.
    Left,
}

/// One gap of one marker, frames `start..end` (0-based, end exclusive).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gap {
    pub marker: String,
    pub start: usize,
    pub end: usize,
    pub fill: GapFill,
}

/// Fills the gaps of every marker according to `policy`.
pub fn fill_gaps(take: &mut Take, policy: &GapPolicy, source: &str) -> Result<Vec<Gap>> {
    // The epsilon keeps 0.29 s × 100 fps at 29 frames despite rounding.
    let max_frames = (policy.max_gap_s * take.fps() + 1e-9).floor() as usize;
    let mut gaps = Vec::new();
    for j in 0..take.n_markers() {
        for (start, end) in runs_missing(take, j) {
            let fill = classify(take, j, start, end, max_frames, policy, source)?;
            match fill {
                GapFill::Cubic => fill_cubic(take, j, start, end),
                GapFill::Held => fill_held(take, j, start, end),
                GapFill::Left => {}
            }
            gaps.push(Gap {
                marker: take.labels()[j].clone(),
                start,
                end,
                fill,
            });
        }
    }
    Ok(gaps)
}

/// The runs `start..end` of frames where marker `j` is missing.
pub(crate) fn runs_missing(take: &Take, j: usize) -> Vec<(usize, usize)> {
    let n = take.n_frames();
    let mut runs = Vec::new();
    let mut f = 0;
    while f < n {
        if take.is_valid(f, j) {
            f += 1;
            continue;
        }
        let start = f;
        while f < n && !take.is_valid(f, j) {
            f += 1;
        }
        runs.push((start, f));
    }
    runs
}

fn classify(
    take: &Take,
    j: usize,
    start: usize,
    end: usize,
    max: usize,
    policy: &GapPolicy,
    source: &str,
) -> Result<GapFill> {
    let n = take.n_frames();
    let len = end - start;
    let edge = start == 0 || end == n;
    if len <= max && !(start == 0 && end == n) {
        return Ok(if edge { GapFill::Held } else { GapFill::Cubic });
    }
    if policy.allow_long {
        return Ok(GapFill::Left);
    }
    let what = if len == n {
        "has no valid sample at all".to_string()
    } else {
        format!(
            "is missing in frames {}–{} ({:.3} s)",
            start + 1,
            end,
            len as f64 / take.fps()
        )
    };
    Err(Error::invalid(format!(
        "{source}: marker '{}' {what}, longer than the {} s gap limit (raise `gaps.max_gap_s` or set `gaps.allow_long` to keep it as a gap)",
        take.labels()[j],
        policy.max_gap_s
    )))
}

fn fill_held(take: &mut Take, j: usize, start: usize, end: usize) {
    let src = if start == 0 { end } else { start - 1 };
    let p = take.point(src, j);
    (start..end).for_each(|f| take.set_point(f, j, p));
}

/// Cubic Hermite from frame `start-1` to `end`, tangents from the next samples out.
fn fill_cubic(take: &mut Take, j: usize, start: usize, end: usize) {
    let (a, b) = (start - 1, end);
    let (pa, pb) = (take.point(a, j), take.point(b, j));
    let span = (b - a) as f64;
    let secant = [0, 1, 2].map(|k| (pb[k] - pa[k]) / span);
    let slope = |f0: usize, f1: usize| -> [f64; 3] {
        let (p0, p1) = (take.point(f0, j), take.point(f1, j));
        [0, 1, 2].map(|k| p1[k] - p0[k])
    };
    let ta = if a >= 1 && take.is_valid(a - 1, j) {
        slope(a - 1, a)
    } else {
        secant
    };
    let tb = if b + 1 < take.n_frames() && take.is_valid(b + 1, j) {
        slope(b, b + 1)
    } else {
        secant
    };
    for f in start..end {
        let u = (f - a) as f64 / span;
        let (u2, u3) = (u * u, u * u * u);
        let (h00, h10, h01, h11) = (
            2.0 * u3 - 3.0 * u2 + 1.0,
            u3 - 2.0 * u2 + u,
            -2.0 * u3 + 3.0 * u2,
            u3 - u2,
        );
        let p =
            [0, 1, 2].map(|k| h00 * pa[k] + h10 * span * ta[k] + h01 * pb[k] + h11 * span * tb[k]);
        take.set_point(f, j, p);
    }
}
