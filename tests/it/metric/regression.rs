//! The OMV → POV regressors of Section 4.3 and their selection, against
//! independent computations: Eq. 5 written out, closed-form ridge and least
//! squares, PLS as a Krylov-space regression, and k-fold cross-validation
//! redone sample by sample.

use facepem::metric::regress::{
    OUT, Regressor, Scaler, SvrOutput, eq5_error, fit_linear_cv, fit_pls_cv, fit_rbf_cv,
    fit_svr_cv, folds,
};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// `n` samples of `d` features and POVs inside the 0–10 scale, a smooth
/// function of the features plus noise.
fn samples(n: usize, d: usize, seed: u64) -> (Vec<Vec<f64>>, Vec<[f64; OUT]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = Normal::new(0.0, 1.0).unwrap();
    let x: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..d).map(|_| g.sample(&mut rng)).collect())
        .collect();
    let y = x
        .iter()
        .map(|r| {
            let s: f64 = r
                .iter()
                .enumerate()
                .map(|(j, v)| v * (j as f64 + 1.0) / d as f64)
                .sum();
            [
                5.0 + 1.5 * s + 0.3 * g.sample(&mut rng),
                4.0 + 2.0 * (r[0]).tanh() + 0.3 * g.sample(&mut rng),
                3.0 + r[d - 1] * r[0] * 0.5 + 0.3 * g.sample(&mut rng),
            ]
        })
        .collect();
    (x, y)
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol * b.abs().max(1.0),
        "{what}: {a} vs {b}"
    );
}

fn with_one(r: &[f64]) -> Vec<f64> {
    r.iter().copied().chain([1.0]).collect()
}

#[test]
fn eq5_is_the_root_mean_squared_pov_distance() {
    let t = [[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]];
    let p = [[1.0, 2.0, 5.0], [3.0, 4.0, 0.0]];
    close(
        eq5_error(&t, &p),
        (29.0f64 / 2.0).sqrt(),
        1e-15,
        "two samples",
    );
    assert_eq!(eq5_error(&[], &[]), 0.0);
}

#[test]
fn scalers_use_the_population_spread_and_pool_a_group() {
    let x = vec![
        vec![1.0, 10.0, 5.0, 0.0],
        vec![3.0, 10.0, 7.0, 4.0],
        vec![2.0, 10.0, 9.0, 8.0],
        vec![6.0, 10.0, 3.0, 0.0],
    ];
    let col = |j: usize| -> Vec<f64> { x.iter().map(|r| r[j]).collect() };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let var = |v: &[f64]| v.iter().map(|a| (a - mean(v)).powi(2)).sum::<f64>() / v.len() as f64;
    let s = Scaler::fit(&x);
    for j in 0..4 {
        close(s.mean[j], mean(&col(j)), 1e-15, "mean");
    }
    close(s.std[0], var(&col(0)).sqrt(), 1e-15, "population spread");
    assert_eq!(s.std[1], 1.0, "a constant feature keeps unit spread");
    // A spread of exactly the 1e-12 floor counts as none (√(fl(x²)) = x).
    let at_floor = Scaler::fit(&[vec![0.0], vec![2e-12]]);
    assert_eq!(at_floor.std, [1.0]);
    let above = Scaler::fit(&[vec![0.0], vec![2.0001e-12]]).std[0];
    assert!((above - 1.00005e-12).abs() < 1e-26, "{above}");
    let pooled = |v: f64| Scaler::fit_pooled(&[vec![0.0, 0.0], vec![v, v]], 0..2).std;
    assert_eq!(
        pooled(2e-12),
        [1.0, 1.0],
        "a pooled spread at the floor counts as none"
    );
    assert!((pooled(2.0001e-12)[0] - 1.00005e-12).abs() < 1e-26);
    let z = s.apply(&[4.0, 12.0, 6.0, 1.0]);
    close(
        z[0],
        (4.0 - mean(&col(0))) / s.std[0],
        1e-15,
        "standardised",
    );
    close(z[1], 2.0, 1e-15, "constant feature: shifted only");
    // Features 2 and 3 share the root mean of their variances.
    let p = Scaler::fit_pooled(&x, 2..4);
    let pooled = ((var(&col(2)) + var(&col(3))) / 2.0).sqrt();
    close(p.std[2], pooled, 1e-15, "pooled spread");
    close(p.std[3], pooled, 1e-15, "pooled spread");
    assert_eq!(p.std[..2], s.std[..2], "outside the group: unchanged");
    assert_eq!(p.mean, s.mean);
    assert_eq!(
        Scaler::fit_pooled(&x, 1..2).std[1],
        1.0,
        "a still group keeps unit spread"
    );
    assert_eq!(
        Scaler::fit_pooled(&x, 2..2),
        s,
        "an empty group changes nothing"
    );
}

