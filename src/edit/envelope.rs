//! How much of an edit each frame receives: eased frame ranges and key-frame
//! falloff (raised-cosine ramps, so that an edit starts and stops smoothly).

use std::f64::consts::PI;
use std::ops::Range;

/// 0 below 0, 1 above 1, a raised cosine between.
pub fn ramp(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        0.5 - 0.5 * (PI * x).cos()
    }
}

/// 1 inside `range`, 0 outside, easing over `ease` frames at each end that
/// lies inside the take of `n` frames (a take's own ends join nothing).
pub fn range_weights(n: usize, range: &Range<usize>, ease: f64) -> Vec<f64> {
    (0..n)
        .map(|f| {
            if !range.contains(&f) {
                return 0.0;
            }
            let fade = |inside: f64, at_edge: bool| {
                if at_edge || ease <= 0.0 {
                    1.0
                } else {
                    ramp(inside / ease)
                }
            };
            fade((f - range.start) as f64 + 0.5, range.start == 0)
                * fade((range.end - f) as f64 - 0.5, range.end == n)
        })
        .collect()
}

/// 1 at `key`, falling to 0 at `falloff` frames either side.
pub fn falloff_weight(f: usize, key: usize, falloff: f64) -> f64 {
    let d = f.abs_diff(key) as f64;
    if falloff <= 0.0 {
        (d == 0.0) as u8 as f64
    } else {
        ramp(1.0 - d / falloff)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_is_a_raised_cosine() {
        assert_eq!(ramp(-0.1), 0.0);
        assert_eq!(ramp(1.2), 1.0);
        assert!((ramp(0.5) - 0.5).abs() < 1e-12);
        assert!((ramp(0.25) - (0.5 - 0.5 * (PI / 4.0).cos())).abs() < 1e-12);
    }

    #[test]
    fn ranges_ease_only_inside_the_take() {
        let w = range_weights(100, &(0..40), 10.0);
        assert_eq!(w[0], 1.0, "the take's first frame is not eased");
        assert_eq!(w[29], 1.0);
        assert!(w[35] > 0.0 && w[35] < 1.0 && w[39] < w[35]);
        assert_eq!(w[40], 0.0);
        let w = range_weights(100, &(50..100), 10.0);
        assert!(w[50] < 0.02 && w[49] == 0.0);
        assert!((w[55] - ramp(0.55)).abs() < 1e-12);
        assert_eq!(w[99], 1.0);
        assert_eq!(
            range_weights(10, &(2..5), 0.0),
            [0., 0., 1., 1., 1., 0., 0., 0., 0., 0.]
        );
    }

    #[test]
    fn falloff_is_half_at_half_its_width() {
        assert_eq!(falloff_weight(100, 100, 24.0), 1.0);
        assert!((falloff_weight(112, 100, 24.0) - 0.5).abs() < 1e-12);
        assert!((falloff_weight(88, 100, 24.0) - 0.5).abs() < 1e-12);
        assert_eq!(falloff_weight(124, 100, 24.0), 0.0);
        assert_eq!(falloff_weight(101, 100, 0.0), 0.0);
        assert_eq!(falloff_weight(100, 100, 0.0), 1.0);
    }
}
