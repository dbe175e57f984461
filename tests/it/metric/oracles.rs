//! Region PCA (Section 4.2.2) and the LDS of Eqs. 2–4 against independent
//! computations: an SVD of the centred frames, least squares solved by SVD,
//! and the Gaussian log-likelihood written out with an explicit inverse.

use facepem::layout::Region;
use facepem::lds::Lds;
use facepem::regions::{RegionPca, project_all};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Frames of a 5-marker layout (15 values each): three latent signals of
/// different strength plus noise, so the region's spectrum has a clear head
/// and a noise floor.
fn layout_frames(n: usize, seed: u64) -> Vec<Vec<f64>> {
    noisy_layout_frames(n, seed, 0.3)
}

fn noisy_layout_frames(n: usize, seed: u64, noise: f64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = Normal::new(0.0, 1.0).unwrap();
    let dirs: Vec<Vec<f64>> = (0..3)
        .map(|_| (0..15).map(|_| g.sample(&mut rng)).collect())
        .collect();
    (0..n)
        .map(|t| {
            let t = t as f64;
            let u = [
                4.0 * (0.05 * t).sin(),
                2.0 * (0.031 * t + 1.0).cos(),
                1.0 * (0.013 * t).sin(),
            ];
            (0..15)
                .map(|k| {
                    20.0 + k as f64
                        + (0..3).map(|i| u[i] * dirs[i][k]).sum::<f64>()
                        + noise * g.sample(&mut rng)
                })
                .collect()
        })
        .collect()
}

fn gather(frame: &[f64], markers: &[usize]) -> Vec<f64> {
    markers
        .iter()
        .flat_map(|&j| frame[3 * j..3 * j + 3].iter().copied())
        .collect()
}

/// The region's mean and the covariance eigen-pairs (largest first) from an
/// SVD of the centred data: λ = σ² / (n − 1).
fn svd_pca(frames: &[Vec<f64>], markers: &[usize]) -> (Vec<f64>, Vec<f64>, Vec<Vec<f64>>) {
    let rows: Vec<Vec<f64>> = frames.iter().map(|f| gather(f, markers)).collect();
    let (n, d) = (rows.len(), rows[0].len());
    let mean: Vec<f64> = (0..d)
        .map(|k| rows.iter().map(|r| r[k]).sum::<f64>() / n as f64)
        .collect();
    let x = DMatrix::from_fn(n, d, |i, k| rows[i][k] - mean[k]);
    let svd = x.svd(false, true);
    let v_t = svd.v_t.unwrap();
    let mut pairs: Vec<(f64, Vec<f64>)> = (0..d)
        .map(|i| {
            (
                svd.singular_values[i].powi(2) / (n - 1) as f64,
                v_t.row(i).iter().copied().collect(),
            )
        })
        .collect();
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (vals, vecs) = pairs.into_iter().unzip();
    (mean, vals, vecs)
}

/// The fewest leading values whose share of `total` exceeds `threshold`.
fn fewest_exceeding(vals: &[f64], total: f64, threshold: f64) -> usize {
    let mut acc = 0.0;
    for (k, v) in vals.iter().enumerate() {
        if acc / total > threshold {
            return k;
        }
        acc += v;
    }
    vals.len()
}

