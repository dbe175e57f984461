//! The exact optimum of Eq. 6 over every candidate the phoneme rule admits,
//! without pruning: Viterbi over the full trellis, made fast by bounds that
//! can never discard the optimum.
//!
//! SmoCost is a scaled Euclidean distance between one node's exit state and
//! the next one's entry state (zero for a take's own continuation), so the
//! forward step `f(b) = u(b) + min_a [f(a) + s‖x_a − y_b‖]` needs no pair
//! whose bound already loses:
//!
//! * a feasible path first gives an upper bound `U` on the optimum (the
//!   optimum through each segment's 8 cheapest candidates and their takes'
//!   continuations); a candidate whose `f` plus the cheapest possible
//!   completion (the later segments' least own costs) exceeds `U` cannot lie
//!   on an optimal path, so it is searched only below that limit and, if
//!   nothing is found there, discarded;
//! * the previous segment's candidates are visited in increasing `f(a)`; once
//!   `f(a)` reaches the best found for `b`, no later `a` can win (joins are
//!   never negative), so the scan stops;
//! * each pair is first bounded by its distance along the states' six
//!   principal axes (a projection never lengthens a distance; they hold 93%
//!   of the spread of the default database's states), eight pairs at a time;
//! * a distance that passes is summed in blocks, the states' widest axes
//!   first, and abandoned once its partial sum shows the pair cannot win.
//!
//! Every pair is thus either evaluated or proved no better than the best: the
//! result is the optimum of the whole trellis (up to floating-point rounding,
//! ~1e-12 of the cost), which is its certificate. [`Stats`] says how many of
//! the pairs the bounds decided and how many candidates `U` discarded.
//!
//! ```
//! use facepem::synth::exact::{JoinSpace, Layer, Trellis, optimum};
//! // Two segments, two candidates each, 1-D states; row 0 continues into row 3.
//! let space = JoinSpace::new(
//!     1,
//!     &[0.0, 10.0, 0.0, 0.0],
//!     &[0.0, 0.0, 4.0, 8.0],
//!     vec![3, u32::MAX, u32::MAX, u32::MAX],
//! );
//! let t = Trellis {
//!     layers: vec![
//!         Layer { rows: vec![0, 1], unary: vec![1.0, 0.0] },
//!         Layer { rows: vec![2, 3], unary: vec![0.0, 0.5] },
//!     ],
//!     space: &space,
//!     scale: 1.0,
//! };
//! let best = optimum(&t).unwrap();
//! // 0 → 3 costs 1 + 0 (a continuation) + 0.5; 1 → 3: 0 + 2 + 0.5; 1 → 2: 0 + 6 + 0.
//! assert_eq!(best.path, vec![0, 1]);
//! assert!((best.cost - 1.5).abs() < 1e-12);
//! ```

use super::slab::Slab;
use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::Serialize;

/// Coordinates summed between two checks of the bound, and candidates
/// bounded at once.
const BLOCK: usize = 8;

/// A skip needs the bound to exceed the reach by this factor, which rounding
/// in the projection (~1e-15) cannot produce: the bound never loses a pair.
const SAFE: f64 = 1.0 - 1e-9;

/// Principal axes of the first bound: six held 93% of the default
/// database's spread (four 83%, eight 95%) and searched the 10 s bench's
/// line fastest on both the default database and its takes ten times over.
pub const HEAD: usize = 6;

/// The states a join compares, ready for [`optimum`]: row `r`'s exit state
/// (where it leaves off) and entry state (where it begins), padded with
/// zeros to whole blocks and expressed in the principal basis of all
/// states (which keeps every distance), and their first six coordinates —
/// the cheap first bound, since a projection onto orthonormal axes never
/// lengthens a distance.
#[derive(Debug, Clone, PartialEq)]
pub struct JoinSpace {
    /// Coordinates per row, padded.
    pub width: usize,
    pub exit: Slab<f64>,
    pub entry: Slab<f64>,
    /// [`HEAD`] per row.
    pub head_exit: Slab<f64>,
    pub head_entry: Slab<f64>,
    /// Each row's successor row (`u32::MAX`: none), joined at zero cost.
    pub successor: Slab<u32>,
}

impl JoinSpace {
    /// From row-major states of `dim` coordinates and each row's successor.
    pub fn new(dim: usize, exit: &[f64], entry: &[f64], successor: Vec<u32>) -> JoinSpace {
        let rows = successor.len();
        assert!(
            exit.len() == rows * dim && entry.len() == rows * dim,
            "states of {rows} rows"
        );
        JoinSpace::filled(dim, rows, successor, |r, x, y| {
            x.copy_from_slice(&exit[r * dim..][..dim]);
            y.copy_from_slice(&entry[r * dim..][..dim]);
        })
    }

