//! Regression from the OMV (18 closeness values) to the POV (happy, angry,
//! sad) — Section 4.3: least-squares linear fitting, an RBF network and an SVR
//! with an RBF kernel, compared by Eq. 5,
//! `err = sqrt(Σ_i ‖TePOV_i − TePOV^_i‖² / TNum)`.
//!
//! Features are standardised with the training mean and spread first. The RBF
//! network follows Matlab's `newrbe`: one Gaussian unit per training sample,
//! output weights by least squares (with a small ridge term); its spread and
//! ridge, and the SVR's C, γ and ε, are chosen by k-fold cross-validation on
//! the training samples only.

use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::svm::Kernels;
use smartcore::svm::svr::{SVR, SVRParameters};

pub const OUT: usize = 3;

/// Eq. 5 over paired targets and predictions.
pub fn eq5_error(targets: &[[f64; OUT]], predictions: &[[f64; OUT]]) -> f64 {
    let ss: f64 = targets
        .iter()
        .zip(predictions)
        .map(|(t, p)| (0..OUT).map(|k| (t[k] - p[k]).powi(2)).sum::<f64>())
        .sum();
    (ss / targets.len().max(1) as f64).sqrt()
}

/// Feature standardisation fitted on training samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scaler {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

impl Scaler {
    pub fn fit(x: &[Vec<f64>]) -> Scaler {
        let d = x.first().map_or(0, Vec::len);
        let n = x.len().max(1) as f64;
        let mean: Vec<f64> = (0..d)
            .map(|j| x.iter().map(|r| r[j]).sum::<f64>() / n)
            .collect();
        let std = (0..d)
            .map(|j| (x.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n).sqrt())
            .map(|s| if s > 1e-12 { s } else { 1.0 })
            .collect();
        Scaler { mean, std }
    }

    /// The same, but the features in `pooled` share one spread, the root
    /// mean variance of the group: features in one unit (mm) keep their
    /// relative sizes, so that a direction that hardly varies (noise) is not
    /// blown up to the size of one that carries the signal.
    pub fn fit_pooled(x: &[Vec<f64>], pooled: std::ops::Range<usize>) -> Scaler {
        let mut s = Scaler::fit(x);
        let n = x.len().max(1) as f64;
        if !pooled.is_empty() {
            let var: f64 = pooled
                .clone()
                .map(|j| x.iter().map(|r| (r[j] - s.mean[j]).powi(2)).sum::<f64>() / n)
                .sum::<f64>()
                / pooled.len() as f64;
            let sd = if var.sqrt() > 1e-12 { var.sqrt() } else { 1.0 };
            s.std[pooled].iter_mut().for_each(|v| *v = sd);
        }
        s
    }

    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .zip(&self.mean)
            .zip(&self.std)
            .map(|((v, m), s)| (v - m) / s)
            .collect()
    }
}

/// One output of a fitted SVR: its support vectors, their weights, the offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SvrOutput {
    pub support: Vec<Vec<f64>>,
    pub weights: Vec<f64>,
    pub b: f64,
}

/// A fitted regressor; all work on standardised features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Regressor {
    /// `y = Wᵀ [x; 1]`.
    Linear { weights: Vec<Vec<f64>> },
    /// Partial least squares with `components` latent components (NIPALS,
    /// PLS2), which comes out as a linear map `y = Wᵀ [x; 1]`: for few
    /// samples of many correlated features.
    Pls {
        components: usize,
        weights: Vec<Vec<f64>>,
    },
    /// Gaussian units at `centres` with spread `sigma`, weights over `[φ; 1]`.
    Rbf {
        centres: Vec<Vec<f64>>,
        sigma: f64,
        ridge: f64,
        weights: Vec<Vec<f64>>,
    },
    /// SVR with an RBF kernel (fitted by smartcore), one per output:
    /// `y_k = Σ_i w_ki exp(−γ‖x − s_ki‖²) + b_k` over its support vectors.
    Svr {
        c: f64,
        gamma: f64,
        eps: f64,
        outputs: Vec<SvrOutput>,
    },
    /// None: a motion basis fitted without viewer ratings, which predicts
    /// no POV (synthesis with the label rule, Eq. 7, needs none).
    Unrated,
}