#[test]
fn region_pca_matches_an_svd_of_the_centred_frames() {
    let frames = layout_frames(400, 11);
    // Markers out of order and not contiguous: the PCA reads them by index.
    let markers = vec![3, 0, 2];
    let (mean, vals, vecs) = svd_pca(&frames, &markers);
    let total: f64 = vals.iter().sum();
    for threshold in [0.5, 0.8, 0.95, 0.99] {
        let pca = RegionPca::fit(
            Region::mouth(),
            markers.clone(),
            frames.iter().map(|f| f.as_slice()),
            threshold,
        )
        .unwrap();
        let k = fewest_exceeding(&vals, total, threshold);
        assert_eq!(pca.dims(), k, "threshold {threshold}: spectrum {vals:?}");
        assert_eq!(pca.markers, markers);
        for (a, b) in pca.mean.iter().zip(&mean) {
            assert!((a - b).abs() < 1e-9, "mean {a} vs {b}");
        }
        assert!(
            (pca.total_variance - total).abs() < 1e-9 * total,
            "total variance {} vs {total}",
            pca.total_variance
        );
        for j in 0..k {
            assert!(
                (pca.variances[j] - vals[j]).abs() < 1e-9 * total,
                "λ{j}: {} vs {}",
                pca.variances[j],
                vals[j]
            );
            let dot: f64 = pca.components[j]
                .iter()
                .zip(&vecs[j])
                .map(|(a, b)| a * b)
                .sum();
            assert!(
                (dot.abs() - 1.0).abs() < 1e-9,
                "direction {j}: |cos| {}",
                dot.abs()
            );
        }
        let retained = vals[..k].iter().sum::<f64>() / total;
        assert!((pca.retained() - retained).abs() < 1e-12);
    }
}

#[test]
fn the_noise_floor_fit_counts_only_variance_above_the_median_eigenvalue() {
    // Noise strong enough that 95% of the raw variance takes noise directions.
    let frames = noisy_layout_frames(400, 12, 1.5);
    let markers = vec![1, 4, 2];
    let (_, vals, _) = svd_pca(&frames, &markers);
    let total: f64 = vals.iter().sum();
    let floor = vals[vals.len() / 2];
    let above: Vec<f64> = vals.iter().map(|v| (v - floor).max(0.0)).collect();
    let signal: f64 = above.iter().sum();
    let mut differs = false;
    for threshold in [0.5, 0.8, 0.95, 0.99] {
        let pca = RegionPca::fit_above_noise(
            Region::mouth(),
            markers.clone(),
            frames.iter().map(|f| f.as_slice()),
            threshold,
        )
        .unwrap();
        let k = fewest_exceeding(&above, signal, threshold);
        assert_eq!(
            pca.dims(),
            k,
            "threshold {threshold}: above the floor {above:?}"
        );
        differs |= k != fewest_exceeding(&vals, total, threshold);
        // Variances and the total stay the raw ones.
        assert!((pca.total_variance - total).abs() < 1e-9 * total);
        assert_eq!(pca.variances.len(), k);
        for (got, want) in pca.variances.iter().zip(&vals) {
            assert!((got - want).abs() < 1e-9 * total);
        }
    }
    assert!(
        differs,
        "the data must make the two rules disagree somewhere"
    );
}

/// `n`-frame columns of a Hadamard matrix (±1, orthogonal, zero mean), as one
/// marker's x, y and z scaled by `scale`: a covariance known exactly.
fn hadamard_marker(scale: [f64; 3]) -> Vec<Vec<f64>> {
    let h = [
        [1.0, 1.0, 1.0, 1.0],
        [1.0, -1.0, 1.0, -1.0],
        [1.0, 1.0, -1.0, -1.0],
        [1.0, -1.0, -1.0, 1.0],
    ];
    (0..4)
        .map(|t| (0..3).map(|a| scale[a] * h[t][a + 1]).collect())
        .collect()
}

#[test]
fn a_share_equal_to_the_threshold_does_not_exceed_it() {
    // Two equal variances and a still axis: one component holds exactly half.
    let frames = hadamard_marker([3.0, 3.0, 0.0]);
    let fit = |t: f64| {
        RegionPca::fit(
            Region::eye(),
            vec![0],
            frames.iter().map(|f| f.as_slice()),
            t,
        )
        .unwrap()
        .dims()
    };
    assert_eq!(fit(0.5), 2, "half is not more than half");
    assert_eq!(fit(0.49), 1);
    // Every direction alike: nothing is above the floor, so the plain share rules.
    let flat = hadamard_marker([2.0, 2.0, 2.0]);
    let pca = RegionPca::fit_above_noise(
        Region::eye(),
        vec![0],
        flat.iter().map(|f| f.as_slice()),
        0.5,
    )
    .unwrap();
    assert_eq!(pca.dims(), 2, "variances {:?}", pca.variances);
    assert!((pca.total_variance - 3.0 * 16.0 / 3.0).abs() < 1e-12);
}

