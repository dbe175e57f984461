//! Region PCA and LDS (Section 4.2) against known answers.

use facepem::layout::Region;
use facepem::lds::Lds;
use facepem::regions::RegionPca;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A stable 3-dimensional order-2 system with a constant term.
fn known_lds() -> Lds {
    Lds {
        order: 2,
        dim: 3,
        step: 1,
        a: vec![
            vec![1.2, 0.1, 0.0, -0.05, 1.1, 0.05, 0.0, 0.1, 0.9],
            vec![-0.4, 0.0, 0.02, 0.0, -0.3, 0.0, 0.05, -0.05, -0.1],
        ],
        b: vec![0.5, -0.2, 0.1],
        noise: vec![0.04, 0.01, 0.0, 0.01, 0.09, 0.0, 0.0, 0.0, 0.01],
        samples: 0,
    }
}

/// Noise from N(0, Σ) of `known_lds` (Cholesky factor written out).
fn noise(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = Normal::new(0.0, 1.0).unwrap();
    let l = [
        [0.2, 0.0, 0.0],
        [0.05, (0.09f64 - 0.0025).sqrt(), 0.0],
        [0.0, 0.0, 0.1],
    ];
    (0..n)
        .flat_map(|_| {
            let z: [f64; 3] = [g.sample(&mut rng), g.sample(&mut rng), g.sample(&mut rng)];
            [0, 1, 2].map(|r| (0..3).map(|c| l[r][c] * z[c]).sum::<f64>())
        })
        .collect()
}

#[test]
fn an_lds_simulated_with_known_a1_a2_is_recovered() {
    let truth = known_lds();
    let seq = truth.simulate(&noise(40_000, 1), 40_000);
    let fit = Lds::fit(&[&seq], 3, 2, 1).unwrap();
    for i in 0..2 {
        for k in 0..9 {
            assert!(
                (fit.a[i][k] - truth.a[i][k]).abs() < 0.02,
                "A{} [{k}]: {} vs {}",
                i + 1,
                fit.a[i][k],
                truth.a[i][k]
            );
        }
    }
    for k in 0..3 {
        assert!(
            (fit.b[k] - truth.b[k]).abs() < 0.05,
            "b[{k}]: {} vs {}",
            fit.b[k],
            truth.b[k]
        );
    }
    for k in 0..9 {
        assert!(
            (fit.noise[k] - truth.noise[k]).abs() < 0.004,
            "Σ[{k}]: {} vs {}",
            fit.noise[k],
            truth.noise[k]
        );
    }
}

#[test]
fn closeness_prefers_the_system_that_made_the_motion() {
    let truth = known_lds();
    let mut other = known_lds();
    other.a[0] = vec![0.6, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.7];
    other.a[1] = vec![0.0; 9];
    let seq = truth.simulate(&noise(2000, 2), 2000);
    let (own, foreign) = (
        truth.mean_log_likelihood(&seq).unwrap(),
        other.mean_log_likelihood(&seq).unwrap(),
    );
    assert!(
        own > foreign,
        "log-likelihood own {own} vs foreign {foreign}"
    );
    assert!(
        truth.mean_squared_residual(&seq).unwrap() < other.mean_squared_residual(&seq).unwrap()
    );
    // Per-step means stay finite however short or long the motion.
    for n in [3, 12, 7200] {
        let s = truth.simulate(&noise(n, 3), n);
        assert!(
            truth.mean_log_likelihood(&s).unwrap().is_finite(),
            "{n} frames"
        );
    }
    assert!(
        truth.mean_log_likelihood(&seq[..6]).is_none(),
        "two frames are shorter than the order"
    );
}

#[test]
fn a_decimated_lds_fits_and_scores() {
    let truth = known_lds();
    let seq = truth.simulate(&noise(8000, 4), 8000);
    let fit = Lds::fit(&[&seq], 3, 2, 4).unwrap();
    assert_eq!(fit.step, 4);
    assert!(fit.mean_log_likelihood(&seq).unwrap().is_finite());
    assert!(
        fit.samples > 7000,
        "all four phases of the decimation are used: {}",
        fit.samples
    );
}

#[test]
fn region_pca_finds_the_true_dimension_and_reconstructs() {
    // Four markers driven by two latent signals, plus a little noise.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let g = Normal::new(0.0, 0.01).unwrap();
    let dirs = [
        [1.0, 0.5, 0.0, -0.3, 0.2, 0.1, 0.0, 1.0, 0.4, 0.2, -0.1, 0.3],
        [0.0, 0.3, 1.0, 0.2, -0.5, 0.0, 0.6, 0.0, -0.2, 1.0, 0.1, 0.0],
    ];
    let frames: Vec<Vec<f64>> = (0..2000)
        .map(|t| {
            let (u, v) = (
                (t as f64 * 0.05).sin() * 3.0,
                (t as f64 * 0.031).cos() * 2.0,
            );
            (0..12)
                .map(|k| 10.0 + u * dirs[0][k] + v * dirs[1][k] + g.sample(&mut rng))
                .collect()
        })
        .collect();
    let pca = RegionPca::fit(
        Region::eye(),
        vec![0, 1, 2, 3],
        frames.iter().map(|f| f.as_slice()),
        0.95,
    )
    .unwrap();
    assert_eq!(pca.dims(), 2, "variances {:?}", pca.variances);
    assert!(pca.retained() > 0.95);
    let mut c = vec![0.0; 2];
    pca.project_into(&frames[77], &mut c);
    let back = pca.reconstruct(&c);
    let err = back
        .iter()
        .zip(&frames[77])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 0.05, "reconstruction error {err}");
}

mod oracles;
mod regression;
