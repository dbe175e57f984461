//! The face surface drawn by the viewer: a Delaunay triangulation of the face
//! markers, computed once per layout from its rest face, without the
//! triangles that would close the mouth or the eyes or bridge far-apart markers.

use crate::layout::{MarkerLayout, Role};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Triangles over marker indices (layout order).
#[derive(Debug, Clone, PartialEq)]
pub struct FaceMesh {
    pub triangles: Vec<[usize; 3]>,
}

/// The mesh of a layout with rest positions, triangulated on first use.
pub fn layout_mesh(layout: &MarkerLayout) -> Option<Arc<FaceMesh>> {
    static CACHE: OnceLock<Mutex<HashMap<String, Arc<FaceMesh>>>> = OnceLock::new();
    let face: Vec<usize> = (0..layout.len())
        .filter(|&i| layout.markers[i].role == Role::Face)
        .collect();
    let rest: Option<Vec<[f64; 3]>> = face.iter().map(|&i| layout.markers[i].rest).collect();
    let rest = rest?;
    let cache = CACHE.get_or_init(Default::default);
    let mut map = cache.lock().unwrap_or_else(|e| e.into_inner());
    // Keyed by the rest face too: imported and inferred layouts may share a name.
    let key = format!(
        "{}:{:016x}",
        layout.name,
        xxhash_rust::xxh3::xxh3_64(format!("{rest:?}{:?}", layout.holes).as_bytes())
    );
    let mesh = map
        .entry(key)
        .or_insert_with(|| Arc::new(triangulate(&face, &rest, &layout.holes, &|i| i)));
    Some(mesh.clone())
}

/// Triangulates points `pts` (of markers `ids`) seen from the front (x, y),
/// dropping triangles inside `holes` (loops of marker ids) and with an edge
/// longer than 3.5 times the median edge.
pub fn triangulate(
    ids: &[usize],
    pts: &[[f64; 3]],
    holes: &[Vec<usize>],
    hole_point: &dyn Fn(usize) -> usize,
) -> FaceMesh {
    let flat: Vec<delaunator::Point> = pts
        .iter()
        .map(|p| delaunator::Point { x: p[0], y: p[1] })
        .collect();
    let tri = delaunator::triangulate(&flat);
    let pos: HashMap<usize, usize> = ids.iter().enumerate().map(|(k, &i)| (i, k)).collect();
    let polygons: Vec<Vec<[f64; 2]>> = holes
        .iter()
        .filter_map(|h| {
            h.iter()
                .map(|&i| pos.get(&hole_point(i)).map(|&k| [pts[k][0], pts[k][1]]))
                .collect()
        })
        .collect();
    let len = |a: usize, b: usize| {
        ((flat[a].x - flat[b].x).powi(2) + (flat[a].y - flat[b].y).powi(2)).sqrt()
    };
    let mut edges: Vec<f64> = tri
        .triangles
        .chunks(3)
        .flat_map(|t| [len(t[0], t[1]), len(t[1], t[2]), len(t[2], t[0])])
        .collect();
    edges.sort_by(f64::total_cmp);
    let limit = 3.5 * edges.get(edges.len() / 2).copied().unwrap_or(f64::INFINITY);
    let triangles = tri
        .triangles
        .chunks(3)
        .filter(|t| len(t[0], t[1]) <= limit && len(t[1], t[2]) <= limit && len(t[2], t[0]) <= limit)
        .filter(|t| {
            let c = [(flat[t[0]].x + flat[t[1]].x + flat[t[2]].x) / 3.0, (flat[t[0]].y + flat[t[1]].y + flat[t[2]].y) / 3.0];
            // An edge joining two rim markers that are not neighbours on the rim
            // is a chord: the triangle spans the opening.
            let chord = |a: usize, b: usize| {
                holes.iter().any(|h| {
                    let at = |k: usize| h.iter().position(|&i| hole_point(i) == ids[k]);
                    matches!((at(a), at(b)), (Some(x), Some(y)) if (x + h.len() - y) % h.len() > 1 && (y + h.len() - x) % h.len() > 1)
                })
            };
            let spans = chord(t[0], t[1]) || chord(t[1], t[2]) || chord(t[2], t[0]);
            !spans && !polygons.iter().any(|poly| inside(c, poly))
        })
        .map(|t| [ids[t[0]], ids[t[1]], ids[t[2]]])
        .collect();
    FaceMesh { triangles }
}

/// Even–odd point-in-polygon test.
fn inside(p: [f64; 2], poly: &[[f64; 2]]) -> bool {
    let mut odd = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + n - 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            odd = !odd;
        }
    }
    odd
}