/// `(AᵀA + λ·tr(AᵀA)/p·I)⁻¹ Aᵀ y` for each output: the documented ridge.
fn ridge_closed_form(rows: &[Vec<f64>], y: &[[f64; OUT]], lambda: f64) -> Vec<Vec<f64>> {
    let (n, p) = (rows.len(), rows[0].len());
    let a = DMatrix::from_fn(n, p, |i, j| rows[i][j]);
    let ata = a.transpose() * &a;
    let m = &ata + DMatrix::identity(p, p) * (lambda * ata.trace() / p as f64);
    let lu = m.lu();
    (0..OUT)
        .map(|k| {
            let b = a.transpose() * DVector::from_fn(n, |i, _| y[i][k]);
            lu.solve(&b).unwrap().iter().copied().collect()
        })
        .collect()
}

#[test]
fn rbf_weights_are_the_closed_form_ridge_over_gaussian_units() {
    let (x, y) = samples(25, 3, 31);
    let (sigma, lambda) = (1.3, 0.1);
    let phi = |r: &[f64]| -> Vec<f64> {
        x.iter()
            .map(|c| {
                (-c.iter().zip(r).map(|(a, b)| (a - b).powi(2)).sum::<f64>()
                    / (2.0 * sigma * sigma))
                    .exp()
            })
            .chain([1.0])
            .collect()
    };
    let rows: Vec<Vec<f64>> = x.iter().map(|r| phi(r)).collect();
    let want = ridge_closed_form(&rows, &y, lambda);
    let fit = Regressor::fit_rbf(&x, &y, sigma, lambda).unwrap();
    let Regressor::Rbf {
        centres,
        sigma: s,
        ridge,
        weights,
    } = &fit
    else {
        panic!("{fit:?}")
    };
    assert_eq!((centres, *s, *ridge), (&x, sigma, lambda));
    for k in 0..OUT {
        for (a, b) in weights[k].iter().zip(&want[k]) {
            close(*a, *b, 1e-8, "RBF weight");
        }
    }
    let (new, _) = samples(5, 3, 32);
    for (p, r) in fit.predict(&new).unwrap().iter().zip(&new) {
        let f = phi(r);
        for k in 0..OUT {
            close(
                p[k],
                want[k].iter().zip(&f).map(|(w, v)| w * v).sum(),
                1e-8,
                "RBF prediction",
            );
        }
    }
}

#[test]
fn linear_regression_is_least_squares_with_an_intercept() {
    let (x, y) = samples(40, 4, 33);
    let fit = Regressor::fit_linear(&x, &y).unwrap();
    let rows: Vec<Vec<f64>> = x.iter().map(|r| with_one(r)).collect();
    let want = ridge_closed_form(&rows, &y, 1e-6);
    let Regressor::Linear { weights } = &fit else {
        panic!("{fit:?}")
    };
    for k in 0..OUT {
        for (a, b) in weights[k].iter().zip(&want[k]) {
            close(*a, *b, 1e-9, "linear weight");
        }
    }
    // The whisper of ridge leaves it within 1e-4 of plain least squares.
    let a = DMatrix::from_fn(40, 5, |i, j| rows[i][j]);
    let svd = a.svd(true, true);
    for k in 0..OUT {
        let ols = svd
            .solve(&DVector::from_fn(40, |i, _| y[i][k]), 1e-12)
            .unwrap();
        for (a, b) in weights[k].iter().zip(ols.iter()) {
            close(*a, *b, 1e-4, "against OLS");
        }
    }
}

