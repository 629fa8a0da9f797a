//! Region growing into smooth patches (PCL's criteria) and the merging of patches into objects
//! (see the steps in the [`crate::segment`] documentation).
use crate::segment::SegmentConfig;
use glam::{Vec2, Vec3};
use std::collections::{BTreeMap, VecDeque};

/// Region growing over a neighbour graph. `cos_smooth` is the cosine of the smoothness angle;
/// points with `curvature < curvature_threshold` seed further growth. Returns a patch label per
/// point (0-based, in order of creation).
pub fn grow_regions(
    normals: &[Vec3],
    curvature: &[f32],
    graph: &[Vec<usize>],
    cos_smooth: f32,
    curvature_threshold: f32,
) -> Vec<usize> {
    let n = normals.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| curvature[a].total_cmp(&curvature[b]).then(a.cmp(&b)));
    let mut label = vec![usize::MAX; n];
    let mut next = 0usize;
    let mut queue = VecDeque::new();
    for &start in &order {
        if label[start] != usize::MAX {
            continue;
        }
        label[start] = next;
        queue.clear();
        queue.push_back(start);
        while let Some(s) = queue.pop_front() {
            for &j in &graph[s] {
                if label[j] != usize::MAX || normals[s].dot(normals[j]).abs() < cos_smooth {
                    continue;
                }
                label[j] = next;
                if curvature[j] < curvature_threshold {
                    queue.push_back(j);
                }
            }
        }
        next += 1;
    }
    label
}

/// What [`merge_patches`] works on (all slices indexed by point).
pub struct MergeInput<'a> {
    /// Positions, m.
    pub points: &'a [Vec3],
    /// Consistently oriented unit normals.
    pub normals: &'a [Vec3],
    /// Heights above P_desk, m.
    pub heights: &'a [f32],
    /// Desk-frame footprints, m.
    pub footprint: &'a [Vec2],
    /// kNN graph (distance-cut).
    pub graph: &'a [Vec<usize>],
    /// Patch label per point.
    pub labels: &'a [usize],
    /// Thresholds.
    pub config: &'a SegmentConfig,
}

/// Disjoint sets over `0..n` (union by smaller root, path halving).
pub(crate) struct Dsu(pub(crate) Vec<usize>);
impl Dsu {
    /// The root of `a`'s set.
    pub(crate) fn find(&mut self, mut a: usize) -> usize {
        while self.0[a] != a {
            self.0[a] = self.0[self.0[a]];
            a = self.0[a];
        }
        a
    }
    /// Joins the sets of `a` and `b`.
    pub(crate) fn union(&mut self, a: usize, b: usize) {
        let (a, b) = (self.find(a), self.find(b));
        if a != b {
            let (lo, hi) = (a.min(b), a.max(b));
            self.0[hi] = lo;
        }
    }
}

/// Merges patches into objects; returns each object's point indices (ascending within each,
/// objects ordered by their smallest patch label).
pub fn merge_patches(input: &MergeInput<'_>) -> Vec<Vec<usize>> {
    let cfg = input.config;
    let r = input.labels.iter().copied().max().map_or(0, |m| m + 1);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); r];
    for (i, &l) in input.labels.iter().enumerate() {
        members[l].push(i);
    }
    // Per patch: lowest height, footprint centroid and 95th-percentile radius.
    let lowest: Vec<f32> = members.iter().map(|m| m.iter().map(|&i| input.heights[i]).fold(f32::INFINITY, f32::min)).collect();
    let circles = patch_circles(&members, input.footprint);
    let links = patch_links(input);
    let tol = 0.5 * cfg.max_neighbour_distance;
    let contained = |inner: usize, outer: usize| {
        let (c, rad) = circles[outer];
        let inside = members[inner].iter().filter(|&&i| input.footprint[i].distance(c) <= rad + tol).count();
        inside as f32 >= 0.9 * members[inner].len() as f32
    };
    let strong = |p: usize| lowest[p] <= cfg.contact_height && members[p].len() >= cfg.min_patch_points;
    let mut dsu = Dsu((0..r).collect());
    // Patches that both stand on the desk: merge across convex or nested boundaries.
    for (&(a, b), &(count, convex)) in &links {
        if count >= cfg.min_links && strong(a) && strong(b) && (2 * convex >= count || contained(a, b) || contained(b, a)) {
            dsu.union(a, b);
        }
    }
    absorb_weak_groups(&mut dsu, &links, &members, &lowest, cfg);
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (p, m) in members.iter().enumerate() {
        groups.entry(dsu.find(p)).or_default().extend_from_slice(m);
    }
    groups
        .into_values()
        .map(|mut v| {
            v.sort_unstable();
            v
        })
        .collect()
}

