//! The time warp of a copy: matching phonemes of the two takes' alignments
//! (a minimum-edit alignment of the phoneme sequences) pin their start and
//! end times to each other; time between pins is stretched linearly. Without
//! both alignments, the other take is stretched uniformly.

use crate::phoneme::Alignment;

/// Pins `(t, t')` from the take's time to the other's, increasing in both.
pub fn pins(
    this: Option<&Alignment>,
    other: Option<&Alignment>,
    dur: f64,
    dur_other: f64,
) -> Vec<(f64, f64)> {
    let mut pins = vec![(0.0, 0.0)];
    if let (Some(a), Some(b)) = (this, other) {
        for (i, j) in matched(a, b) {
            let (s, t) = (a.segments()[i], b.segments()[j]);
            pins.push((s.start, t.start));
            pins.push((s.end, t.end));
        }
    }
    pins.push((dur, dur_other));
    // Keep the pins strictly increasing in both times.
    let mut kept: Vec<(f64, f64)> = Vec::with_capacity(pins.len());
    for p in pins {
        match kept.last() {
            Some(&(t, u)) if p.0 <= t || p.1 <= u => {}
            _ => kept.push(p),
        }
    }
    kept
}

/// The other take's time at `t` through the pins (held beyond the last).
pub fn warp(pins: &[(f64, f64)], t: f64) -> f64 {
    let i = pins.partition_point(|p| p.0 <= t);
    match (i.checked_sub(1).map(|k| pins[k]), pins.get(i)) {
        (Some((t0, u0)), Some(&(t1, u1))) => u0 + (t - t0) * (u1 - u0) / (t1 - t0),
        (Some((_, u)), None) => u,
        (None, _) => pins.first().map_or(0.0, |p| p.1),
    }
}

/// Index pairs of equal phonemes on a minimum-edit path between the sequences.
fn matched(a: &Alignment, b: &Alignment) -> Vec<(usize, usize)> {
    let (x, y) = (a.segments(), b.segments());
    let (n, m) = (x.len(), y.len());
    // cost[i][j]: edits to turn x[i..] into y[j..].
    let mut cost = vec![vec![0usize; m + 1]; n + 1];
    for i in (0..=n).rev() {
        for j in (0..=m).rev() {
            cost[i][j] = if i == n {
                m - j
            } else if j == m {
                n - i
            } else {
                let sub = cost[i + 1][j + 1] + usize::from(x[i].phoneme != y[j].phoneme);
                sub.min(cost[i + 1][j] + 1).min(cost[i][j + 1] + 1)
            };
        }
    }
    let (mut i, mut j, mut out) = (0, 0, vec![]);
    while i < n && j < m {
        let same = x[i].phoneme == y[j].phoneme;
        if cost[i][j] == cost[i + 1][j + 1] + usize::from(!same) {
            if same {
                out.push((i, j));
            }
            (i, j) = (i + 1, j + 1);
        } else if cost[i][j] == cost[i + 1][j] + 1 {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::phoneme::Phoneme;
    use crate::phoneme::Segment;

    fn al(spec: &[(&str, f64, f64)]) -> Alignment {
        Alignment::new(
            spec.iter()
                .map(|&(p, start, end)| Segment {
                    phoneme: Phoneme::parse(p).unwrap(),
                    start,
                    end,
                })
                .collect(),
        )
        .unwrap()
    }

    #[test]
    fn matching_phonemes_pin_their_times() {
        let a = al(&[("m", 0.0, 0.2), ("aa", 0.2, 0.5), ("p", 0.5, 0.6)]);
        let b = al(&[
            ("m", 0.0, 0.1),
            ("iy", 0.1, 0.2),
            ("aa", 0.2, 0.8),
            ("p", 0.8, 1.0),
        ]);
        let p = pins(Some(&a), Some(&b), 0.6, 1.0);
        assert_eq!(p, vec![(0.0, 0.0), (0.2, 0.1), (0.5, 0.8), (0.6, 1.0)]);
        // Half way through "aa" in one is half way through it in the other
        // (which starts at 0.1 there: "iy" is skipped).
        assert!((warp(&p, 0.35) - 0.45).abs() < 1e-12);
        assert!((warp(&p, 0.55) - 0.9).abs() < 1e-12);
        assert_eq!(warp(&p, 0.7), 1.0);
    }

    #[test]
    fn without_alignments_time_is_stretched_uniformly() {
        let p = pins(None, None, 2.0, 3.0);
        assert_eq!(p, vec![(0.0, 0.0), (2.0, 3.0)]);
        assert!((warp(&p, 0.5) - 0.75).abs() < 1e-12);
    }
}