    /// Padded rows written in place by `fill(row, exit, entry)` (`dim`
    /// coordinates each), which spares a database its copies.
    pub fn filled(
        dim: usize,
        rows: usize,
        successor: Vec<u32>,
        fill: impl Fn(usize, &mut [f64], &mut [f64]),
    ) -> JoinSpace {
        assert_eq!(successor.len(), rows, "a successor per row");
        let width = JoinSpace::width_for(dim);
        let (mut exit, mut entry) = (vec![0.0; rows * width], vec![0.0; rows * width]);
        for (r, (x, y)) in exit
            .chunks_exact_mut(width)
            .zip(entry.chunks_exact_mut(width))
            .enumerate()
        {
            fill(r, &mut x[..dim], &mut y[..dim]);
        }
        // Every state in the principal basis: distances are those of the
        // original coordinates (an orthonormal change of basis), but a
        // partial sum reaches a limit sooner, its first block holding most
        // of the spread; and the first bound reads its first `HEAD`.
        let axes = principal_axes(width, &exit, &entry);
        // Rows in parallel: each row's arithmetic is its own.
        let rotate = |v: &mut Vec<f64>| {
            v.par_chunks_mut(width).for_each_init(
                || vec![0.0; width],
                |row, r| {
                    for (k, axis) in axes.chunks_exact(width).enumerate() {
                        row[k] = axis.iter().zip(&*r).map(|(a, x)| a * x).sum();
                    }
                    r.copy_from_slice(row);
                },
            );
        };
        rotate(&mut exit);
        rotate(&mut entry);
        let head = |v: &[f64]| -> Vec<f64> {
            v.chunks_exact(width)
                .flat_map(|r| r[..HEAD].iter().copied())
                .collect()
        };
        JoinSpace {
            width,
            head_exit: head(&exit).into(),
            head_entry: head(&entry).into(),
            exit: exit.into(),
            entry: entry.into(),
            successor: successor.into(),
        }
    }

    /// Coordinates per row of states of `dim`: whole blocks.
    pub fn width_for(dim: usize) -> usize {
        dim.div_ceil(BLOCK).max(1) * BLOCK
    }

    /// The number of rows.
    pub fn rows(&self) -> usize {
        self.successor.len()
    }

    /// Whether all its arrays are read in place from a file ([`Slab`]).
    pub fn in_place(&self) -> bool {
        [&self.exit, &self.entry, &self.head_exit, &self.head_entry]
            .iter()
            .all(|a| a.in_place())
            && self.successor.in_place()
    }

    fn exit(&self, row: u32) -> &[f64] {
        &self.exit[row as usize * self.width..][..self.width]
    }

    fn entry(&self, row: u32) -> &[f64] {
        &self.entry[row as usize * self.width..][..self.width]
    }
}

/// The principal axes (orthonormal, `width` each, row-major, the widest
/// spread first) of exit and entry states together, from at most 2,048 of
/// them taken evenly (distances and the bound hold in any orthonormal basis;
/// the sample only decides how soon a partial sum tells).
fn principal_axes(width: usize, exit: &[f64], entry: &[f64]) -> Vec<f64> {
    let rows = exit.len() / width;
    let step = (2 * rows).div_ceil(2048).max(1);
    let states: Vec<&[f64]> = exit
        .chunks_exact(width)
        .chain(entry.chunks_exact(width))
        .step_by(step)
        .collect();
    if states.is_empty() {
        return DMatrix::<f64>::identity(width, width).as_slice().to_vec();
    }
    let mut axes = vec![0.0; width * width];
    let n = states.len() as f64;
    let mean: Vec<f64> = (0..width)
        .map(|j| states.iter().map(|s| s[j]).sum::<f64>() / n)
        .collect();
    let centred = DMatrix::<f64>::from_fn(states.len(), width, |i, j| states[i][j] - mean[j]);
    let cov = centred.tr_mul(&centred);
    let eig = cov.symmetric_eigen();
    let mut by: Vec<usize> = (0..width).collect();
    by.sort_by(|&a, &b| {
        eig.eigenvalues[b]
            .total_cmp(&eig.eigenvalues[a])
            .then(a.cmp(&b))
    });
    for (k, &c) in by.iter().enumerate() {
        let v = eig.eigenvectors.column(c);
        let norm = v.norm();
        for j in 0..width {
            axes[k * width + j] = v[j] / norm;
        }
    }
    axes
}