/// Per patch: its footprint centroid and 95th-percentile radius about it.
fn patch_circles(members: &[Vec<usize>], footprint: &[Vec2]) -> Vec<(Vec2, f32)> {
    members
        .iter()
        .map(|m| {
            let c = m.iter().map(|&i| footprint[i]).sum::<Vec2>() / m.len().max(1) as f32;
            let mut d: Vec<f32> = m.iter().map(|&i| footprint[i].distance(c)).collect();
            d.sort_by(f32::total_cmp);
            (c, d.get(((d.len() as f32 * 0.95) as usize).min(d.len().saturating_sub(1))).copied().unwrap_or(0.0))
        })
        .collect()
}

/// Links between patches (graph edges across their boundary), by (lower, higher) label: (count,
/// convex count).
fn patch_links(input: &MergeInput<'_>) -> BTreeMap<(usize, usize), (usize, usize)> {
    let cos_flat = 10f32.to_radians().cos();
    let mut links: BTreeMap<(usize, usize), (usize, usize)> = BTreeMap::new();
    for (i, nb) in input.graph.iter().enumerate() {
        for &j in nb {
            let (a, b) = (input.labels[i], input.labels[j]);
            if a == b {
                continue;
            }
            let (ni, nj) = (input.normals[i], input.normals[j]);
            let convex = ni.dot(nj) >= cos_flat || (ni - nj).dot(input.points[i] - input.points[j]) > 0.0;
            let e = links.entry((a.min(b), a.max(b))).or_default();
            e.0 += 1;
            e.1 += convex as usize;
        }
    }
    links
}

/// Weak groups (not touching the desk, or tiny) join the neighbour sharing most links, pass after
/// pass until nothing changes (at most 64 passes).
fn absorb_weak_groups(
    dsu: &mut Dsu,
    links: &BTreeMap<(usize, usize), (usize, usize)>,
    members: &[Vec<usize>],
    lowest: &[f32],
    cfg: &SegmentConfig,
) {
    let r = members.len();
    for _pass in 0..64 {
        let mut size = vec![0usize; r];
        let mut low = vec![f32::INFINITY; r];
        for p in 0..r {
            let g = dsu.find(p);
            size[g] += members[p].len();
            low[g] = low[g].min(lowest[p]);
        }
        let mut group_links: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        for (&(a, b), &(count, _)) in links {
            let (ga, gb) = (dsu.find(a), dsu.find(b));
            if ga != gb {
                *group_links.entry((ga, gb)).or_default() += count;
                *group_links.entry((gb, ga)).or_default() += count;
            }
        }
        let is_strong = |g: usize| low[g] <= cfg.contact_height && size[g] >= cfg.min_patch_points;
        // Best neighbour per weak group: strong neighbours first, then most links.
        let mut best: BTreeMap<usize, (bool, usize, usize)> = BTreeMap::new();
        for (&(g, h), &count) in &group_links {
            if is_strong(g) {
                continue;
            }
            let key = (is_strong(h), count, usize::MAX - h);
            let e = best.entry(g).or_insert((false, 0, 0));
            if key > *e {
                *e = key;
            }
        }
        if best.is_empty() {
            break;
        }
        let mut changed = false;
        for (g, (_, _, h)) in best {
            let h = usize::MAX - h;
            if dsu.find(g) != dsu.find(h) {
                dsu.union(g, h);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn region_growing_splits_two_perpendicular_planes_at_the_crease() {
        // An L: floor z = 0 for x in [0, 0.1], wall x = 0 for z in (0, 0.1]; sharp 90° crease.
        let mut pts = Vec::new();
        let mut normals = Vec::new();
        for i in 0..20 {
            for j in 0..10 {
                pts.push(Vec3::new(0.005 * (i + 1) as f32, 0.005 * j as f32, 0.0));
                normals.push(Vec3::Z);
                pts.push(Vec3::new(0.0, 0.005 * j as f32, 0.005 * (i + 1) as f32));
                normals.push(Vec3::X);
            }
        }
        let index = crate::cloud::NeighbourIndex::build(&pts).unwrap();
        let graph = crate::cloud::knn_graph(&index, &pts, 8, Some(0.012));
        let curv = vec![0.0; pts.len()];
        let labels = grow_regions(&normals, &curv, &graph, 25f32.to_radians().cos(), 0.05);
        assert_eq!(labels.iter().max(), Some(&1));
        for (k, &l) in labels.iter().enumerate() {
            assert_eq!(l, labels[k % 2], "point {k}");
        }
        assert_ne!(labels[0], labels[1]);
        // With a 95° smoothness angle the crease is crossed: one region.
        let labels = grow_regions(&normals, &curv, &graph, 95f32.to_radians().cos(), 0.05);
        assert!(labels.iter().all(|&l| l == 0));
    }
}