/// PLS1 with `a` components fits in the Krylov space of `S = XcᵀXc` from
/// `s = Xcᵀyc`: `β = K (Kᵀ S K)⁻¹ Kᵀ s` with `K = [s, Ss, …, S^{a−1}s]`.
fn krylov_pls(x: &[Vec<f64>], y: &[f64], a: usize) -> (Vec<f64>, f64, Vec<f64>) {
    let (n, p) = (x.len(), x[0].len());
    let xm: Vec<f64> = (0..p)
        .map(|j| x.iter().map(|r| r[j]).sum::<f64>() / n as f64)
        .collect();
    let ym = y.iter().sum::<f64>() / n as f64;
    let xc = DMatrix::from_fn(n, p, |i, j| x[i][j] - xm[j]);
    let yc = DVector::from_fn(n, |i, _| y[i] - ym);
    let s_mat = xc.transpose() * &xc;
    let s = xc.transpose() * &yc;
    let mut k = DMatrix::zeros(p, a);
    let mut v = s.clone();
    for c in 0..a {
        v /= v.norm();
        k.set_column(c, &v);
        v = &s_mat * &v;
    }
    let inner = (k.transpose() * &s_mat * &k).try_inverse().unwrap();
    let beta = &k * inner * k.transpose() * &s;
    (beta.iter().copied().collect(), ym, xm)
}

/// PLS2 as the textbook defines it: each weight the dominant left singular
/// vector of the deflated cross-covariance `EᵀF`; scores `t = E w`, loadings
/// `p = Eᵀt / tᵀt`, `c = Fᵀt / tᵀt`, both blocks deflated by `t`; then
/// `B = W (PᵀW)⁻¹ Cᵀ`. Returns `B` (features × outputs) and the means.
fn svd_pls2(x: &[Vec<f64>], y: &[[f64; OUT]], a: usize) -> (DMatrix<f64>, Vec<f64>, Vec<f64>) {
    let (n, p) = (x.len(), x[0].len());
    let xm: Vec<f64> = (0..p)
        .map(|j| x.iter().map(|r| r[j]).sum::<f64>() / n as f64)
        .collect();
    let ym: Vec<f64> = (0..OUT)
        .map(|k| y.iter().map(|t| t[k]).sum::<f64>() / n as f64)
        .collect();
    let mut e = DMatrix::from_fn(n, p, |i, j| x[i][j] - xm[j]);
    let mut f = DMatrix::from_fn(n, OUT, |i, k| y[i][k] - ym[k]);
    let (mut w_all, mut p_all, mut c_all) = (
        DMatrix::zeros(p, a),
        DMatrix::zeros(p, a),
        DMatrix::zeros(OUT, a),
    );
    for c in 0..a {
        let svd = (e.transpose() * &f).svd(true, false);
        let u = svd.u.unwrap();
        let top = (0..svd.singular_values.len())
            .max_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]))
            .unwrap();
        let w = u.column(top).into_owned();
        let t = &e * &w;
        let tt = t.norm_squared();
        let load = e.transpose() * &t / tt;
        let q = f.transpose() * &t / tt;
        e -= &t * load.transpose();
        f -= &t * q.transpose();
        w_all.set_column(c, &w);
        p_all.set_column(c, &load);
        c_all.set_column(c, &q);
    }
    let b = &w_all * (p_all.transpose() * &w_all).try_inverse().unwrap() * c_all.transpose();
    (b, xm, ym)
}