/// Why an unrated model predicts nothing, and what to do.
pub const UNRATED: &str = "this model was fitted without viewer ratings, so it predicts no POV: \
add ratings to the corpus (`facepem corpus import ... --ratings`), train with `facepem train`, \
or synthesise with `--emotion-cost label`";

impl Regressor {
    pub fn name(&self) -> &'static str {
        match self {
            Regressor::Linear { .. } => "linear",
            Regressor::Pls { .. } => "pls",
            Regressor::Rbf { .. } => "rbf",
            Regressor::Svr { .. } => "svr",
            Regressor::Unrated => "unrated",
        }
    }

    /// Checks shapes against `d` input features (for models read from files).
    pub fn validate(&self, d: usize) -> std::result::Result<(), String> {
        let rows_ok = |w: &[Vec<f64>], p: usize| w.len() == OUT && w.iter().all(|r| r.len() == p);
        let ok = match self {
            Regressor::Linear { weights } | Regressor::Pls { weights, .. } => {
                rows_ok(weights, d + 1)
            }
            Regressor::Rbf {
                centres,
                sigma,
                weights,
                ..
            } => {
                *sigma > 0.0
                    && centres.iter().all(|c| c.len() == d)
                    && rows_ok(weights, centres.len() + 1)
            }
            Regressor::Svr {
                c,
                gamma,
                eps,
                outputs,
            } => {
                *c > 0.0
                    && *gamma > 0.0
                    && *eps >= 0.0
                    && outputs.len() == OUT
                    && outputs.iter().all(|o| {
                        o.b.is_finite()
                            && o.weights.len() == o.support.len()
                            && o.weights.iter().all(|w| w.is_finite())
                            && o.support.iter().all(|s| s.len() == d)
                    })
            }
            Regressor::Unrated => true,
        };
        if ok {
            Ok(())
        } else {
            Err(format!("malformed model: {} regressor shapes", self.name()))
        }
    }

    pub fn fit_linear(x: &[Vec<f64>], y: &[[f64; OUT]]) -> Result<Regressor> {
        let rows: Vec<Vec<f64>> = x
            .iter()
            .map(|r| r.iter().copied().chain([1.0]).collect())
            .collect();
        Ok(Regressor::Linear {
            weights: ridge(&rows, y, 1e-6)?,
        })
    }

    /// PLS2 by NIPALS on (already standardised) features and centred targets.
    pub fn fit_pls(x: &[Vec<f64>], y: &[[f64; OUT]], components: usize) -> Result<Regressor> {
        let (n, p) = (x.len(), x.first().map_or(0, Vec::len));
        if n < 2 || p == 0 {
            return Err(Error::invalid("PLS needs at least two samples"));
        }
        let xm: Vec<f64> = (0..p)
            .map(|j| x.iter().map(|r| r[j]).sum::<f64>() / n as f64)
            .collect();
        let ym: [f64; OUT] =
            std::array::from_fn(|k| y.iter().map(|t| t[k]).sum::<f64>() / n as f64);
        let mut e = DMatrix::from_fn(n, p, |i, j| x[i][j] - xm[j]);
        let mut f = DMatrix::from_fn(n, OUT, |i, k| y[i][k] - ym[k]);
        let a = components.clamp(1, p.min(n - 1));
        let (mut w_all, mut p_all, mut c_all) = (
            DMatrix::<f64>::zeros(p, a),
            DMatrix::<f64>::zeros(p, a),
            DMatrix::<f64>::zeros(OUT, a),
        );
        let mut kept = 0;
        for c in 0..a {
            // Start from the target column with the most variance left.
            let start = (0..OUT)
                .max_by(|&i, &j| {
                    f.column(i)
                        .norm_squared()
                        .total_cmp(&f.column(j).norm_squared())
                })
                .expect("targets");
            let mut u = f.column(start).into_owned();
            if u.norm_squared() < 1e-18 {
                break;
            }
            let mut t = DVector::<f64>::zeros(n);
            let (mut w, mut q) = (DVector::<f64>::zeros(p), DVector::<f64>::zeros(OUT));
            for _ in 0..500 {
                w = e.tr_mul(&u);
                let norm = w.norm();
                if norm < 1e-18 {
                    break;
                }
                w /= norm;
                let t_new = &e * &w;
                q = f.tr_mul(&t_new) / t_new.norm_squared().max(1e-300);
                u = &f * &q / q.norm_squared().max(1e-300);
                let done = (&t_new - &t).norm() <= 1e-12 * t_new.norm().max(1e-300);
                t = t_new;
                if done {
                    break;
                }
            }
            let tt = t.norm_squared();
            if tt < 1e-18 {
                break;
            }
            let load = e.tr_mul(&t) / tt;
            e -= &t * load.transpose();
            f -= &t * q.transpose();
            w_all.set_column(c, &w);
            p_all.set_column(c, &load);
            c_all.set_column(c, &q);
            kept += 1;
        }
        if kept == 0 {
            return Err(Error::Internal("PLS found no component".into()));
        }
        let (w_all, p_all, c_all) = (
            w_all.columns(0, kept).into_owned(),
            p_all.columns(0, kept).into_owned(),
            c_all.columns(0, kept).into_owned(),
        );
        let inner = (p_all.transpose() * &w_all)
            .try_inverse()
            .ok_or_else(|| Error::Internal("PLS loadings are singular".into()))?;
        let b = w_all * inner * c_all.transpose(); // p × OUT
        let weights = (0..OUT)
            .map(|k| {
                let mut row: Vec<f64> = b.column(k).iter().copied().collect();
                let shift: f64 = row.iter().zip(&xm).map(|(b, m)| b * m).sum();
                row.push(ym[k] - shift);
                row
            })
            .collect();
        Ok(Regressor::Pls {
            components: kept,
            weights,
        })
    }

    pub fn fit_rbf(
        x: &[Vec<f64>],
        y: &[[f64; OUT]],
        sigma: f64,
        ridge_l: f64,
    ) -> Result<Regressor> {
        let rows: Vec<Vec<f64>> = x.iter().map(|r| rbf_row(r, x, sigma)).collect();
        Ok(Regressor::Rbf {
            centres: x.to_vec(),
            sigma,
            ridge: ridge_l,
            weights: ridge(&rows, y, ridge_l)?,
        })
    }

    pub fn svr(
        x: &[Vec<f64>],
        y: &[[f64; OUT]],
        c: f64,
        gamma: f64,
        eps: f64,
    ) -> Result<Regressor> {
        Ok(Regressor::Svr {
            c,
            gamma,
            eps,
            outputs: svr_fit(x, y, c, gamma, eps)?,
        })
    }

    /// Predictions for a batch, rows in parallel (each row's arithmetic is
    /// its own, so the answers do not depend on the threads).
    pub fn predict(&self, xs: &[Vec<f64>]) -> Result<Vec<[f64; OUT]>> {
        use rayon::prelude::*;
        match self {
            Regressor::Linear { weights } | Regressor::Pls { weights, .. } => Ok(xs
                .par_iter()
                .map(|r| apply(weights, &r.iter().copied().chain([1.0]).collect::<Vec<_>>()))
                .collect()),
            Regressor::Rbf {
                centres,
                sigma,
                weights,
                ..
            } => Ok(xs
                .par_iter()
                .map(|r| apply(weights, &rbf_row(r, centres, *sigma)))
                .collect()),
            Regressor::Svr { gamma, outputs, .. } => Ok(xs
                .par_iter()
                .map(|x| {
                    std::array::from_fn(|k| {
                        let o = &outputs[k];
                        o.support
                            .iter()
                            .zip(&o.weights)
                            .map(|(s, w)| {
                                let d2: f64 = s.iter().zip(x).map(|(a, b)| (a - b).powi(2)).sum();
                                w * (-gamma * d2).exp()
                            })
                            .sum::<f64>()
                            + o.b
                    })
                })
                .collect()),
            Regressor::Unrated => Err(Error::invalid(UNRATED)),
        }
    }
}

