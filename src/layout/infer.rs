//! A starting layout for an unknown marker set: rest positions from a take's
//! first frames, regions proposed by the data-driven segmentation
//! ([`crate::segment`], Section 4.2.1), marker names kept. The result is a
//! `facepem-layout` file for the user to edit (to set each marker's region
//! to the paper's six by hand, or to name the lip markers).
//!
//! ```
//! use facepem::layout::infer::{InferSpec, infer};
//! use facepem::sample::{SampleSpec, sample_take};
//! // A take whose jaw moves: the jaw's markers move apart from the brow's.
//! let take = sample_take(&SampleSpec { dropouts: 0, ..SampleSpec::default() }).take;
//! let head = ["HEAD_FRONT", "HEAD_TOP", "HEAD_R", "HEAD_L"].map(String::from).to_vec();
//! let neck = ["NECK_L", "NECK_R", "NECK_FRONT", "NECK_LOW"].map(String::from).to_vec();
//! let layout = infer(&take, &InferSpec { head, neck, ..InferSpec::default() }).unwrap();
//! let region = |m: &str| layout.markers[layout.index_of(m).unwrap()].region.clone();
//! assert_ne!(region("MENTON"), region("FH_HI1"));
//! assert!(layout.regions().len() >= 2);
//! ```

use super::{Marker, MarkerLayout, Region, Role};
use crate::error::{Error, Result};
use crate::take::Take;

/// What to infer from.
#[derive(Debug, Clone)]
pub struct InferSpec {
    pub name: String,
    /// Markers rigid with the skull (three or more, or none).
    pub head: Vec<String>,
    /// Markers on the neck.
    pub neck: Vec<String>,
    /// Motion distance that joins neighbouring markers (the paper: 0.3).
    pub threshold: f64,
    /// Segments smaller than this join their nearest neighbour's region.
    pub min_region: usize,
}

impl Default for InferSpec {
    fn default() -> Self {
        InferSpec {
            name: "inferred".into(),
            head: Vec::new(),
            neck: Vec::new(),
            threshold: 0.3,
            min_region: 3,
        }
    }
}

/// Seconds of the take's start whose mean is the rest face.
const REST_S: f64 = 0.5;

/// Infers a layout from `take`: regions `region1`, `region2`, … from the top
/// of the face (largest y) down.
pub fn infer(take: &Take, spec: &InferSpec) -> Result<MarkerLayout> {
    if !(spec.threshold > 0.0 && spec.threshold < 2.0) {
        return Err(Error::setting(
            "threshold",
            format!("must be between 0 and 2, got {}", spec.threshold),
        ));
    }
    for n in spec.head.iter().chain(&spec.neck) {
        if take.marker_index(n).is_none() {
            return Err(Error::invalid(format!(
                "the take has no marker '{n}' (its markers: {})",
                super::abbreviate(
                    &take.labels().iter().map(|s| s.as_str()).collect::<Vec<_>>(),
                    8
                )
            )));
        }
    }
    let n = ((REST_S * take.fps()).round() as usize).clamp(1, take.n_frames().max(1));
    let all: Vec<usize> = (0..take.n_markers()).collect();
    let start = take.slice_frames(0..n.min(take.n_frames()));
    let rest = crate::preprocess::mean_positions(&[&start], &all)
        .or_else(|| crate::preprocess::mean_positions(&[take], &all))
        .ok_or_else(|| Error::invalid("a marker is never present in the take"))?;
    let role = |name: &str| {
        if spec.head.iter().any(|h| h == name) {
            Role::Head
        } else if spec.neck.iter().any(|h| h == name) {
            Role::Neck
        } else {
            Role::Face
        }
    };
    let markers: Vec<Marker> = take
        .labels()
        .iter()
        .zip(&rest)
        .map(|(name, r)| Marker {
            name: name.clone(),
            role: role(name),
            region: (role(name) == Role::Face).then(|| Region::new("face")),
            rest: Some(*r),
        })
        .collect();
    let provisional = MarkerLayout::new(
        spec.name.clone(),
        String::new(),
        markers.clone(),
        &spec.head,
    )
    .map_err(Error::invalid)?;
    let stable = crate::metric::stabilise_take(take, &provisional, "the take")?;
    let seg = crate::segment::segment(&provisional, &[0], |_| Ok(&stable), spec.threshold)?;
    let mut groups: Vec<Vec<usize>> = seg
        .segments
        .iter()
        .map(|s| {
            s.markers
                .iter()
                .filter_map(|m| provisional.index_of(m))
                .collect()
        })
        .collect();
    merge_small(&mut groups, &rest, spec.min_region.max(1));
    // Top of the face first.
    let centre_y = |g: &Vec<usize>| g.iter().map(|&j| rest[j][1]).sum::<f64>() / g.len() as f64;
    groups.sort_by(|a, b| centre_y(b).total_cmp(&centre_y(a)));
    let mut markers = markers;
    for (k, g) in groups.iter().enumerate() {
        for &j in g {
            markers[j].region = Some(Region::new(format!("region{}", k + 1)));
        }
    }
    let description = format!(
        "Inferred from a take by `facepem layout infer` ({} regions from the motion segmentation at threshold {}); edit the regions, and add lips and holes, by hand",
        groups.len(),
        spec.threshold
    );
    MarkerLayout::new(spec.name.clone(), description, markers, &spec.head).map_err(Error::invalid)
}