#[test]
fn pls_fits_in_the_krylov_space_and_with_every_component_is_least_squares() {
    let (x, y) = samples(30, 4, 34);
    let (new, _) = samples(6, 4, 35);
    // Three equal outputs: PLS2 reduces to PLS1 on that output. (Four
    // components span every feature: least squares, checked below.)
    let same: Vec<[f64; OUT]> = y.iter().map(|t| [t[0]; OUT]).collect();
    for a in 1..=3 {
        let fit = Regressor::fit_pls(&x, &same, a).unwrap();
        let Regressor::Pls { components, .. } = &fit else {
            panic!("{fit:?}")
        };
        assert_eq!(*components, a);
        let (beta, ym, xm) = krylov_pls(&x, &same.iter().map(|t| t[0]).collect::<Vec<_>>(), a);
        for (p, r) in fit.predict(&new).unwrap().iter().zip(&new) {
            let want = ym
                + r.iter()
                    .zip(&xm)
                    .zip(&beta)
                    .map(|((v, m), b)| (v - m) * b)
                    .sum::<f64>();
            for v in p {
                close(*v, want, 1e-7, &format!("PLS1, {a} components"));
            }
        }
    }
    // Three different outputs, fewer components than features: the textbook PLS2.
    for a in 1..=3 {
        let fit = Regressor::fit_pls(&x, &y, a).unwrap();
        let (b, xm, ym) = svd_pls2(&x, &y, a);
        for (p, r) in fit.predict(&new).unwrap().iter().zip(&new) {
            for k in 0..OUT {
                let want = ym[k] + (0..4).map(|j| (r[j] - xm[j]) * b[(j, k)]).sum::<f64>();
                close(
                    p[k],
                    want,
                    1e-7,
                    &format!("PLS2, {a} components, output {k}"),
                );
            }
        }
    }
    // Every component on three different outputs: each is least squares.
    let full = Regressor::fit_pls(&x, &y, 4).unwrap();
    let rows: Vec<Vec<f64>> = x.iter().map(|r| with_one(r)).collect();
    let a = DMatrix::from_fn(30, 5, |i, j| rows[i][j]);
    let svd = a.svd(true, true);
    let Regressor::Pls { weights, .. } = &full else {
        panic!()
    };
    for k in 0..OUT {
        let ols = svd
            .solve(&DVector::from_fn(30, |i, _| y[i][k]), 1e-12)
            .unwrap();
        for (a, b) in weights[k].iter().zip(ols.iter()) {
            close(
                *a,
                *b,
                1e-8,
                &format!("PLS2 with every component, output {k}"),
            );
        }
    }
    let count = |a: usize| match Regressor::fit_pls(&x, &y, a).unwrap() {
        Regressor::Pls { components, .. } => components,
        other => panic!("{other:?}"),
    };
    assert_eq!(
        (count(0), count(9)),
        (1, 4),
        "components clamped to 1 ..= features"
    );
    let (few, few_y) = (x[..3].to_vec(), y[..3].to_vec());
    assert!(
        matches!(
            Regressor::fit_pls(&few, &few_y, 4).unwrap(),
            Regressor::Pls { components: 2, .. }
        ),
        "at most n − 1"
    );
    assert!(
        Regressor::fit_pls(&x[..1], &y[..1], 1).is_err(),
        "one sample"
    );
    assert!(
        Regressor::fit_pls(&x, &vec![[2.0; OUT]; 30], 2).is_err(),
        "constant targets have no component"
    );
}

#[test]
fn svr_predicts_by_its_kernel_expansion_and_fits_fewer_rows_than_features() {
    let out = |b: f64| SvrOutput {
        support: vec![vec![0.0, 1.0], vec![2.0, -1.0]],
        weights: vec![0.5, -2.0],
        b,
    };
    let svr = Regressor::Svr {
        c: 1.0,
        gamma: 0.3,
        eps: 0.1,
        outputs: vec![out(1.0), out(-1.0), out(0.0)],
    };
    let p = svr.predict(&[vec![1.0, 0.5]]).unwrap()[0];
    let want = 0.5 * (-0.3f64 * (1.0 + 0.25)).exp() - 2.0 * (-0.3f64 * (1.0 + 2.25)).exp();
    for (k, b) in [1.0, -1.0, 0.0].iter().enumerate() {
        close(p[k], want + b, 1e-15, "kernel expansion");
    }
    // Five samples of twelve features: the training rows are repeated inside.
    let (x, y) = samples(5, 12, 36);
    let fit = Regressor::svr(&x, &y, 1000.0, 0.05, 0.1).unwrap();
    let Regressor::Svr { outputs, .. } = &fit else {
        panic!("{fit:?}")
    };
    for o in outputs {
        assert!(
            o.support.iter().all(|s| x.contains(s)),
            "support vectors are training rows"
        );
        for (i, s) in o.support.iter().enumerate() {
            assert!(
                !o.support[..i].contains(s),
                "each row once, its copies merged"
            );
        }
    }
    for (p, t) in fit.predict(&x).unwrap().iter().zip(&y) {
        for k in 0..OUT {
            assert!(
                (p[k] - t[k]).abs() <= 0.1 + 1e-2,
                "inside the ε-tube: {} vs {}",
                p[k],
                t[k]
            );
        }
    }
    // The same problem with the rows repeated by hand and C shared among copies.
    let soft = Regressor::svr(&x, &y, 0.5, 0.05, 0.1).unwrap();
    let (x4, y4): (Vec<Vec<f64>>, Vec<[f64; OUT]>) = (0..4)
        .flat_map(|_| x.iter().cloned().zip(y.iter().copied()))
        .unzip();
    let by_hand = Regressor::svr(&x4, &y4, 0.5 / 4.0, 0.05, 0.1).unwrap();
    let (new, _) = samples(4, 12, 37);
    for (a, b) in soft
        .predict(&new)
        .unwrap()
        .iter()
        .zip(by_hand.predict(&new).unwrap())
    {
        for k in 0..OUT {
            close(a[k], b[k], 2e-2, "repeated rows");
        }
    }
}