fn rbf_row(x: &[f64], centres: &[Vec<f64>], sigma: f64) -> Vec<f64> {
    centres
        .iter()
        .map(|c| {
            (-c.iter().zip(x).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / (2.0 * sigma * sigma))
                .exp()
        })
        .chain([1.0])
        .collect()
}

fn apply(w: &[Vec<f64>], row: &[f64]) -> [f64; OUT] {
    std::array::from_fn(|k| w[k].iter().zip(row).map(|(a, b)| a * b).sum())
}

/// Ridge least squares: one weight vector per output.
fn ridge(rows: &[Vec<f64>], y: &[[f64; OUT]], lambda: f64) -> Result<Vec<Vec<f64>>> {
    let (n, p) = (rows.len(), rows.first().map_or(0, Vec::len));
    let a = DMatrix::from_fn(n, p, |i, j| rows[i][j]);
    // tr_mul is plain dot products: the same bits on every CPU, unlike the
    // run-time-dispatched matrix kernels.
    let mut ata = a.tr_mul(&a);
    let scale = (ata.trace() / p.max(1) as f64).max(1e-12);
    ata += DMatrix::identity(p, p) * (lambda * scale);
    let chol = ata
        .cholesky()
        .ok_or_else(|| Error::Internal("regression normal equations are singular".into()))?;
    Ok((0..OUT)
        .map(|k| {
            let b = a.tr_mul(&DVector::from_fn(n, |i, _| y[i][k]));
            chol.solve(&b).iter().copied().collect()
        })
        .collect())
}