/// One segment's candidates.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// Each candidate's row in the [`JoinSpace`].
    pub rows: Vec<u32>,
    /// Each candidate's own cost (PhoMtchCost + ConstrCost).
    pub unary: Vec<f64>,
}

/// A trellis whose join cost is `scale · ‖exit[a] − entry[b]‖`, or zero where
/// `b` is `a`'s successor.
#[derive(Debug, Clone, PartialEq)]
pub struct Trellis<'a> {
    pub layers: Vec<Layer>,
    pub space: &'a JoinSpace,
    pub scale: f64,
}

/// How much of the trellis the bounds decided.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Candidates over all segments.
    pub candidates: u64,
    /// (previous, current) candidate pairs of all joins.
    pub pairs: u64,
    /// Pairs whose distance was summed to the end.
    pub evaluated: u64,
    /// Candidates proved off every optimal path by the upper bound alone.
    pub discarded: u64,
}

impl Stats {
    /// The share of pairs decided by a bound alone.
    pub fn bounded_share(&self) -> f64 {
        if self.pairs == 0 {
            0.0
        } else {
            1.0 - self.evaluated as f64 / self.pairs as f64
        }
    }
}

/// The optimum: one candidate index per layer, its cost, and the work done.
#[derive(Debug, Clone, PartialEq)]
pub struct Optimum {
    pub path: Vec<usize>,
    pub cost: f64,
    pub stats: Stats,
}

/// The previous segment's live candidates (finite `f`) in increasing `f`
/// (padded to whole blocks by candidates at `f = ∞`), with their exit
/// states' projections coordinate by coordinate (`head[k * len + i]`), so
/// that the first bound for eight of them at once is a few vector
/// instructions.
struct Sorted {
    order: Vec<u32>,
    f: Vec<f64>,
    head: Vec<f64>,
}

impl Sorted {
    #[inline(always)]
    fn fill(&mut self, space: &JoinSpace, layer: &Layer, f: &[f64]) {
        self.order.clear();
        // Candidates the upper bound discarded (f = ∞) are left out.
        self.order
            .extend((0..layer.rows.len() as u32).filter(|&p| f[p as usize].is_finite()));
        self.order
            .sort_by(|&p, &q| f[p as usize].total_cmp(&f[q as usize]).then(p.cmp(&q)));
        let len = self.order.len().div_ceil(BLOCK) * BLOCK;
        self.order.resize(len, u32::MAX);
        self.f.clear();
        self.f.extend(
            self.order
                .iter()
                .map(|&p| f.get(p as usize).copied().unwrap_or(f64::INFINITY)),
        );
        self.head.clear();
        self.head.resize(HEAD * len, 0.0);
        for (i, &p) in self.order.iter().enumerate() {
            if let Some(&row) = layer.rows.get(p as usize) {
                let x = &space.head_exit[row as usize * HEAD..][..HEAD];
                for (k, &v) in x.iter().enumerate() {
                    self.head[k * len + i] = v;
                }
            }
        }
    }
}

/// The projected `‖x − y‖²` of the eight candidates from `base` to `y`.
#[inline(always)]
fn head_distances(s: &Sorted, base: usize, y: &[f64; HEAD]) -> [f64; BLOCK] {
    let len = s.f.len();
    let column = |k: usize| -> &[f64; BLOCK] {
        s.head[k * len + base..][..BLOCK]
            .try_into()
            .expect("a block")
    };
    let mut part = [0.0; BLOCK];
    // Unrolled by hand: the eight sums stay in registers.
    macro_rules! add {
        ($($k:literal)*) => {$(
            let (c, yk) = (column($k), y[$k]);
            for j in 0..BLOCK {
                let d = c[j] - yk;
                part[j] += d * d;
            }
        )*};
    }
    add!(0 1 2 3 4 5);
    const _: () = assert!(HEAD == 6, "the columns added above are the HEAD");
    part
}

/// `‖x − y‖²`, or any value ≥ `limit` once the partial sum reaches it (the
/// flag says whether it was completed).
#[inline(always)]
fn distance2_below(x: &[f64], y: &[f64], limit: f64) -> (f64, bool) {
    let mut acc = 0.0;
    for (x, y) in x.chunks_exact(BLOCK).zip(y.chunks_exact(BLOCK)) {
        let mut l = [0.0; BLOCK];
        for k in 0..BLOCK {
            let d = x[k] - y[k];
            l[k] = d * d;
        }
        acc += ((l[0] + l[1]) + (l[2] + l[3])) + ((l[4] + l[5]) + (l[6] + l[7]));
        if acc >= limit {
            return (acc, false);
        }
    }
    (acc, true)
}