#[test]
fn folds_are_a_balanced_deterministic_shuffle() {
    let f = folds(23, 5, 7);
    assert_eq!(f, folds(23, 5, 7));
    assert_ne!(f, folds(23, 5, 8), "the seed matters");
    let sizes: Vec<usize> = (0..5)
        .map(|k| f.iter().filter(|&&v| v == k).count())
        .collect();
    assert!(
        sizes.iter().all(|&s| s == 4 || s == 5) && sizes.iter().sum::<usize>() == 23,
        "{sizes:?}"
    );
    assert_ne!(f, (0..23).map(|i| i % 5).collect::<Vec<_>>(), "shuffled");
    // Neighbouring samples land in the same fold about one time in k.
    let big = folds(2000, 5, 7);
    let same = big.windows(2).filter(|w| w[0] == w[1]).count();
    assert!(
        (300..500).contains(&same),
        "{same} of 1999 neighbours share a fold"
    );
    // Over seeds, a uniform shuffle: with n = k = 4 a sample's fold is its
    // rank, each rank a quarter of the time, and 15 of 24 orders leave some
    // sample at its own index (a cyclic shuffle never would).
    let (mut first, mut fixed) = ([0usize; 4], 0);
    for seed in 0..800 {
        let f = folds(4, 4, seed);
        first[f[0]] += 1;
        fixed += usize::from((0..4).any(|i| f[i] == i));
    }
    assert!(
        first.iter().all(|c| (150..=250).contains(c)),
        "sample 0's fold over 800 seeds: {first:?}"
    );
    assert!(
        (440..=560).contains(&fixed),
        "{fixed} of 800 orders with a fixed point (500 expected)"
    );
}

type Fitter<'a> = dyn Fn(&[Vec<f64>], &[[f64; OUT]]) -> Regressor + 'a;

/// Pooled Eq. 5 of k-fold CV, predictions clamped to the 0–10 scale; folds
/// with fewer than three training samples are skipped.
fn cv_by_hand(x: &[Vec<f64>], y: &[[f64; OUT]], k: usize, fit: &Fitter) -> f64 {
    let fold = folds(x.len(), k, 7);
    let (mut t, mut p) = (vec![], vec![]);
    for f in 0..k {
        let train: Vec<usize> = (0..x.len()).filter(|&i| fold[i] != f).collect();
        let test: Vec<usize> = (0..x.len()).filter(|&i| fold[i] == f).collect();
        if test.is_empty() || train.len() < 3 {
            continue;
        }
        let model = fit(
            &train.iter().map(|&i| x[i].clone()).collect::<Vec<_>>(),
            &train.iter().map(|&i| y[i]).collect::<Vec<_>>(),
        );
        for &i in &test {
            let v = model.predict(std::slice::from_ref(&x[i])).unwrap()[0];
            p.push(v.map(|v| v.clamp(0.0, 10.0)));
            t.push(y[i]);
        }
    }
    if t.is_empty() {
        f64::INFINITY
    } else {
        eq5_error(&t, &p)
    }
}