/// Fits one smartcore SVR per output and keeps what prediction needs.
fn svr_fit(
    x: &[Vec<f64>],
    y: &[[f64; OUT]],
    c: f64,
    gamma: f64,
    eps: f64,
) -> Result<Vec<SvrOutput>> {
    let fail = |e: smartcore::error::Failed| Error::Internal(format!("SVR: {e}"));
    // smartcore 0.7's SVR keeps only the first n features of each of its n
    // training rows (and then fails on a shape mismatch) when there are fewer
    // rows than features. Each row repeated r times with C/r is the same
    // problem (the dual variables of a row's copies add up to one of the
    // original's), with enough rows.
    let repeat = x
        .first()
        .map_or(1, |r| r.len())
        .div_ceil(x.len().max(1))
        .max(1);
    let rows: Vec<Vec<f64>> = (0..repeat).flat_map(|_| x.iter().cloned()).collect();
    let train = DenseMatrix::from_2d_vec(&rows).map_err(fail)?;
    let params = SVRParameters::default()
        .with_c(c / repeat as f64)
        .with_eps(eps)
        .with_kernel(Kernels::rbf().with_gamma(gamma));
    (0..OUT)
        .map(|k| {
            let yk: Vec<f64> = (0..repeat).flat_map(|_| y.iter().map(|t| t[k])).collect();
            let model = SVR::fit(&train, &yk, &params).map_err(fail)?;
            // smartcore keeps the fitted state private; its serde form is the way out.
            let v =
                serde_json::to_value(&model).map_err(|e| Error::Internal(format!("SVR: {e}")))?;
            let support: Vec<Vec<f64>> = serde_json::from_value(v["instances"].clone())
                .map_err(|e| Error::Internal(format!("SVR support vectors: {e}")))?;
            let weights: Vec<f64> = serde_json::from_value(v["w"].clone())
                .map_err(|e| Error::Internal(format!("SVR weights: {e}")))?;
            let b = v["b"]
                .as_f64()
                .ok_or_else(|| Error::Internal("SVR offset".into()))?;
            Ok(merge_copies(support, weights, b))
        })
        .collect()
}

