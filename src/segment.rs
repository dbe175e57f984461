//! Data-driven face segmentation in the spirit of Joshi et al. \[JTDP03\]
//! (Section 4.2.1): markers are grouped by how alike they move.
//!
//! For two markers with displacement trajectories `d_i(t)` (from their mean,
//! over all frames of normalised takes), the motion distance is
//! `1 − Σ_t d_i·d_j / sqrt(Σ_t |d_i|² · Σ_t |d_j|²)`. Neighbours on the face
//! surface (edges of the viewer's triangulation of the rest face, or of the
//! takes' mean face where the layout has no rest positions) closer than the threshold
//! (0.3, as the paper sets it) are joined; the connected groups are the
//! segments — contiguous, as a physically motivated segmentation should be.
//! Agreement with the layout's regions is reported as the Rand index and purity.

use crate::corpus::Corpus;
use crate::error::Result;
use crate::layout::{MarkerLayout, Role};
use crate::metric::takes::fold_chunked;
use crate::metric::train::mean_face;
use crate::take::Take;
use crate::view::mesh::{layout_mesh, triangulate};
use petgraph::unionfind::UnionFind;
use rayon::prelude::*;
use serde::Serialize;
use std::borrow::Borrow;
use std::collections::BTreeMap;

#[derive(Debug, Clone, Serialize)]
pub struct FaceSegment {
    pub markers: Vec<String>,
    /// The layout region most of its markers belong to, and their share.
    pub majority_region: String,
    pub purity: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Segmentation {
    pub threshold: f64,
    pub segments: Vec<FaceSegment>,
    /// Share of marker pairs on which segments and layout regions agree (same/different).
    pub rand_index: f64,
    /// Share of markers in their segment's majority region.
    pub purity: f64,
}

/// One edge's sums for its vector correlation: `Σ d_i·d_j`, `Σ |d_i|²`, `Σ |d_j|²`.
type Products = [f64; 3];

/// Adds `take`'s frames to the sums of markers `i` and `j` (`means`: the
/// mean positions the displacements are taken from).
fn add_products(sums: &mut Products, take: &Take, means: &[[f64; 3]], i: usize, j: usize) {
    for f in 0..take.n_frames() {
        let (p, q) = (take.point(f, i), take.point(f, j));
        let di = [0, 1, 2].map(|k| p[k] - means[i][k]);
        let dj = [0, 1, 2].map(|k| q[k] - means[j][k]);
        sums[0] += (0..3).map(|k| di[k] * dj[k]).sum::<f64>();
        sums[1] += (0..3).map(|k| di[k] * di[k]).sum::<f64>();
        sums[2] += (0..3).map(|k| dj[k] * dj[k]).sum::<f64>();
    }
}

/// Vector correlation of two markers' displacement trajectories.
fn correlation([dot, ni, nj]: Products) -> f64 {
    if ni > 0.0 && nj > 0.0 {
        dot / (ni * nj).sqrt()
    } else {
        0.0
    }
}

/// [`segment`] of a corpus's takes, normalised as training normalises them
/// onto the reference actor's face.
pub fn segment_corpus(corpus: &Corpus, threshold: f64) -> Result<Segmentation> {
    let data = crate::metric::train::prepare(corpus, None)?;
    let layout = corpus.layout()?;
    let all: Vec<usize> = (0..data.takes.len()).collect();
    let normalised = crate::metric::train::Normalised::new(&layout, &data, &all)?;
    segment(&layout, &all, |i| normalised.take(i), threshold)
}

/// Segments the face markers (layout order) of the normalised takes
/// `items`, as `read` gives them: a chunk of takes in memory at a time, in
/// two passes (the mean face, then each neighbouring pair's sums).
pub fn segment<T: Borrow<Take> + Send + Sync>(
    layout: &MarkerLayout,
    items: &[usize],
    read: impl Fn(usize) -> Result<T> + Sync,
    threshold: f64,
) -> Result<Segmentation> {
    let m = layout.len();
    let means = mean_face(layout, items, &read)?.unwrap_or_else(|| vec![[0.0; 3]; m]);
    let mut uf = UnionFind::<usize>::new(m);
    // The layout's surface, or (a layout without rest positions) the takes' mean face's.
    let triangles = match layout_mesh(layout) {
        Some(mesh) => mesh.triangles.clone(),
        None => {
            let face = layout.face_markers();
            let pts: Vec<[f64; 3]> = face.iter().map(|&j| means[j]).collect();
            triangulate(&face, &pts, &layout.holes, &|i| i).triangles
        }
    };
    let mut edges: Vec<(usize, usize)> = triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .collect();
    edges
        .iter_mut()
        .for_each(|e| *e = (e.0.min(e.1), e.0.max(e.1)));
    edges.sort_unstable();
    edges.dedup();
    // Each edge's sums run over the takes in order, whatever the chunks.
    let mut sums = vec![[0.0; 3]; edges.len()];
    fold_chunked(items, &read, |takes| {
        sums.par_iter_mut().zip(&edges).for_each(|(s, &(i, j))| {
            takes
                .iter()
                .for_each(|t| add_products(s, t.borrow(), &means, i, j))
        });
        Ok(())
    })?;
    for (&(i, j), &s) in edges.iter().zip(&sums) {
        if 1.0 - correlation(s) < threshold {
            uf.union(i, j);
        }
    }
    let face: Vec<usize> = (0..m)
        .filter(|&j| layout.markers[j].role == Role::Face)
        .collect();
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for &j in &face {
        groups.entry(uf.find(j)).or_default().push(j);
    }
    let region = |j: usize| {
        layout.markers[j]
            .region
            .as_ref()
            .map_or("none", |r| r.name())
    };
    let segments: Vec<FaceSegment> = groups
        .values()
        .map(|g| {
            let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
            g.iter()
                .for_each(|&j| *counts.entry(region(j)).or_default() += 1);
            let (best, count) = counts
                .iter()
                .max_by_key(|(_, c)| **c)
                .map(|(r, c)| (*r, *c))
                .expect("non-empty");
            FaceSegment {
                markers: g.iter().map(|&j| layout.markers[j].name.clone()).collect(),
                majority_region: best.to_string(),
                purity: count as f64 / g.len() as f64,
            }
        })
        .collect();
    let (mut agree, mut pairs) = (0usize, 0usize);
    for (a, &i) in face.iter().enumerate() {
        for &j in &face[a + 1..] {
            agree += ((uf.find(i) == uf.find(j)) == (region(i) == region(j))) as usize;
            pairs += 1;
        }
    }
    let pure: f64 = segments
        .iter()
        .map(|s| s.purity * s.markers.len() as f64)
        .sum();
    Ok(Segmentation {
        threshold,
        rand_index: agree as f64 / pairs.max(1) as f64,
        purity: pure / face.len().max(1) as f64,
        segments,
    })
}

#[cfg(test)]
mod tests {
    use super::correlation;

    #[test]
    fn zero_sums_give_zero_correlation() {
        // Not NaN (a marker that never moves): a threshold above 1 joins it.
        assert_eq!(correlation([0.0, 0.0, 4.0]), 0.0);
        assert_eq!(correlation([0.0, 4.0, 0.0]), 0.0);
        assert_eq!(correlation([-6.0, 4.0, 9.0]), -1.0);
        assert_eq!(correlation([3.0, 4.0, 9.0]), 0.5);
    }
}