/// Joins every group smaller than `min` to the group of the nearest marker
/// (at rest) outside it, smallest groups first, until none is small or one is left.
fn merge_small(groups: &mut Vec<Vec<usize>>, rest: &[[f64; 3]], min: usize) {
    let dist = |a: usize, b: usize| {
        (0..3)
            .map(|k| (rest[a][k] - rest[b][k]).powi(2))
            .sum::<f64>()
    };
    while groups.len() > 1 {
        let Some(small) = (0..groups.len())
            .filter(|&g| groups[g].len() < min)
            .min_by_key(|&g| groups[g].len())
        else {
            break;
        };
        let group = groups.remove(small);
        let target = (0..groups.len())
            .min_by(|&a, &b| {
                let d = |g: usize| {
                    group
                        .iter()
                        .flat_map(|&i| groups[g].iter().map(move |&j| (i, j)))
                        .map(|(i, j)| dist(i, j))
                        .fold(f64::INFINITY, f64::min)
                };
                d(a).total_cmp(&d(b))
            })
            .expect("another group");
        groups[target].extend(group);
        groups[target].sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::merge_small;

    fn at_x(xs: &[f64]) -> Vec<[f64; 3]> {
        xs.iter().map(|&x| [x, 1.0, 1.0]).collect()
    }

    #[test]
    fn a_small_group_joins_the_group_of_its_nearest_marker() {
        // Marker 0 (x = 10) is 7 from group A's nearest (x = 3), 10 from B's (x = 20).
        let rest = at_x(&[10.0, 1.0, 2.0, 3.0, 20.0, 21.0, 22.0]);
        let mut groups = vec![vec![0], vec![1, 2, 3], vec![4, 5, 6]];
        merge_small(&mut groups, &rest, 3);
        assert_eq!(groups, [vec![0, 1, 2, 3], vec![4, 5, 6]]);
    }

    #[test]
    fn groups_of_the_minimum_size_and_a_last_small_group_stay() {
        let rest = at_x(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        let mut groups = vec![vec![0, 1, 2], vec![3, 4, 5]];
        merge_small(&mut groups, &rest, 3);
        assert_eq!(groups, [vec![0, 1, 2], vec![3, 4, 5]]);
        let mut one = vec![vec![0, 1]];
        merge_small(&mut one, &rest, 3);
        assert_eq!(one, [vec![0, 1]]);
        // Smallest first: the single marker joins before the pair is looked at.
        let mut groups = vec![vec![0, 1], vec![2], vec![3, 4, 5]];
        merge_small(&mut groups, &rest, 3);
        assert_eq!(groups, [vec![0, 1, 2], vec![3, 4, 5]]);
    }
}
