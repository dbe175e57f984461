//! Blendshape weights from marker displacements: per frame the bounded
//! least-squares fit with a small temporal smoothness term,
//!
//! `w_t = argmin ‖B w − d_t‖² + λ ‖w − w_{t−1}‖² + Σ_i μ_i w_i²` subject to `0 ≤ w ≤ 1`,
//!
//! where `B` holds the basis's shapes as columns (mm per unit weight) and
//! `d_t` the face's displacement from its neutral at frame `t`. The term in
//! `λ` pulls each frame towards the one before, as a live solver must (the
//! frames are solved in order, each from the last alone), which steadies the
//! weights the markers barely determine and leaves the others to the data.
//! The tiny ridge `μ_i = ` [`RIDGE`]` · ‖B_i‖²` makes the optimum unique where
//! shapes cancel (jawLeft against jawRight): of weights that fit equally
//! well, the smaller win.
//!
//! Each frame's problem is a box-constrained quadratic program, solved
//! exactly by a primal active-set method warm-started at the previous
//! frame's weights (mostly one Cholesky factorisation per frame).

use nalgebra::{DMatrix, DVector};

/// `μ_i / ‖B_i‖²`: a ridge that shrinks a weight by about 0.01%.
pub const RIDGE: f64 = 1e-4;

/// The solver of one basis: its shapes that move markers, `B` and `BᵀB + μ`.
pub struct Solver {
    /// Which shapes are solved for (the others never move a marker or are
    /// the opposite of one).
    pub shapes: Vec<usize>,
    /// Per solved shape, the shape whose field is exactly its negative
    /// (jawRight of jawLeft): one signed weight in [−1, 1] stands for both,
    /// its negative part the opposite's.
    pub opposite: Vec<Option<usize>>,
    /// Columns after the shapes' with no bounds (a rigid correction).
    pub free: usize,
    b: DMatrix<f64>,
    h: DMatrix<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

/// The weights and how the solve went.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Per frame, a weight per solved shape ([`Solver::shapes`]), in [0, 1]
    /// (in [−1, 1] for one with an opposite), then the [`Solver::free`]
    /// unbounded ones.
    pub weights: Vec<Vec<f64>>,
    /// Newton steps over all frames (one per frame when no bound changes).
    pub steps: usize,
    /// False when a frame's active set cycled (round-off) and the frame kept
    /// the best point reached.
    pub converged: bool,
}

impl Solver {
    /// `columns[j]` is shape `j`'s displacement field, flattened (`3M`);
    /// `free` fields follow whose weights have no bounds.
    pub fn new(columns: &[Vec<f64>], free: &[Vec<f64>]) -> Solver {
        let negated =
            |i: usize, j: usize| columns[i].iter().zip(&columns[j]).all(|(a, b)| *a == -*b);
        let mut shapes = Vec::new();
        let mut opposite = Vec::new();
        for j in 0..columns.len() {
            let seen = columns[j].iter().any(|&x| x != 0.0);
            let twin = shapes.iter().any(|&i| negated(i, j));
            if seen && !twin {
                shapes.push(j);
                opposite.push((j + 1..columns.len()).find(|&o| negated(j, o)));
            }
        }
        let mut lo: Vec<f64> = opposite
            .iter()
            .map(|o| if o.is_some() { -1.0 } else { 0.0 })
            .collect();
        let mut hi = vec![1.0; shapes.len()];
        lo.extend(free.iter().map(|_| f64::NEG_INFINITY));
        hi.extend(free.iter().map(|_| f64::INFINITY));
        let rows = columns.first().map_or(0, |c| c.len());
        let col = |c: usize| match shapes.get(c) {
            Some(&j) => &columns[j],
            None => &free[c - shapes.len()],
        };
        let b = DMatrix::from_fn(rows, shapes.len() + free.len(), |r, c| col(c)[r]);
        let mut h = b.transpose() * &b;
        for i in 0..h.nrows() {
            h[(i, i)] *= 1.0 + RIDGE;
        }
        Solver {
            shapes,
            opposite,
            free: free.len(),
            b,
            h,
            lo,
            hi,
        }
    }

    /// The displacement the weights `w` (one per solved shape) make.
    pub fn displacement(&self, w: &[f64]) -> Vec<f64> {
        (&self.b * DVector::from_column_slice(w))
            .as_slice()
            .to_vec()
    }

    /// Weights for the displacements `d` (per frame, `3M`), smoothness `λ ≥ 0`.
    pub fn solve(&self, d: &[Vec<f64>], smoothness: f64) -> Solution {
        let k = self.shapes.len() + self.free;
        let mut w = DVector::<f64>::zeros(k);
        let (mut steps, mut converged) = (0, true);
        let mut weights = Vec::with_capacity(d.len());
        for (t, d) in d.iter().enumerate() {
            let mut q = self.b.tr_mul(&DVector::from_column_slice(d));
            // The first frame has no frame before it to be pulled towards.
            let pull = if t == 0 { 0.0 } else { smoothness };
            q.axpy(pull, &w, 1.0);
            let (s, ok) = box_qp(&self.h, pull, &q, (&self.lo, &self.hi), &mut w);
            steps += s;
            converged &= ok;
            weights.push(w.as_slice().to_vec());
        }
        Solution {
            weights,
            steps,
            converged,
        }
    }
}