/// The exact optimum of the trellis; `None` when a layer is empty.
///
/// On x86-64 processors with AVX2 the inner loop runs compiled for it (four
/// lanes instead of two); the arithmetic, and so the result, is the same.
pub fn optimum(t: &Trellis) -> Option<Optimum> {
    if t.layers.is_empty() || t.layers.iter().any(|l| l.rows.is_empty()) {
        return None;
    }
    Some(forward(t, upper_bound(t)))
}

/// Candidates per layer of the path that gives the upper bound.
const UPPER_BEAM: usize = 8;

/// The cost of one feasible path: the optimum through each layer's
/// [`UPPER_BEAM`] cheapest candidates by their own cost and the
/// continuations of the previous layer's beam (zero joins, which the
/// cheapest alone would rarely chain), found by [`forward`] itself: the same
/// operations, and rounding is monotone, so no forward value along that path
/// in the whole trellis can exceed it. No optimum costs more.
fn upper_bound(t: &Trellis) -> f64 {
    let mut index = vec![u32::MAX; t.space.rows()];
    let mut layers: Vec<Layer> = Vec::with_capacity(t.layers.len());
    for l in &t.layers {
        let mut k: Vec<usize> = (0..l.rows.len()).collect();
        let by = |&p: &usize, &q: &usize| l.unary[p].total_cmp(&l.unary[q]).then(p.cmp(&q));
        if k.len() > UPPER_BEAM {
            k.select_nth_unstable_by(UPPER_BEAM, by);
            k.truncate(UPPER_BEAM);
        }
        if let Some(before) = layers.last() {
            for (p, &row) in l.rows.iter().enumerate() {
                index[row as usize] = p as u32;
            }
            k.extend(before.rows.iter().filter_map(|&r| {
                let next = *index.get(t.space.successor[r as usize] as usize)?;
                (next != u32::MAX).then_some(next as usize)
            }));
            for &row in &l.rows {
                index[row as usize] = u32::MAX;
            }
        }
        k.sort_unstable();
        k.dedup();
        layers.push(Layer {
            rows: k.iter().map(|&p| l.rows[p]).collect(),
            unary: k.iter().map(|&p| l.unary[p]).collect(),
        });
    }
    let small = Trellis {
        layers,
        space: t.space,
        scale: t.scale,
    };
    forward(&small, f64::INFINITY).cost
}

/// For each layer, the least the layers after it can add: their cheapest
/// own costs, joins taken as zero.
fn rest_lower_bounds(t: &Trellis) -> Vec<f64> {
    let mut rest = vec![0.0; t.layers.len()];
    for i in (0..t.layers.len() - 1).rev() {
        let least = t.layers[i + 1]
            .unary
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        rest[i] = rest[i + 1] + least;
    }
    rest
}

/// Candidates of a layer searched as one task, and the fewest of a layer
/// searched in parallel.
const TASK: usize = 64;
const PARALLEL: usize = 1024;

/// One join of the forward pass: the previous layer's candidates and values.
struct Join<'a> {
    t: &'a Trellis<'a>,
    prev: &'a Layer,
    f: &'a [f64],
    sorted: &'a Sorted,
    /// `zero[row]`: the previous candidate this row continues, if any.
    zero: &'a [u32],
    avx2: bool,
}