/// The first grid point with the lowest error.
fn first_best<P: Copy>(grid: &[P], err: impl Fn(P) -> f64) -> (f64, P) {
    let mut best = (err(grid[0]), grid[0]);
    for &g in &grid[1..] {
        let e = err(g);
        if e < best.0 {
            best = (e, g);
        }
    }
    best
}

#[test]
fn regressors_are_chosen_by_cross_validation_on_the_training_samples() {
    let (x, y) = samples(24, 5, 38);
    let k = 4;
    let (lin, choice) = fit_linear_cv(&x, &y, k).unwrap();
    close(
        choice.cv_error,
        cv_by_hand(&x, &y, k, &|a, b| Regressor::fit_linear(a, b).unwrap()),
        1e-12,
        "linear CV",
    );
    assert_eq!(
        lin,
        Regressor::fit_linear(&x, &y).unwrap(),
        "refitted on every training sample"
    );

    // PLS on features 1..4 only, 1 ..= 3 components.
    let sub = |r: &[Vec<f64>]| -> Vec<Vec<f64>> { r.iter().map(|v| v[1..4].to_vec()).collect() };
    let (pls, choice) = fit_pls_cv(&x, &y, k, 1..4).unwrap();
    let (e, a) = first_best(&[1, 2, 3], |a| {
        cv_by_hand(&sub(&x), &y, k, &|tx, ty| {
            Regressor::fit_pls(tx, ty, a).unwrap()
        })
    });
    assert_eq!(choice.params, vec![("components".to_string(), a as f64)]);
    close(choice.cv_error, e, 1e-12, "PLS CV");
    let Regressor::Pls { weights, .. } = &pls else {
        panic!("{pls:?}")
    };
    assert!(
        weights
            .iter()
            .all(|w| w.len() == 6 && w[0] == 0.0 && w[4] == 0.0),
        "no weight outside the inputs"
    );
    for (p, q) in pls.predict(&x).unwrap().iter().zip(
        Regressor::fit_pls(&sub(&x), &y, a)
            .unwrap()
            .predict(&sub(&x))
            .unwrap(),
    ) {
        for j in 0..OUT {
            close(p[j], q[j], 1e-12, "PLS on the inputs alone");
        }
    }

    let sd = 5f64.sqrt();
    let grid: Vec<(f64, f64)> = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0]
        .iter()
        .flat_map(|s| [1e-6, 1e-3, 1e-2, 1e-1].map(|l| (s * sd, l)))
        .collect();
    let (rbf, choice) = fit_rbf_cv(&x, &y, k).unwrap();
    let (e, (s, l)) = first_best(&grid, |(s, l)| {
        cv_by_hand(&x, &y, k, &|tx, ty| {
            Regressor::fit_rbf(tx, ty, s, l).unwrap()
        })
    });
    assert_eq!(
        choice.params,
        vec![("spread".to_string(), s), ("ridge".to_string(), l)]
    );
    close(choice.cv_error, e, 1e-12, "RBF CV");
    assert_eq!(rbf, Regressor::fit_rbf(&x, &y, s, l).unwrap());

    let grid: Vec<(f64, f64, f64)> = [1.0, 10.0, 100.0, 1000.0]
        .iter()
        .flat_map(|&c| {
            [0.03, 0.1, 0.3, 1.0]
                .iter()
                .flat_map(move |g| [0.05, 0.2, 0.5].map(|e| (c, g / 5.0, e)))
        })
        .collect();
    let (svr, choice) = fit_svr_cv(&x, &y, k).unwrap();
    let (e, (c, g, eps)) = first_best(&grid, |(c, g, e)| {
        cv_by_hand(&x, &y, k, &|tx, ty| {
            Regressor::svr(tx, ty, c, g, e).unwrap()
        })
    });
    assert_eq!(
        choice.params,
        vec![
            ("C".to_string(), c),
            ("gamma".to_string(), g),
            ("epsilon".to_string(), eps)
        ]
    );
    close(choice.cv_error, e, 1e-12, "SVR CV");
    assert_eq!(svr, Regressor::svr(&x, &y, c, g, eps).unwrap());

    // Three samples in three folds leave two to train on: no fold counts.
    assert!(
        fit_linear_cv(&x[..3], &y[..3], 3)
            .unwrap()
            .1
            .cv_error
            .is_infinite()
    );
    assert!(
        fit_linear_cv(&x[..4], &y[..4], 4)
            .unwrap()
            .1
            .cv_error
            .is_finite(),
        "three are enough"
    );
}