/// `min ½ wᵀ(H + pI)w − qᵀw` over `lo ≤ w ≤ hi` (bounds may be infinite),
/// from the feasible `w`: a
/// primal active-set method. Newton steps on the free weights stop at the
/// first bound they cross, which then holds that weight; at the optimum of
/// the free weights the held weight whose gradient points most into the box
/// is released, until none does. Returns the Newton steps taken and whether
/// the optimum was reached.
pub(crate) fn box_qp(
    h: &DMatrix<f64>,
    p: f64,
    q: &DVector<f64>,
    (lo, hi): (&[f64], &[f64]),
    w: &mut DVector<f64>,
) -> (usize, bool) {
    let k = w.len();
    let lo = |i: usize| lo[i];
    let hi = |i: usize| hi[i];
    let grad = |w: &DVector<f64>| h * w + w * p - q;
    // How much the objective falls per unit a held weight leaves its bound.
    let inward = |w: &DVector<f64>, g: &DVector<f64>, i: usize| {
        if w[i] <= lo(i) {
            -g[i]
        } else if w[i] >= hi(i) {
            g[i]
        } else {
            0.0
        }
    };
    let g = grad(w);
    let mut held: Vec<bool> = (0..k)
        .map(|i| (w[i] <= lo(i) || w[i] >= hi(i)) && inward(w, &g, i) <= 0.0)
        .collect();
    let mut steps = 0;
    // Each pass holds or releases one weight; the cap guards against round-off cycling.
    while steps < 8 * k + 8 {
        let free: Vec<usize> = (0..k).filter(|&i| !held[i]).collect();
        if !free.is_empty() {
            steps += 1;
            let g = grad(w);
            // Newton step on the free weights: (H + pI)_FF s = −g_F.
            let hf = DMatrix::from_fn(free.len(), free.len(), |r, c| {
                h[(free[r], free[c])] + if r == c { p } else { 0.0 }
            });
            let gf = DVector::from_fn(free.len(), |r, _| -g[free[r]]);
            let Some(step) = hf.cholesky().map(|c| c.solve(&gf)) else {
                return (steps, false);
            };
            // The largest part of the step that stays within the box.
            let mut alpha = 1.0f64;
            let mut hit = None;
            for (r, &i) in free.iter().enumerate() {
                let s = step[r];
                let room = if s > 0.0 { hi(i) - w[i] } else { lo(i) - w[i] };
                if s != 0.0 && room / s < alpha {
                    alpha = (room / s).max(0.0);
                    hit = Some((i, s > 0.0));
                }
            }
            for (r, &i) in free.iter().enumerate() {
                w[i] = (w[i] + alpha * step[r]).clamp(lo(i), hi(i));
            }
            if let Some((i, up)) = hit {
                w[i] = if up { hi(i) } else { lo(i) };
                held[i] = true;
                continue;
            }
        }
        // Optimal with these weights held: release the one most wanting to move.
        let g = grad(w);
        let best = (0..k)
            .filter(|&i| held[i])
            .map(|i| (i, inward(w, &g, i)))
            .filter(|&(_, v)| v > 1e-9 * (1.0 + q.amax()))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, _)) => held[i] = false,
            None => return (steps, true),
        }
    }
    (steps, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The optimum of a box QP satisfies KKT: zero gradient on free weights,
    /// outward gradient on held ones.
    #[test]
    fn the_active_set_method_reaches_the_kkt_point() {
        let a = DMatrix::from_fn(6, 4, |r, c| {
            ((r * 7 + c * 3) % 5) as f64 - 1.5 + (r == c) as u8 as f64
        });
        let h = a.transpose() * &a;
        for (case, q) in [
            DVector::from_vec(vec![3.0, -2.0, 40.0, 0.5]),
            DVector::from_vec(vec![-1.0, -1.0, -1.0, -1.0]),
            DVector::from_vec(vec![9.0, 9.0, -9.0, 2.0]),
        ]
        .into_iter()
        .enumerate()
        {
            let mut w = DVector::zeros(4);
            let (lo, hi) = (
                [0.0, 0.0, 0.0, f64::NEG_INFINITY],
                [1.0, 1.0, 1.0, f64::INFINITY],
            );
            let (_, ok) = box_qp(&h, 0.1, &q, (&lo, &hi), &mut w);
            assert!(ok, "case {case}");
            let g = &h * &w + &w * 0.1 - &q;
            // The last weight is unbounded.
            assert!(
                g[3].abs() < 1e-9,
                "case {case}: the unbounded weight with g {}",
                g[3]
            );
            for i in 0..3 {
                assert!((0.0..=1.0).contains(&w[i]));
                match w[i] {
                    0.0 => assert!(g[i] >= -1e-9, "case {case}: w{i} = 0 with g {}", g[i]),
                    1.0 => assert!(g[i] <= 1e-9, "case {case}: w{i} = 1 with g {}", g[i]),
                    _ => assert!(g[i].abs() < 1e-9, "case {case}: free w{i} with g {}", g[i]),
                }
            }
        }
    }
}