#[test]
fn a_region_without_markers_frames_or_motion_is_refused() {
    let frames = layout_frames(10, 13);
    let fit = |markers: Vec<usize>, n: usize| {
        RegionPca::fit(
            Region::nose(),
            markers,
            frames[..n].iter().map(|f| f.as_slice()),
            0.95,
        )
    };
    assert!(fit(vec![], 10).is_err(), "no markers");
    assert!(fit(vec![0, 1], 1).is_err(), "one frame");
    assert!(fit(vec![0, 1], 2).is_ok(), "two frames are enough");
    let still = vec![vec![1.0; 15]; 10];
    assert!(
        RegionPca::fit(
            Region::nose(),
            vec![0],
            still.iter().map(|f| f.as_slice()),
            0.95
        )
        .is_err(),
        "markers that do not move"
    );
}

#[test]
fn lrc_projection_and_reconstruction_invert_each_other() {
    let frames = layout_frames(300, 14);
    let fit = |markers: Vec<usize>, t: f64| {
        RegionPca::fit(
            Region::mouth(),
            markers,
            frames.iter().map(|f| f.as_slice()),
            t,
        )
        .unwrap()
    };
    let (a, b) = (fit(vec![4, 1], 0.9), fit(vec![0, 3, 2], 1.0));
    assert_eq!(b.dims(), 9, "a threshold of 1 keeps every direction");
    let frame = &frames[123];
    // κ_j = c_j · (x − μ) over the region's own markers.
    let coeffs = |p: &RegionPca| -> Vec<f64> {
        let x = gather(frame, &p.markers);
        p.components
            .iter()
            .map(|c| {
                c.iter()
                    .zip(&x)
                    .zip(&p.mean)
                    .map(|((c, x), m)| c * (x - m))
                    .sum()
            })
            .collect()
    };
    let mut all = vec![f64::NAN; a.dims() + b.dims()];
    project_all(&[a.clone(), b.clone()], frame, &mut all);
    let want: Vec<f64> = coeffs(&a).into_iter().chain(coeffs(&b)).collect();
    for (got, want) in all.iter().zip(&want) {
        assert!((got - want).abs() < 1e-9, "κ {got} vs {want}");
    }
    // With every direction kept, reconstruction returns the frame itself.
    let back = b.reconstruct(&all[a.dims()..]);
    for (got, want) in back.iter().zip(gather(frame, &b.markers)) {
        assert!((got - want).abs() < 1e-9, "reconstructed {got} vs {want}");
    }
}

/// A stable 2-dimensional order-2 LDS.
fn lds2(step: usize) -> Lds {
    Lds {
        order: 2,
        dim: 2,
        step,
        a: vec![vec![1.1, 0.2, -0.1, 0.8], vec![-0.3, 0.05, 0.02, -0.2]],
        b: vec![0.4, -0.3],
        noise: vec![0.05, 0.01, 0.01, 0.02],
        samples: 0,
    }
}

fn white(n: usize, dim: usize, sd: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = Normal::new(0.0, sd).unwrap();
    (0..n * dim).map(|_| g.sample(&mut rng)).collect()
}

/// Rows `[x_{n−1}; …; x_{n−m}; 1] → x_n` of every step of every phase.
fn regression_rows(
    seqs: &[&[f64]],
    dim: usize,
    order: usize,
    step: usize,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let (mut z, mut y) = (vec![], vec![]);
    for seq in seqs {
        let t = seq.len() / dim;
        let frame = |i: usize| &seq[i * dim..(i + 1) * dim];
        for phase in 0..step {
            let idx: Vec<usize> = (phase..t).step_by(step).collect();
            for n in order..idx.len() {
                let mut row: Vec<f64> = (1..=order)
                    .flat_map(|i| frame(idx[n - i]).to_vec())
                    .collect();
                row.push(1.0);
                z.push(row);
                y.push(frame(idx[n]).to_vec());
            }
        }
    }
    (z, y)
}

