//! The one-way analysis of variance of Fig. 11: do viewers' scores differ
//! between the conditions of a comparison (Eq. 7 against Eq. 8, plain against
//! cued editing)? `F = (SS_between / (k − 1)) / (SS_within / (N − k))`, its
//! p-value the upper tail of the F distribution with `(k − 1, N − k)`
//! degrees of freedom (statrs), and the effect size
//! `η² = SS_between / SS_total`.
//!
//! ```
//! use facepem::study::anova::one_way;
//! let a = one_way(&[&[6.0, 8.0, 4.0, 5.0, 3.0, 4.0], &[8.0, 12.0, 9.0, 11.0, 6.0, 8.0]]).unwrap();
//! assert_eq!(a.df, [1, 10]);
//! assert!((a.f - 12.0).abs() < 1e-12); // SS between 48 on 1, within 40 on 10
//! assert!((a.p - 0.006_080_848).abs() < 1e-9);
//! ```

use crate::error::{Error, Result};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, FisherSnedecor};

/// The result of a one-way ANOVA.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Anova {
    /// Each group's mean, in the order given.
    pub means: Vec<f64>,
    pub f: f64,
    /// Degrees of freedom: between groups (k − 1), within (N − k).
    pub df: [usize; 2],
    pub p: f64,
    /// Share of the total variance between groups.
    pub eta2: f64,
}

/// One-way ANOVA of `groups` (at least two, each with a value, more values
/// than groups, and some variance).
pub fn one_way(groups: &[&[f64]]) -> Result<Anova> {
    let k = groups.len();
    let n: usize = groups.iter().map(|g| g.len()).sum();
    if k < 2 || groups.iter().any(|g| g.is_empty()) || n <= k {
        return Err(Error::invalid(format!(
            "an ANOVA needs two or more groups with a value each and more values than groups ({k} groups, {n} values)"
        )));
    }
    if groups.iter().flat_map(|g| g.iter()).any(|x| !x.is_finite()) {
        return Err(Error::invalid(
            "an ANOVA of a value that is not a finite number",
        ));
    }
    let means: Vec<f64> = groups
        .iter()
        .map(|g| g.iter().sum::<f64>() / g.len() as f64)
        .collect();
    let grand = groups.iter().flat_map(|g| g.iter()).sum::<f64>() / n as f64;
    let between: f64 = groups
        .iter()
        .zip(&means)
        .map(|(g, m)| g.len() as f64 * (m - grand).powi(2))
        .sum();
    let within: f64 = groups
        .iter()
        .zip(&means)
        .map(|(g, m)| g.iter().map(|x| (x - m).powi(2)).sum::<f64>())
        .sum();
    let df = [k - 1, n - k];
    if within + between <= 0.0 {
        return Err(Error::invalid("an ANOVA of values that are all equal"));
    }
    let f = (between / df[0] as f64) / (within / df[1] as f64);
    let p = if within == 0.0 {
        0.0
    } else {
        FisherSnedecor::new(df[0] as f64, df[1] as f64)
            .map_err(|e| Error::Internal(format!("the F distribution: {e}")))?
            .sf(f)
    };
    Ok(Anova {
        means,
        f,
        df,
        p,
        eta2: between / (between + within),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hand_computed_example() {
        // Group means 2 and 5, grand mean 3.5; SS_between = 3·1.5²·2 = 13.5,
        // SS_within = 2 + 2 = 4; F = 13.5 / (4 / 4) = 13.5.
        let a = one_way(&[&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]]).unwrap();
        assert_eq!(a.means, [2.0, 5.0]);
        assert_eq!(a.df, [1, 4]);
        assert!((a.f - 13.5).abs() < 1e-12);
        assert!((a.eta2 - 13.5 / 17.5).abs() < 1e-12);
        // F(1, 4) = 13.5 is t(4)² with t = 3.674: two-sided p = 0.02131.
        assert!((a.p - 0.021_311_641_128_756_713).abs() < 1e-12, "{}", a.p);
    }

    #[test]
    fn degenerate_groups_are_refused_and_no_spread_within_is_p_zero() {
        assert!(one_way(&[&[1.0, 2.0]]).is_err());
        assert!(one_way(&[&[1.0], &[]]).is_err());
        assert!(
            one_way(&[&[1.0], &[2.0]]).is_err(),
            "no degree of freedom within"
        );
        assert!(one_way(&[&[3.0, 3.0], &[3.0, 3.0]]).is_err());
        assert!(one_way(&[&[1.0, f64::NAN], &[3.0, 3.0]]).is_err());
        let a = one_way(&[&[1.0, 1.0], &[3.0, 3.0]]).unwrap();
        assert_eq!((a.f, a.p, a.eta2), (f64::INFINITY, 0.0, 1.0));
    }
}