/// One support vector per distinct row, its copies' weights summed.
fn merge_copies(support: Vec<Vec<f64>>, weights: Vec<f64>, b: f64) -> SvrOutput {
    let mut out = SvrOutput {
        support: Vec::new(),
        weights: Vec::new(),
        b,
    };
    for (s, w) in support.into_iter().zip(weights) {
        match out.support.iter().position(|t| *t == s) {
            Some(i) => out.weights[i] += w,
            None => {
                out.support.push(s);
                out.weights.push(w);
            }
        }
    }
    out
}

/// Deterministic k-fold assignment (sample i → fold i mod k after a fixed
/// shuffle); the cross-validation of the regressors uses seed 7.
pub fn folds(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    for i in (1..n).rev() {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        order.swap(i, (s % (i as u64 + 1)) as usize);
    }
    let mut fold = vec![0; n];
    for (rank, &i) in order.iter().enumerate() {
        fold[i] = rank % k;
    }
    fold
}

/// Fits a regressor to training samples.
type Fit<'a> = &'a dyn Fn(&[Vec<f64>], &[[f64; OUT]]) -> Result<Regressor>;

/// Mean cross-validated Eq. 5 error of `make` on the training samples.
fn cv_error(x: &[Vec<f64>], y: &[[f64; OUT]], k: usize, make: Fit) -> Result<f64> {
    let fold = folds(x.len(), k, 7);
    let (mut targets, mut preds) = (vec![], vec![]);
    for f in 0..k {
        let pick = |keep: bool| -> (Vec<Vec<f64>>, Vec<[f64; OUT]>) {
            (0..x.len())
                .filter(|&i| (fold[i] != f) == keep)
                .map(|i| (x[i].clone(), y[i]))
                .unzip()
        };
        let ((tx, ty), (vx, vy)) = (pick(true), pick(false));
        if vx.is_empty() || tx.len() < 3 {
            continue;
        }
        // Clamped to the scale, as the held-out predictions are.
        preds.extend(
            make(&tx, &ty)?
                .predict(&vx)?
                .into_iter()
                .map(|p| p.map(|v| v.clamp(0.0, 10.0))),
        );
        targets.extend(vy);
    }
    if targets.is_empty() {
        return Ok(f64::INFINITY);
    }
    Ok(eq5_error(&targets, &preds))
}

/// The hyperparameters chosen and their cross-validated error.
#[derive(Debug, Clone, Serialize)]
pub struct Choice {
    pub params: Vec<(String, f64)>,
    pub cv_error: f64,
}

/// Fits PLS on the features `inputs` (the others get no weight), its number
/// of components (1 to 10) chosen by `k`-fold CV.
pub fn fit_pls_cv(
    x: &[Vec<f64>],
    y: &[[f64; OUT]],
    k: usize,
    inputs: std::ops::Range<usize>,
) -> Result<(Regressor, Choice)> {
    let d = x.first().map_or(0, Vec::len);
    let fit = |tx: &[Vec<f64>], ty: &[[f64; OUT]], a: usize| -> Result<Regressor> {
        let sub: Vec<Vec<f64>> = tx.iter().map(|r| r[inputs.clone()].to_vec()).collect();
        let Regressor::Pls {
            components,
            weights,
        } = Regressor::fit_pls(&sub, ty, a)?
        else {
            unreachable!("fit_pls makes a PLS")
        };
        // Back to every feature: zero weight outside `inputs`, the intercept last.
        let weights = weights
            .into_iter()
            .map(|w| {
                let mut full = vec![0.0; d + 1];
                full[inputs.clone()].copy_from_slice(&w[..inputs.len()]);
                full[d] = w[inputs.len()];
                full
            })
            .collect();
        Ok(Regressor::Pls {
            components,
            weights,
        })
    };
    let most = inputs.len().min(x.len().saturating_sub(2)).clamp(1, 10);
    let grid: Vec<usize> = (1..=most).collect();
    let (e, a) = best_of(&grid, |a| cv_error(x, y, k, &|tx, ty| fit(tx, ty, a)))?;
    let choice = Choice {
        params: vec![("components".into(), a as f64)],
        cv_error: e,
    };
    Ok((fit(x, y, a)?, choice))
}