#[test]
fn the_lds_fit_is_the_least_squares_solution_over_every_sequence_and_phase() {
    let truth = lds2(1);
    let (s1, s2) = (
        truth.simulate(&white(500, 2, 0.2, 21), 500),
        truth.simulate(&white(333, 2, 0.2, 22), 333),
    );
    for step in [1, 3] {
        let seqs: [&[f64]; 2] = [&s1[..], &s2[..]];
        let fit = Lds::fit(&seqs, 2, 2, step).unwrap();
        let (z, y) = regression_rows(&seqs, 2, 2, step);
        let (rows, p) = (z.len(), z[0].len());
        assert_eq!(
            fit.samples, rows,
            "step {step}: every step of every phase, no step across sequences"
        );
        assert_eq!((fit.order, fit.dim, fit.step), (2, 2, step));
        let zm = DMatrix::from_fn(rows, p, |i, k| z[i][k]);
        let ym = DMatrix::from_fn(rows, 2, |i, k| y[i][k]);
        let w = zm.clone().svd(true, true).solve(&ym, 1e-14).unwrap();
        for i in 0..2 {
            for r in 0..2 {
                for c in 0..2 {
                    let (got, want) = (fit.a[i][r * 2 + c], w[(i * 2 + c, r)]);
                    assert!(
                        (got - want).abs() < 1e-7,
                        "step {step}: A{}[{r}][{c}] {got} vs {want}",
                        i + 1
                    );
                }
            }
        }
        for r in 0..2 {
            assert!(
                (fit.b[r] - w[(4, r)]).abs() < 1e-7,
                "step {step}: b[{r}] {} vs {}",
                fit.b[r],
                w[(4, r)]
            );
        }
        // Σ: residual covariance with the regression's degrees of freedom.
        let res = &ym - &zm * &w;
        let cov = res.transpose() * &res / (rows - p) as f64;
        for k in 0..4 {
            let want = cov[(k / 2, k % 2)];
            assert!(
                (fit.noise[k] - want).abs() < 1e-8 * cov.trace(),
                "step {step}: Σ[{k}] {} vs {want}",
                fit.noise[k]
            );
        }
    }
}

#[test]
fn the_lds_fit_needs_more_steps_than_unknowns_and_positive_sizes() {
    // dim 1, order 1: two unknowns (A, b).
    let seq = white(4, 1, 1.0, 23);
    assert!(
        Lds::fit(&[&seq[..3]], 1, 1, 1).is_err(),
        "two steps for two unknowns"
    );
    assert!(Lds::fit(&[&seq[..]], 1, 1, 1).is_ok(), "three steps");
    for (dim, order, step) in [(0, 1, 1), (1, 0, 1), (1, 1, 0)] {
        assert!(
            Lds::fit(&[&seq[..]], dim, order, step).is_err(),
            "{dim} {order} {step}"
        );
    }
}

/// Eq. 4's first line per step: −½ (d ln 2π + ln |Σ| + rᵀ Σ⁻¹ r).
fn gaussian_mean_ll(lds: &Lds, seq: &[f64], step: usize) -> Option<f64> {
    let d = lds.dim;
    let sigma = DMatrix::from_row_slice(d, d, &lds.noise);
    let (inv, log_det) = (
        sigma.clone().try_inverse().unwrap(),
        sigma.determinant().ln(),
    );
    let (z, y) = regression_rows(&[seq], d, lds.order, step);
    let lls: Vec<f64> = z
        .iter()
        .zip(&y)
        .map(|(z, y)| {
            let r = DVector::from_fn(d, |row, _| {
                let pred: f64 = lds.b[row]
                    + (0..lds.order)
                        .map(|i| {
                            (0..d)
                                .map(|c| lds.a[i][row * d + c] * z[i * d + c])
                                .sum::<f64>()
                        })
                        .sum::<f64>();
                y[row] - pred
            });
            -0.5 * (d as f64 * (2.0 * std::f64::consts::PI).ln()
                + log_det
                + (r.transpose() * &inv * &r)[(0, 0)])
        })
        .collect();
    (!lls.is_empty()).then(|| lls.iter().sum::<f64>() / lls.len() as f64)
}