impl Join<'_> {
    /// [`Join::best`], compiled for AVX2 where the processor has it.
    #[inline(always)]
    fn step(&self, row: u32, cap: f64) -> (f64, u32, u64) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the processor has AVX2, checked when `self` was made.
            return unsafe { self.best_avx2(row, cap) };
        }
        self.best(row, cap)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn best_avx2(&self, row: u32, cap: f64) -> (f64, u32, u64) {
        self.best(row, cap)
    }

    /// The best predecessor of `row` below `cap` (`u32::MAX` if none), its
    /// `f + join`, and the pairs evaluated in full. A continuation costs
    /// nothing; any other pair is scanned in increasing `f(a)`, and the scan
    /// stops once `f(a)` alone reaches the best.
    #[inline(always)]
    fn best(&self, row: u32, cap: f64) -> (f64, u32, u64) {
        let (space, sorted) = (self.t.space, self.sorted);
        let inverse = 1.0 / self.t.scale;
        let (mut best, mut at) = match self.zero[row as usize] {
            p if p != u32::MAX && self.f[p as usize] <= cap => (self.f[p as usize], p),
            _ => (cap, u32::MAX),
        };
        let mut evaluated = 0;
        let y = space.entry(row);
        let yh: &[f64; HEAD] = space.head_entry[row as usize * HEAD..][..HEAD]
            .try_into()
            .expect("a block");
        for base in (0..sorted.f.len()).step_by(BLOCK) {
            if sorted.f[base] >= best {
                break;
            }
            let part = head_distances(sorted, base, yh);
            let fs = &sorted.f[base..][..BLOCK];
            let mut any = false;
            for j in 0..BLOCK {
                let reach = (best - fs[j]) * inverse;
                any |= (reach > 0.0) & (part[j] * SAFE < reach * reach);
            }
            if !any {
                continue;
            }
            for j in 0..BLOCK {
                let reach = (best - fs[j]) * inverse;
                if !(reach > 0.0 && part[j] * SAFE < reach * reach) {
                    continue;
                }
                let p = sorted.order[base + j];
                let x = space.exit(self.prev.rows[p as usize]);
                let (d2, whole) = distance2_below(x, y, reach * reach);
                if whole {
                    evaluated += 1;
                    let c = fs[j] + self.t.scale * d2.sqrt();
                    if c < best {
                        best = c;
                        at = p;
                    }
                }
            }
        }
        (best, at, evaluated)
    }
}