/// Fits least squares (with a whisper of ridge) and reports its `k`-fold CV error.
pub fn fit_linear_cv(x: &[Vec<f64>], y: &[[f64; OUT]], k: usize) -> Result<(Regressor, Choice)> {
    let e = cv_error(x, y, k, &|tx, ty| Regressor::fit_linear(tx, ty))?;
    let choice = Choice {
        params: Vec::new(),
        cv_error: e,
    };
    Ok((Regressor::fit_linear(x, y)?, choice))
}

/// The grid point with the lowest CV error (the first such, in grid order),
/// the points evaluated in parallel.
fn best_of<P: Copy + Send + Sync>(
    grid: &[P],
    error: impl Fn(P) -> Result<f64> + Sync,
) -> Result<(f64, P)> {
    use rayon::prelude::*;
    let errors: Vec<f64> = grid.par_iter().map(|&p| error(p)).collect::<Result<_>>()?;
    let k = (0..grid.len()).fold(0, |b, i| if errors[i] < errors[b] { i } else { b });
    Ok((errors[k], grid[k]))
}

/// Fits the RBF network with spread and ridge chosen by `k`-fold CV.
pub fn fit_rbf_cv(x: &[Vec<f64>], y: &[[f64; OUT]], k: usize) -> Result<(Regressor, Choice)> {
    let d = x.first().map_or(1, Vec::len) as f64;
    let grid: Vec<(f64, f64)> = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0]
        .iter()
        .flat_map(|s| [1e-6, 1e-3, 1e-2, 1e-1].map(|l| (s * d.sqrt(), l)))
        .collect();
    let (e, (sigma, lambda)) = best_of(&grid, |(sigma, lambda)| {
        cv_error(x, y, k, &|tx, ty| Regressor::fit_rbf(tx, ty, sigma, lambda))
    })?;
    let choice = Choice {
        params: vec![("spread".into(), sigma), ("ridge".into(), lambda)],
        cv_error: e,
    };
    Ok((Regressor::fit_rbf(x, y, sigma, lambda)?, choice))
}

/// Fits the SVR with C, γ and ε chosen by `k`-fold CV.
pub fn fit_svr_cv(x: &[Vec<f64>], y: &[[f64; OUT]], k: usize) -> Result<(Regressor, Choice)> {
    let d = x.first().map_or(1, Vec::len) as f64;
    let grid: Vec<(f64, f64, f64)> = [1.0, 10.0, 100.0, 1000.0]
        .iter()
        .flat_map(|&c| {
            [0.03, 0.1, 0.3, 1.0]
                .iter()
                .flat_map(move |g| [0.05, 0.2, 0.5].map(|eps| (c, g / d, eps)))
        })
        .collect();
    let (e, (c, gamma, eps)) = best_of(&grid, |(c, gamma, eps)| {
        cv_error(x, y, k, &|tx, ty| Regressor::svr(tx, ty, c, gamma, eps))
    })?;
    let choice = Choice {
        params: vec![
            ("C".into(), c),
            ("gamma".into(), gamma),
            ("epsilon".into(), eps),
        ],
        cv_error: e,
    };
    Ok((Regressor::svr(x, y, c, gamma, eps)?, choice))
}