fn mean_squared(lds: &Lds, seq: &[f64], step: usize) -> Option<f64> {
    let d = lds.dim;
    let (z, y) = regression_rows(&[seq], d, lds.order, step);
    let sq: Vec<f64> = z
        .iter()
        .zip(&y)
        .map(|(z, y)| {
            (0..d)
                .map(|row| {
                    let pred: f64 = lds.b[row]
                        + (0..lds.order)
                            .map(|i| {
                                (0..d)
                                    .map(|c| lds.a[i][row * d + c] * z[i * d + c])
                                    .sum::<f64>()
                            })
                            .sum::<f64>();
                    (y[row] - pred).powi(2)
                })
                .sum()
        })
        .collect();
    (!sq.is_empty()).then(|| sq.iter().sum::<f64>() / sq.len() as f64)
}

#[test]
fn closeness_is_the_gaussian_log_likelihood_and_squared_residual_per_step() {
    let seq = lds2(1).simulate(&white(300, 2, 0.2, 24), 300);
    for step in [1, 2, 5] {
        let lds = lds2(step);
        let close = |a: Option<f64>, b: Option<f64>, what: &str| {
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!(
                (a - b).abs() < 1e-9 * b.abs().max(1.0),
                "step {step}, {what}: {a} vs {b}"
            );
        };
        close(
            lds.mean_log_likelihood(&seq),
            gaussian_mean_ll(&lds, &seq, step),
            "log-likelihood",
        );
        close(
            lds.mean_log_likelihood_sampled(&seq),
            gaussian_mean_ll(&lds, &seq, 1),
            "sampled log-likelihood",
        );
        close(
            lds.mean_squared_residual(&seq),
            mean_squared(&lds, &seq, step),
            "squared residual",
        );
        close(
            lds.mean_squared_residual_sampled(&seq),
            mean_squared(&lds, &seq, 1),
            "sampled squared residual",
        );
    }
    // Too short for one step: order frames, or no phase longer than the order.
    let lds = lds2(2);
    assert!(lds.mean_log_likelihood_sampled(&seq[..4]).is_none());
    assert!(lds.mean_squared_residual_sampled(&seq[..4]).is_none());
    assert!(lds.mean_log_likelihood_sampled(&seq[..6]).is_some());
    assert!(
        lds.mean_log_likelihood(&seq[..8]).is_none(),
        "phases of two frames"
    );
    assert!(lds.mean_squared_residual(&seq[..8]).is_none());
    assert!(
        lds.mean_log_likelihood(&seq[..10]).is_some(),
        "phase 0 has three frames"
    );
    assert!(lds.mean_squared_residual(&seq[..10]).is_some());
}

#[test]
fn simulation_runs_eq2_from_a_zero_history() {
    let lds = lds2(1);
    let noise = white(50, 2, 0.1, 25);
    let got = lds.simulate(&noise, 50);
    let mut x = vec![0.0; 100];
    for t in 2..50 {
        for r in 0..2 {
            x[t * 2 + r] = lds.b[r]
                + noise[t * 2 + r]
                + (1..=2)
                    .map(|i| {
                        (0..2)
                            .map(|c| lds.a[i - 1][r * 2 + c] * x[(t - i) * 2 + c])
                            .sum::<f64>()
                    })
                    .sum::<f64>();
        }
    }
    for (g, w) in got.iter().zip(&x) {
        assert!((g - w).abs() < 1e-12, "{g} vs {w}");
    }
}