/// Viterbi's forward pass with the bounds, and the way back.
///
/// A candidate `b` of layer `i` can lie on an optimal path only if
/// `f(b) + rest[i] ≤ upper`; so each `b` is searched only below that limit,
/// and one that finds nothing there is discarded (`f = ∞`) and never scanned
/// again. Each candidate's step reads only the previous layer, so a layer's
/// candidates are searched in parallel, with the same result on any number
/// of threads.
fn forward(t: &Trellis, upper: f64) -> Optimum {
    let space = t.space;
    let mut stats = Stats {
        candidates: t.layers.iter().map(|l| l.rows.len() as u64).sum(),
        ..Stats::default()
    };
    let rest = rest_lower_bounds(t);
    #[cfg(target_arch = "x86_64")]
    let avx2 = std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    let avx2 = false;
    // Rounding in the limit is ~1e-16 of the cost; the margin keeps every
    // candidate within it.
    let margin = 1e-9 * (1.0 + upper.abs());
    let limit = |i: usize, u: f64| {
        let l = upper - rest[i] - u + margin;
        if l.is_nan() { f64::INFINITY } else { l }
    };
    let mut f: Vec<f64> = t.layers[0]
        .unary
        .iter()
        .map(|&u| if limit(0, u) >= 0.0 { u } else { f64::INFINITY })
        .collect();
    stats.discarded = f.iter().filter(|v| v.is_infinite()).count() as u64;
    let mut back: Vec<Vec<u32>> = vec![Vec::new()];
    let mut zero = vec![u32::MAX; space.successor.len()];
    let mut sorted = Sorted {
        order: Vec::new(),
        f: Vec::new(),
        head: Vec::new(),
    };
    for (i, w) in t.layers.windows(2).enumerate() {
        let (prev, cur) = (&w[0], &w[1]);
        stats.pairs += (prev.rows.len() * cur.rows.len()) as u64;
        sorted.fill(space, prev, &f);
        for (p, &row) in prev.rows.iter().enumerate() {
            if let Some(z) = zero.get_mut(space.successor[row as usize] as usize) {
                *z = p as u32;
            }
        }
        let join = Join {
            t,
            prev,
            f: &f,
            sorted: &sorted,
            zero: &zero,
            avx2,
        };
        let step = |(&row, &u): (&u32, &f64)| {
            let (best, at, evaluated) = join.step(row, limit(i + 1, u));
            let value = if at == u32::MAX {
                f64::INFINITY
            } else {
                best + u
            };
            (value, at, evaluated)
        };
        // Handing a small layer to the thread pool costs more than it saves.
        let found: Vec<(f64, u32, u64)> = if cur.rows.len() < PARALLEL {
            cur.rows.iter().zip(&cur.unary).map(step).collect()
        } else {
            cur.rows
                .par_iter()
                .zip(cur.unary.par_iter())
                .with_min_len(TASK)
                .map(step)
                .collect()
        };
        for &row in &prev.rows {
            if let Some(z) = zero.get_mut(space.successor[row as usize] as usize) {
                *z = u32::MAX;
            }
        }
        stats.evaluated += found.iter().map(|x| x.2).sum::<u64>();
        stats.discarded += found.iter().filter(|x| x.1 == u32::MAX).count() as u64;
        f = found.iter().map(|x| x.0).collect();
        back.push(found.iter().map(|x| x.1).collect());
    }
    let (mut k, cost) =
        f.iter().enumerate().fold(
            (0, f64::INFINITY),
            |b, (k, &c)| if c < b.1 { (k, c) } else { b },
        );
    let mut path = vec![0; t.layers.len()];
    for i in (0..t.layers.len()).rev() {
        path[i] = k;
        if i > 0 {
            k = back[i][k] as usize;
        }
    }
    Optimum { path, cost, stats }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::search::{Costs, viterbi};

    struct Plain<'a> {
        t: &'a Trellis<'a>,
        dim: usize,
        exit: &'a [f64],
        entry: &'a [f64],
    }

    impl Costs for Plain<'_> {
        fn unary(&self, i: usize, k: usize) -> f64 {
            self.t.layers[i].unary[k]
        }
        fn pair(&self, i: usize, p: usize, k: usize) -> f64 {
            let (a, b) = (self.t.layers[i - 1].rows[p], self.t.layers[i].rows[k]);
            if self.t.space.successor[a as usize] == b {
                return 0.0;
            }
            let (a, b) = (a as usize * self.dim, b as usize * self.dim);
            let d2: f64 = (0..self.dim)
                .map(|j| (self.exit[a + j] - self.entry[b + j]).powi(2))
                .sum();
            self.t.scale * d2.sqrt()
        }
    }

    /// A small deterministic generator (xorshift), so the test needs no crate.
    fn random(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    const ROWS: usize = 60;

    /// States with most of their spread along a few directions, as real ones.
    fn random_states(r: &mut impl FnMut() -> f64, dim: usize) -> Vec<f64> {
        (0..ROWS * dim)
            .map(|i| (r() - 0.5) * 8.0 / (1.0 + (i % dim) as f64))
            .collect()
    }

    fn random_layers(r: &mut impl FnMut() -> f64) -> Vec<Layer> {
        (0..12)
            .map(|_| {
                let n = 1 + (r() * 40.0) as usize;
                let mut picked: Vec<u32> = (0..n).map(|_| (r() * ROWS as f64) as u32).collect();
                picked.sort_unstable();
                picked.dedup();
                Layer {
                    unary: picked.iter().map(|_| r() * 3.0).collect(),
                    rows: picked,
                }
            })
            .collect()
    }

    #[test]
    fn equals_the_plain_viterbi_on_random_trellises() {
        let (mut head, mut all, mut discarded) = (0.0, 0.0, 0.0);
        for seed in 0..200 {
            let mut r = random(seed);
            let dim = 1 + (seed as usize % 19);
            let (mut exit, mut entry) = (random_states(&mut r, dim), random_states(&mut r, dim));
            if seed % 4 == 0 {
                // Every state twice, as in a corpus of repeated takes: ties.
                let half = ROWS / 2 * dim;
                exit.copy_within(..half, half);
                entry.copy_within(..half, half);
            }
            let successor = (0..ROWS)
                .map(|k| {
                    if k % 3 == 0 {
                        ((k * 7 + 1) % ROWS) as u32
                    } else {
                        u32::MAX
                    }
                })
                .collect();
            let space = JoinSpace::new(dim, &exit, &entry, successor);
            let t = Trellis {
                layers: random_layers(&mut r),
                space: &space,
                scale: 0.5 + r(),
            };
            let plain = Plain {
                t: &t,
                dim,
                exit: &exit,
                entry: &entry,
            };
            let all_rows: Vec<Vec<usize>> = t
                .layers
                .iter()
                .map(|l| (0..l.rows.len()).collect())
                .collect();
            let (_, want) = viterbi(&all_rows, &plain).unwrap();
            let got = optimum(&t).unwrap();
            assert!(
                (got.cost - want).abs() < 1e-9,
                "seed {seed}: {} vs {want}",
                got.cost
            );
            let again: f64 = (0..t.layers.len())
                .map(|i| {
                    let join = if i > 0 {
                        plain.pair(i, got.path[i - 1], got.path[i])
                    } else {
                        0.0
                    };
                    plain.unary(i, got.path[i]) + join
                })
                .sum();
            assert!(
                (again - got.cost).abs() < 1e-9,
                "seed {seed}: the path costs {again}"
            );
            assert!(got.stats.evaluated <= got.stats.pairs);
            head += got.stats.bounded_share();
            discarded += got.stats.discarded as f64 / got.stats.candidates as f64;
            all += 1.0;
        }
        // The bounds do decide pairs and discard candidates here (a test of
        // their use, not of speed): measured 91% and 14%.
        assert!(head / all > 0.8, "{}", head / all);
        assert!(discarded / all > 0.1, "{}", discarded / all);
    }

    #[test]
    fn principal_axes_are_orthonormal_and_lead_with_the_spread() {
        let mut r = random(7);
        let dim = 13;
        // The widest coordinates last (see random_states).
        let reversed = |v: Vec<f64>| -> Vec<f64> {
            v.chunks_exact(dim)
                .flat_map(|r| r.iter().rev().copied())
                .collect()
        };
        // And far from the origin along the narrowest: the axes are those of
        // the spread about the states' mean, not about zero.
        let off_centre = |mut v: Vec<f64>| -> Vec<f64> {
            v.chunks_exact_mut(dim).for_each(|r| r[0] += 100.0);
            v
        };
        let exit = off_centre(reversed(random_states(&mut r, dim)));
        let entry = off_centre(reversed(random_states(&mut r, dim)));
        let space = JoinSpace::new(dim, &exit, &entry, vec![u32::MAX; ROWS]);
        let width = space.width;
        let padded = |v: &[f64]| -> Vec<f64> {
            v.chunks_exact(dim)
                .flat_map(|r| {
                    r.iter()
                        .copied()
                        .chain(std::iter::repeat_n(0.0, width - dim))
                })
                .collect()
        };
        let (x0, y0) = (padded(&exit), padded(&entry));
        let axes = principal_axes(width, &x0, &y0);
        for a in 0..width {
            for b in 0..width {
                let dot: f64 = (0..width)
                    .map(|j| axes[a * width + j] * axes[b * width + j])
                    .sum();
                assert!(
                    (dot - f64::from(u8::from(a == b))).abs() < 1e-12,
                    "{a}·{b} = {dot}"
                );
            }
        }
        // The states spread most along the last coordinate.
        assert!(axes[dim - 1].abs() > 0.9, "{}", axes[dim - 1]);
        let (mut head_share, mut first_block_share) = (0.0, 0.0);
        for (a, b) in (0..ROWS).zip((0..ROWS).rev()) {
            let sq = |x: &[f64], y: &[f64]| -> f64 {
                x.iter().zip(y).map(|(x, y)| (x - y).powi(2)).sum()
            };
            let original = sq(&x0[a * width..][..width], &y0[b * width..][..width]);
            let (x, y) = (space.exit(a as u32), space.entry(b as u32));
            // The basis keeps every distance...
            assert!(
                (sq(x, y) - original).abs() <= 1e-12 * original,
                "{} vs {original}",
                sq(x, y)
            );
            // ...the first bound is the first coordinates, and never lengthens it.
            let head = sq(
                &space.head_exit[a * HEAD..][..HEAD],
                &space.head_entry[b * HEAD..][..HEAD],
            );
            assert_eq!(head, sq(&x[..HEAD], &y[..HEAD]));
            assert!(head <= original * (1.0 + 1e-12), "{head} > {original}");
            head_share += head / original;
            first_block_share += sq(&x[..BLOCK], &y[..BLOCK]) / original;
        }
        // The widest axes come first: a partial sum tells sooner than in the
        // original coordinates, whose first block holds their 8 narrowest
        // (measured: 0.955 of the distance, against 0.132).
        let first_block_share = first_block_share / ROWS as f64;
        let original_share: f64 = (0..ROWS)
            .zip((0..ROWS).rev())
            .map(|(a, b)| {
                let d = |n: usize| -> f64 {
                    (0..n)
                        .map(|j| (x0[a * width + j] - y0[b * width + j]).powi(2))
                        .sum()
                };
                d(BLOCK) / d(width)
            })
            .sum::<f64>()
            / ROWS as f64;
        eprintln!(
            "first block {first_block_share:.3} of the distance (original coordinates {original_share:.3}), head {:.3}",
            head_share / ROWS as f64
        );
        assert!(first_block_share > 0.9 && original_share < 0.2);
    }

    /// A pair that wins by 5e-11 of its join (1e-10 of its square), in the
    /// second block: the first bound's margin for rounding may loosen the
    /// bound, never tighten it; and only that pair and the first one are
    /// summed in full.
    #[test]
    fn a_near_tie_goes_to_the_cheaper_pair() {
        // Rows 0–8 the previous candidates (exit states), row 9 the current
        // one (entry state 1). Row 0 joins at 1 from f = 0 (the upper bound:
        // row 8 is not among the 8 cheapest, and the search's margin lets
        // row 0 in); row 1 at 1.5, no nearer than that best; rows 2–7 far
        // away; row 8 at 0.5 − 2.5e-11 from f = 0.5, in the second block.
        let mut exit = vec![0.0; 10];
        exit[1] = -0.5;
        exit[2..8].fill(-99.0);
        exit[8] = 0.5 + 2.5e-11;
        let mut entry = vec![0.0; 10];
        entry[9] = 1.0;
        let space = JoinSpace::new(1, &exit, &entry, vec![u32::MAX; 10]);
        let unary: Vec<f64> = (0..9)
            .map(|k| match k {
                0 => 0.0,
                8 => 0.5,
                k => 0.01 * k as f64,
            })
            .collect();
        let t = Trellis {
            layers: vec![
                Layer {
                    rows: (0..9).collect(),
                    unary,
                },
                Layer {
                    rows: vec![9],
                    unary: vec![0.0],
                },
            ],
            space: &space,
            scale: 1.0,
        };
        let best = optimum(&t).unwrap();
        assert_eq!(best.path, vec![8, 0]);
        assert!((best.cost - (1.0 - 2.5e-11)).abs() < 1e-15, "{}", best.cost);
        assert_eq!((best.stats.pairs, best.stats.evaluated), (9, 2));
        assert_eq!(best.stats.bounded_share(), 1.0 - 2.0 / 9.0);
    }

    #[test]
    fn a_join_space_is_in_place_only_when_all_its_arrays_are() {
        use crate::synth::slab::{Bytes, Le};
        use std::sync::Arc;
        // Bytes as a file's would be read, aligned: the vector is moved,
        // not copied, into them, so its allocation stays put.
        fn in_bytes<T: Le>(v: &[T]) -> Slab<T> {
            let bytes = std::mem::size_of_val(v);
            let mut raw = vec![0u8; bytes + 8];
            let at = raw.as_ptr().align_offset(8).min(8);
            let size = std::mem::size_of::<T>();
            for (b, &x) in raw[at..].chunks_exact_mut(size).zip(v) {
                x.put_le(b);
            }
            Slab::read(&Arc::new(Bytes::Owned(raw)), at..at + bytes)
        }
        let computed = JoinSpace::new(1, &[0.5, 1.5], &[0.25, 2.0], vec![1, u32::MAX]);
        assert!(!computed.in_place());
        let read = JoinSpace {
            exit: in_bytes(&computed.exit),
            entry: in_bytes(&computed.entry),
            head_exit: in_bytes(&computed.head_exit),
            head_entry: in_bytes(&computed.head_entry),
            successor: in_bytes(&computed.successor),
            ..computed.clone()
        };
        assert_eq!(read.in_place(), cfg!(target_endian = "little"));
        assert_eq!(read, computed);
        // Any one of its arrays its own, and it is not.
        for k in 0..5 {
            let mut mixed = read.clone();
            match k {
                0 => mixed.exit = computed.exit.clone(),
                1 => mixed.entry = computed.entry.clone(),
                2 => mixed.head_exit = computed.head_exit.clone(),
                3 => mixed.head_entry = computed.head_entry.clone(),
                _ => mixed.successor = computed.successor.clone(),
            }
            assert!(!mixed.in_place(), "array {k} its own");
        }
    }

    #[test]
    fn the_completion_bound_is_the_later_layers_least_own_costs() {
        let space = JoinSpace::new(1, &[0.0; 4], &[0.0; 4], vec![u32::MAX; 4]);
        let layer = |unary: Vec<f64>| Layer {
            rows: (0..unary.len() as u32).collect(),
            unary,
        };
        let t = Trellis {
            layers: vec![
                layer(vec![3.0, 1.0]),
                layer(vec![2.0, 5.0]),
                layer(vec![4.0, 7.0, 6.0]),
            ],
            space: &space,
            scale: 1.0,
        };
        assert_eq!(rest_lower_bounds(&t), vec![6.0, 4.0, 0.0]);
    }

    #[test]
    fn empty_layers_have_no_optimum() {
        let mut r = random(1);
        let (exit, entry) = (random_states(&mut r, 3), random_states(&mut r, 3));
        let space = JoinSpace::new(3, &exit, &entry, vec![u32::MAX; ROWS]);
        let mut t = Trellis {
            layers: random_layers(&mut r),
            space: &space,
            scale: 1.0,
        };
        t.layers[4].rows.clear();
        t.layers[4].unary.clear();
        assert_eq!(optimum(&t), None);
        t.layers.clear();
        assert_eq!(optimum(&t), None);
    }
}