#[test]
fn regressor_shapes_are_checked_and_named() {
    let (x, y) = samples(8, 2, 39);
    let lin = Regressor::fit_linear(&x, &y).unwrap();
    let pls = Regressor::fit_pls(&x, &y, 2).unwrap();
    let rbf = Regressor::fit_rbf(&x, &y, 1.0, 0.01).unwrap();
    let svr = Regressor::svr(&x, &y, 10.0, 0.5, 0.1).unwrap();
    let names: Vec<&str> = [&lin, &pls, &rbf, &svr, &Regressor::Unrated]
        .iter()
        .map(|r| r.name())
        .collect();
    assert_eq!(names, ["linear", "pls", "rbf", "svr", "unrated"]);
    for r in [&lin, &pls, &rbf, &svr, &Regressor::Unrated] {
        assert_eq!(r.validate(2), Ok(()), "{}", r.name());
    }
    for r in [&lin, &pls, &rbf, &svr] {
        assert!(
            r.validate(3).is_err(),
            "{} with another feature count",
            r.name()
        );
    }
    let broken = |f: &dyn Fn(&mut Regressor), base: &Regressor| {
        let mut r = base.clone();
        f(&mut r);
        r.validate(2).unwrap_err()
    };
    let msg = broken(
        &|r| {
            if let Regressor::Linear { weights } = r {
                weights.pop();
            }
        },
        &lin,
    );
    assert_eq!(msg, "malformed model: linear regressor shapes");
    broken(
        &|r| {
            if let Regressor::Linear { weights } = r {
                weights[1].push(0.0);
            }
        },
        &lin,
    );
    broken(
        &|r| {
            if let Regressor::Rbf { sigma, .. } = r {
                *sigma = 0.0;
            }
        },
        &rbf,
    );
    broken(
        &|r| {
            if let Regressor::Rbf { centres, .. } = r {
                centres[3].pop();
            }
        },
        &rbf,
    );
    broken(
        &|r| {
            if let Regressor::Rbf { weights, .. } = r {
                weights[2].pop();
            }
        },
        &rbf,
    );
    broken(
        &|r| {
            if let Regressor::Svr { c, .. } = r {
                *c = 0.0;
            }
        },
        &svr,
    );
    broken(
        &|r| {
            if let Regressor::Svr { gamma, .. } = r {
                *gamma = 0.0;
            }
        },
        &svr,
    );
    broken(
        &|r| {
            if let Regressor::Svr { eps, .. } = r {
                *eps = -0.1;
            }
        },
        &svr,
    );
    broken(
        &|r| {
            if let Regressor::Svr { outputs, .. } = r {
                outputs.pop();
            }
        },
        &svr,
    );
    broken(
        &|r| {
            if let Regressor::Svr { outputs, .. } = r {
                outputs[1].b = f64::NAN;
            }
        },
        &svr,
    );
    broken(
        &|r| {
            if let Regressor::Svr { outputs, .. } = r {
                outputs[0].weights.pop();
            }
        },
        &svr,
    );
    broken(
        &|r| {
            if let Regressor::Svr { outputs, .. } = r {
                outputs[2].weights[0] = f64::INFINITY;
            }
        },
        &svr,
    );
    broken(
        &|r| {
            if let Regressor::Svr { outputs, .. } = r {
                outputs[0].support[0].push(1.0);
            }
        },
        &svr,
    );
    let mut zero_eps = svr.clone();
    if let Regressor::Svr { eps, .. } = &mut zero_eps {
        *eps = 0.0;
    }
    assert_eq!(zero_eps.validate(2), Ok(()), "ε may be zero");
    let err = Regressor::Unrated.predict(&x).unwrap_err().to_string();
    assert!(err.contains("without viewer ratings"), "{err}");
}
