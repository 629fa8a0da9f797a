//! Scene segmentation, as in the paper: the desk plane P_desk by RANSAC ([`plane`]), desk
//! removal, region growing over the kNN graph ([`region`]), then filtering of the clusters by
//! their contact with P_desk and their size.
//!
//! # Steps
//! 1. P_desk is fitted; points within `plane.threshold` of it are the desk, points below it
//!    (height < −threshold) and above `max_height` are dropped.
//!    Points up to `base_height` (NeRF haze over the desk) wait for step 5.
//! 2. The rest get PCA normals (oriented by MST propagation, roots facing up) and surface
//!    variation, and the kNN graph cut at `max_neighbour_distance`.
//! 3. Region growing as PCL's `RegionGrowing`: seeds in order of increasing curvature; a
//!    neighbour joins when the angle between its normal and the current seed's is below
//!    `smoothness_deg` (unsigned); it becomes a seed itself when its curvature is below
//!    `curvature_threshold`. This yields smooth surface patches.
//! 4. Patches are merged into objects over the patch adjacency graph (patches with at least
//!    `min_links` kNN edges between them). A patch *touches* P_desk when its lowest point is
//!    below `contact_height`. A patch that does not touch P_desk (a handle, a rim, a box lid,
//!    a cup's inside) or that is tiny joins the neighbour it shares most edges with. Two patches
//!    that both touch P_desk are one object when the footprint of one lies within the other's
//!    (a cup's inner and outer wall) or when their shared boundary is convex (a box's faces,
//!    LCCP's criterion with the oriented normals); otherwise they stay apart: two objects
//!    touching each other, split where the surface turns concave.
//! 5. The waiting base points join the object of the nearest grown point within [`BASE_REACH`]
//!    in the footprint (normals are then estimated again over all kept points); an object that
//!    hangs (nothing of it reaches down to `base_height`: a mug's handle) joins the object it
//!    touches; an object with a wall ring (a vertical wall's annulus in the footprint,
//!    [`crate::circle::fit_wall_ring`]) loses its points more than `max_protrusion` out of it
//!    (a skirt of NeRF fog that the growth joined to it); objects with concentric footprints of
//!    similar size are one (a noisy cloud splits a glass into its walls), and so are two whose
//!    one's base stands within the other's wall ring (a mug split into the side with its handle
//!    and the rest); points of one object inside another's footprint ring go to that one (a
//!    floater that bridges two glasses carries part of one's wall into the other's region).
//! 6. Objects that do not touch P_desk or have fewer than `min_segment_points` points (noise)
//!    are dropped and reported, except that an object whose footprint lies over desk the cloud
//!    does not show (at most `max_desk_under` of its footprint's interior [`SHADOW_CELL`] cells
//!    hold desk points) stands on the desk in its own occlusion shadow: a box or can seen only from
//!    above by a top-down camera. A floater in front of desk the cloud does show (NeRF fog) is
//!    still dropped.
pub mod plane;
pub mod region;

pub use plane::{DeskPlane, PlaneConfig, fit_desk_plane};

use crate::cloud::{NeighbourIndex, NormalOrientation, PointCloud, estimate_normals, knn_graph, local_pca};
use crate::error::{PipelineError, Result};
use glam::Vec2;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::time::Instant;

/// Parameters of the segmentation (lengths in m, angles in degrees).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentConfig {
    /// The desk plane fit.
    pub plane: PlaneConfig,
    /// Points higher than this above P_desk are ignored, m (default 0.5).
    pub max_height: f32,
    /// Neighbours for normals and the region-growing graph (default 16).
    pub k: usize,
    /// Distance criterion: graph edges longer than this are cut, m (default 0.01).
    pub max_neighbour_distance: f32,
    /// Smoothness criterion: largest angle between neighbouring normals in a patch, degrees
    /// (default 30).
    pub smoothness_deg: f32,
    /// Curvature criterion: points with a larger surface variation do not seed growth
    /// (default 0.2; thin glass walls under noise have a surface variation near 0.1 at the
    /// default `k`, so a tighter threshold shatters them into patches).
    pub curvature_threshold: f32,
    /// Patches smaller than this join their most connected neighbour (default 30).
    pub min_patch_points: usize,
    /// kNN edges two patches must share to count as adjacent (default 3).
    pub min_links: usize,
    /// A patch or object touches P_desk when its lowest point is below this height, m
    /// (default 0.025; above `base_height`).
    pub contact_height: f32,
    /// Points between the desk band and this height above P_desk, m, take no part in the
    /// normals' graph and region growing (default 0.015; 0: off): a NeRF's haze over the desk
    /// (1–5 cm thick after a few thousand CPU steps) joins every object through these bases.
    /// Afterwards each such point joins the object of the nearest grown point within
    /// [`BASE_REACH`] of it in the footprint (the object's base under its walls), or stays
    /// unassigned; the contact test sees the joined points.
    pub base_height: f32,
    /// Objects with fewer points are dropped as noise (default 150).
    pub min_segment_points: usize,
    /// An object that does not touch P_desk is kept when at most this share of its
    /// footprint's cells hold desk points (its shadow hides the desk; default 0.2).
    pub max_desk_under: f32,
    /// The farthest a part of an object reaches out of its wall ring in the footprint, m
    /// (default 0.045): a mug's handle (20–30 mm and a 4.5–6 mm tube on the sampled mugs; real
    /// mugs' handles reach 20–40 mm). Points of an object farther out of its wall are a skirt of
    /// haze around it, and are cut off (step 5 of the [`crate::segment`] documentation).
    pub max_protrusion: f32,
}

/// How far (in the desk plane, m) a base point below `base_height` may lie from an object's grown
/// points to join it: within the pose stage's protrusion margin (6 mm), so that the haze around
/// a base does not read as a handle.
pub const BASE_REACH: f32 = 0.005;

/// Cell size of the footprint grid that decides whether the desk under an object is observed, m.
pub const SHADOW_CELL: f32 = 0.01;

impl Default for SegmentConfig {
    fn default() -> Self {
        SegmentConfig {
            plane: PlaneConfig::default(),
            max_height: 0.5,
            k: 16,
            max_neighbour_distance: 0.01,
            smoothness_deg: 30.0,
            curvature_threshold: 0.2,
            min_patch_points: 30,
            min_links: 3,
            contact_height: 0.025,
            base_height: 0.015,
            min_segment_points: 150,
            max_desk_under: 0.2,
            max_protrusion: 0.045,
        }
    }
}

/// Simple shape features of a segment (desk frame, m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShapeFeatures {
    /// Number of points.
    pub points: usize,
    /// Lowest and highest height above P_desk, m.
    pub height_range: [f32; 2],
    /// Centroid of the footprint, desk frame, m.
    pub footprint_centroid: Vec2,
    /// Footprint's principal axes' standard deviations (major, minor), m.
    pub footprint_spread: [f32; 2],
    /// Direction of the footprint's major axis, radians from the desk frame's x axis, in
    /// (−π/2, π/2].
    pub footprint_major_angle: f32,
    /// Largest distance of a footprint point from the centroid, m.
    pub footprint_radius: f32,
    /// Mean surface variation of the points (0 for planar patches).
    pub mean_curvature: f32,
}

/// One segmented object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Segment {
    /// Index of the segment in the scene (0-based, by decreasing point count).
    pub id: usize,
    /// Indices of the segment's points in the input cloud, ascending.
    #[serde(skip)]
    pub indices: Vec<usize>,
    /// The points (cloud frame, m) with estimated normals and any input colours.
    #[serde(skip)]
    pub cloud: PointCloud,
    /// The points' footprints on P_desk: desk-frame `(x, y)`, m (same order as `cloud`).
    #[serde(skip)]
    pub footprint: Vec<Vec2>,
    /// The points' heights above P_desk, m (same order as `cloud`).
    #[serde(skip)]
    pub heights: Vec<f32>,
    /// Shape features.
    pub features: ShapeFeatures,
}

/// Why a cluster was not kept as an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DropReason {
    /// It does not reach down to P_desk (a floater).
    NoDeskContact,
    /// Too few points (noise).
    TooSmall,
}

/// A cluster that was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DroppedCluster {
    /// Points in it.
    pub points: usize,
    /// Its lowest height above P_desk, m.
    pub lowest: f32,
    /// Why it was dropped.
    pub reason: DropReason,
}

/// The segmentation of a scene cloud.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Segmentation {
    /// The desk plane (cloud frame).
    pub plane: DeskPlane,
    /// Objects, by decreasing point count.
    pub segments: Vec<Segment>,
    /// Indices of the desk's points in the input cloud.
    #[serde(skip)]
    pub desk_indices: Vec<usize>,
    /// Points of the input that were neither desk nor part of a kept object.
    pub unassigned_points: usize,
    /// Clusters dropped by the filter.
    pub dropped: Vec<DroppedCluster>,
    /// Wall-clock time of each step, s (reported only; nothing depends on it).
    pub timings: StageTimings,
}

/// Wall-clock seconds spent in each segmentation step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// RANSAC and refinement of P_desk, s.
    pub plane: f64,
    /// PCA normals and their orientation, s.
    pub normals: f64,
    /// kd-tree and kNN graph, s.
    pub graph: f64,
    /// Region growing, s.
    pub regions: f64,
    /// Patch merging, filtering and the segments' features, s.
    pub merge: f64,
}

/// Segments a scene cloud (any frame, m) into the desk plane and objects standing on it. Fails
/// on an empty cloud, a non-finite point, or a cloud without a plane; a desk with nothing on it
/// gives a segmentation with no segments.
pub fn segment_scene(cloud: &PointCloud, config: &SegmentConfig) -> Result<Segmentation> {
    check_input(cloud, config)?;
    let mut timings = StageTimings::default();
    let mut clock = Instant::now();
    let mut lap = || {
        let s = clock.elapsed().as_secs_f64();
        clock = Instant::now();
        s
    };
    let plane = fit_desk_plane(&cloud.points, &config.plane)?;
    timings.plane = lap();
    let (desk_indices, candidates) = split_by_height(cloud, &plane, config);
    let mut out = Segmentation { plane, segments: Vec::new(), desk_indices, unassigned_points: 0, dropped: Vec::new(), timings };
    if candidates.len() < 3.max(config.k / 2) {
        out.unassigned_points = cloud.len() - out.desk_indices.len();
        out.timings.merge = lap();
        return Ok(out);
    }
    // Bases (between the desk band and `base_height`) join after the growth.
    let (candidates, bases): (Vec<usize>, Vec<usize>) =
        candidates.into_iter().partition(|&i| plane.height(cloud.points[i]) > config.base_height);
    if candidates.len() < 3.max(config.k / 2) {
        out.unassigned_points = cloud.len() - out.desk_indices.len();
        out.timings.merge = lap();
        return Ok(out);
    }
    let mut sub = cloud.select(&candidates);
    let curvature = estimate_normals(&mut sub, config.k, NormalOrientation::Propagate { up: plane.normal })?;
    out.timings.normals = lap();
    let index = NeighbourIndex::build(&sub.points)?;
    let graph = knn_graph(&index, &sub.points, config.k, Some(config.max_neighbour_distance));
    let grown = Grown::new(candidates, sub, curvature, &plane);
    out.timings.graph = lap();
    let labels = region::grow_regions(
        &grown.cloud.normals,
        &grown.curvature,
        &graph,
        config.smoothness_deg.to_radians().cos(),
        config.curvature_threshold,
    );
    out.timings.regions = lap();
    let mut objects = region::merge_patches(&region::MergeInput {
        points: &grown.cloud.points,
        normals: &grown.cloud.normals,
        heights: &grown.heights,
        footprint: &grown.footprint,
        graph: &graph,
        labels: &labels,
        config,
    });
    let n_grown = grown.indices.len();
    let grown = if bases.is_empty() { grown } else { join_bases(cloud, &plane, config, &bases, &grown, &mut objects)? };
    attach_hanging_parts(&mut objects, &graph, &grown.heights, n_grown, config.base_height, config.min_links);
    trim_skirts(&mut objects, &grown.footprint, &grown.heights, config.max_protrusion);
    merge_concentric(&mut objects, &grown.footprint, &grown.heights, config.contact_height);
    reclaim_walls(&mut objects, &grown.footprint);
    let desk_cells: HashSet<(i64, i64)> =
        out.desk_indices.iter().map(|&i| shadow_cell(out.plane.footprint(cloud.points[i]))).collect();
    let kept = filter_objects(objects, &grown, &desk_cells, config, &mut out.dropped);
    out.segments = build_segments(kept, &grown, cloud);
    let assigned: usize = out.segments.iter().map(|s| s.indices.len()).sum();
    out.unassigned_points = cloud.len() - out.desk_indices.len() - assigned;
    out.timings.merge = lap();
    Ok(out)
}

/// Fails on an empty cloud, a non-finite point, or a `base_height` outside `[0, contact_height)`.
fn check_input(cloud: &PointCloud, config: &SegmentConfig) -> Result<()> {
    if cloud.is_empty() {
        return Err(PipelineError::EmptyCloud { what: "segment".into() });
    }
    if let Some(i) = cloud.points.iter().position(|p| !p.is_finite()) {
        return Err(PipelineError::invalid(format!("cloud point {i}"), format!("non-finite coordinate {:?}", cloud.points[i])));
    }
    if !(config.base_height >= 0.0 && config.base_height < config.contact_height) {
        return Err(PipelineError::invalid(
            "segment.base_height",
            format!("{} m: must be at least 0 and below contact_height ({} m)", config.base_height, config.contact_height),
        ));
    }
    Ok(())
}

/// The indices of the desk's points (within the plane threshold) and of the candidates (above it,
/// up to `max_height`); points below the desk band and above `max_height` are in neither.
fn split_by_height(cloud: &PointCloud, plane: &DeskPlane, config: &SegmentConfig) -> (Vec<usize>, Vec<usize>) {
    let t = config.plane.threshold;
    let mut desk_indices = Vec::new();
    let mut candidates = Vec::new();
    for (i, p) in cloud.points.iter().enumerate() {
        let h = plane.height(*p);
        if h.abs() <= t {
            desk_indices.push(i);
        } else if h > t && h <= config.max_height {
            candidates.push(i);
        }
    }
    (desk_indices, candidates)
}

/// The points the objects are made of: their input indices, the cloud of them with normals, their
/// surface variation, heights above P_desk and footprints (desk frame, m).
struct Grown {
    indices: Vec<usize>,
    cloud: PointCloud,
    curvature: Vec<f32>,
    heights: Vec<f32>,
    footprint: Vec<Vec2>,
}

impl Grown {
    /// Adds the heights and footprints of `cloud`'s points over `plane`.
    fn new(indices: Vec<usize>, cloud: PointCloud, curvature: Vec<f32>, plane: &DeskPlane) -> Grown {
        let heights: Vec<f32> = cloud.points.iter().map(|p| plane.height(*p)).collect();
        let footprint: Vec<Vec2> = cloud.points.iter().map(|p| plane.footprint(*p)).collect();
        Grown { indices, cloud, curvature, heights, footprint }
    }
}

/// The desk-frame cell of [`SHADOW_CELL`] that a footprint point lies in.
fn shadow_cell(f: Vec2) -> (i64, i64) {
    ((f.x / SHADOW_CELL).floor() as i64, (f.y / SHADOW_CELL).floor() as i64)
}

/// A base joins the object of the nearest grown point within BASE_REACH in the footprint (under a
/// wall, not the haze around it); normals are then estimated over all kept points, which are
/// returned (the joined bases after the grown points, in `objects` too).
fn join_bases(
    cloud: &PointCloud,
    plane: &DeskPlane,
    config: &SegmentConfig,
    bases: &[usize],
    grown: &Grown,
    objects: &mut [Vec<usize>],
) -> Result<Grown> {
    let footprint = &grown.footprint;
    // Grown points by footprint cell of BASE_REACH.
    let key = |f: Vec2| ((f.x / BASE_REACH).floor() as i64, (f.y / BASE_REACH).floor() as i64);
    let mut cells: std::collections::HashMap<(i64, i64), Vec<(Vec2, usize)>> = std::collections::HashMap::new();
    for (o, members) in objects.iter().enumerate() {
        for &i in members {
            cells.entry(key(footprint[i])).or_default().push((footprint[i], o));
        }
    }
    let joined: Vec<(usize, usize)> = bases
        .iter()
        .filter_map(|&i| {
            let f = plane.footprint(cloud.points[i]);
            let (x, y) = key(f);
            let near = (-1..=1)
                .flat_map(|dy| (-1..=1).map(move |dx| (x + dx, y + dy)))
                .filter_map(|c| cells.get(&c))
                .flatten()
                .map(|(g, o)| (g.distance_squared(f), *o))
                .filter(|(d2, _)| *d2 <= BASE_REACH * BASE_REACH)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            near.map(|(_, o)| (i, o))
        })
        .collect();
    let candidates = &grown.indices;
    let mut all = candidates.clone();
    all.extend(joined.iter().map(|&(i, _)| i));
    let mut cloud_all = cloud.select(&all);
    let curvature = estimate_normals(&mut cloud_all, config.k, NormalOrientation::Propagate { up: plane.normal })?;
    for (k, &(_, o)) in joined.iter().enumerate() {
        objects[o].push(candidates.len() + k);
    }
    Ok(Grown::new(all, cloud_all, curvature, plane))
}

/// How far above `base_height` the lowest grown point of an object must lie for it to hang
/// ([`attach_hanging_parts`]), m.
const HANG_GAP: f32 = 0.005;

/// Joins each object that hangs, its lowest grown point (`heights`, m above P_desk, of the first
/// `n_grown` points: the grown ones) more than [`HANG_GAP`] above `base_height`, to the object it
/// shares most kNN edges with (`graph`, over the grown points; at least `min_links`), when that
/// one does not hang and has at least twice its points. A wall that stands on the desk runs on
/// down through `base_height`. A mug's handle is a patch of its own (its join with the wall is
/// concave) whose lowest point may lie under `contact_height` (seed 2 of the default preset:
/// 24 mm) and which may take a few base points from the wall under it by footprint (seed 4), so
/// it stood as an object or was dropped as floating; but it hangs from the body. An object seen
/// only from above (a lid) has no neighbour within the graph's reach: objects stand a layout
/// clearance apart.
fn attach_hanging_parts(
    objects: &mut Vec<Vec<usize>>,
    graph: &[Vec<usize>],
    heights: &[f32],
    n_grown: usize,
    base_height: f32,
    min_links: usize,
) {
    let mut label = vec![usize::MAX; n_grown];
    for (o, members) in objects.iter().enumerate() {
        for &i in members.iter().filter(|&&i| i < n_grown) {
            label[i] = o;
        }
    }
    let hangs: Vec<bool> = objects
        .iter()
        .map(|m| m.iter().filter(|&&i| i < n_grown).map(|&i| heights[i]).fold(f32::INFINITY, f32::min) > base_height + HANG_GAP)
        .collect();
    let mut target: Vec<Option<usize>> = vec![None; objects.len()];
    for (o, members) in objects.iter().enumerate().filter(|(o, _)| hangs[*o]) {
        let mut links: std::collections::BTreeMap<usize, usize> = std::collections::BTreeMap::new();
        for &i in members.iter().filter(|&&i| i < n_grown) {
            for &j in &graph[i] {
                let l = label[j];
                if l != usize::MAX && l != o {
                    *links.entry(l).or_default() += 1;
                }
            }
        }
        target[o] = links
            .into_iter()
            .filter(|&(l, count)| count >= min_links && !hangs[l] && objects[l].len() >= 2 * members.len())
            .max_by_key(|&(l, count)| (count, std::cmp::Reverse(l)))
            .map(|(l, _)| l);
    }
    for (o, t) in target.into_iter().enumerate() {
        if let Some(t) = t {
            let moved = std::mem::take(&mut objects[o]);
            objects[t].extend(moved);
        }
    }
    objects.retain(|m| !m.is_empty());
}

/// Keeps the objects that touch P_desk (or stand over desk the cloud does not show) and have
/// enough points; the others go to `dropped` with their reason.
fn filter_objects(
    objects: Vec<Vec<usize>>,
    grown: &Grown,
    desk_cells: &HashSet<(i64, i64)>,
    config: &SegmentConfig,
    dropped: &mut Vec<DroppedCluster>,
) -> Vec<Vec<usize>> {
    let (footprint, heights) = (&grown.footprint, &grown.heights);
    // Whether the desk under a cluster's footprint is hidden: judged on the footprint's interior
    // cells (all four neighbours in the footprint too), since its edge cells also cover the desk
    // beside it; on all of its cells when it has no interior.
    let over_hidden_desk = |members: &[usize]| {
        let cells: HashSet<(i64, i64)> = members.iter().map(|&i| shadow_cell(footprint[i])).collect();
        let interior: Vec<&(i64, i64)> = cells
            .iter()
            .filter(|(x, y)| [(x - 1, *y), (x + 1, *y), (*x, y - 1), (*x, y + 1)].iter().all(|c| cells.contains(c)))
            .collect();
        let judged: Vec<&(i64, i64)> = if interior.is_empty() { cells.iter().collect() } else { interior };
        let seen = judged.iter().filter(|c| desk_cells.contains(c)).count();
        seen as f32 <= config.max_desk_under * judged.len() as f32
    };
    let mut kept: Vec<Vec<usize>> = Vec::new();
    for members in objects {
        let lowest = members.iter().map(|&i| heights[i]).fold(f32::INFINITY, f32::min);
        let reason = if lowest > config.contact_height && !over_hidden_desk(&members) {
            Some(DropReason::NoDeskContact)
        } else if members.len() < config.min_segment_points {
            Some(DropReason::TooSmall)
        } else {
            None
        };
        match reason {
            Some(reason) => dropped.push(DroppedCluster { points: members.len(), lowest, reason }),
            None => kept.push(members),
        }
    }
    kept
}

/// The segments of the kept objects, by decreasing point count, with their clouds and features.
fn build_segments(mut kept: Vec<Vec<usize>>, grown: &Grown, cloud: &PointCloud) -> Vec<Segment> {
    kept.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    let mut segments = Vec::with_capacity(kept.len());
    for (id, mut members) in kept.into_iter().enumerate() {
        members.sort_unstable();
        let indices: Vec<usize> = members.iter().map(|&i| grown.indices[i]).collect();
        let mut seg_cloud = grown.cloud.select(&members);
        if !cloud.has_colors() {
            seg_cloud.colors.clear();
        }
        let fp: Vec<Vec2> = members.iter().map(|&i| grown.footprint[i]).collect();
        let hs: Vec<f32> = members.iter().map(|&i| grown.heights[i]).collect();
        let mean_curvature = members.iter().map(|&i| grown.curvature[i]).sum::<f32>() / members.len() as f32;
        let features = shape_features(&fp, &hs, mean_curvature);
        segments.push(Segment { id, indices, cloud: seg_cloud, footprint: fp, heights: hs, features });
    }
    segments
}

/// Sectors of the footprint rings that [`merge_concentric`] and [`reclaim_walls`] fit.
const RING_SECTORS: usize = 90;

/// The footprint ring of an object's points (desk frame, m) when it is a clean ring: at least 20
/// points, 3/4 of [`RING_SECTORS`] sectors kept, RMS at most 10 % of its radius; with the reach
/// of its wall, its radius plus 3 RMS (at least 6 mm).
fn clean_ring(members: &[usize], footprint: &[Vec2]) -> Option<(crate::circle::Circle, f32)> {
    if members.len() < 20 {
        return None;
    }
    let points: Vec<Vec2> = members.iter().map(|&i| footprint[i]).collect();
    let ring = crate::circle::fit_footprint_ring(&points, RING_SECTORS, 0.9)?;
    let clean = ring.inliers * 4 >= RING_SECTORS * 3 && ring.rms <= 0.1 * ring.radius;
    clean.then(|| (ring, ring.radius + (3.0 * ring.rms).max(0.006)))
}

/// Gives each object with a clean footprint ring back the points of other objects that lie
/// within its wall's reach and outside their own ring's ([`clean_ring`]; `footprint` is indexed
/// by the objects' members, desk frame, m). A floater that joins two glasses carries part of one
/// glass's wall into the other's region; the wall lies on the first glass's ring. Objects stand
/// at least a layout clearance (15 mm) apart, more than a ring's reach, so a true neighbour's
/// wall or a mug's handle is never within it. A point inside several rings goes to the one it
/// lies deepest in (distance over radius); an object keeps its points when more than half of
/// them would go (then the ring, not the points, is in doubt). Rings are fitted once, before
/// any point moves.
fn reclaim_walls(objects: &mut [Vec<usize>], footprint: &[Vec2]) {
    let rings: Vec<Option<(crate::circle::Circle, f32)>> = objects.iter().map(|m| clean_ring(m, footprint)).collect();
    let mut moves: Vec<(usize, Vec<(usize, usize)>)> = Vec::new();
    for (b, members) in objects.iter().enumerate() {
        let inside = |ring: &Option<(crate::circle::Circle, f32)>, p: Vec2| {
            ring.as_ref().and_then(|(c, reach)| (p.distance(c.centre) <= *reach).then(|| p.distance(c.centre) / c.radius))
        };
        let leaving: Vec<(usize, usize)> = members
            .iter()
            .enumerate()
            .filter(|&(_, &i)| inside(&rings[b], footprint[i]).is_none())
            .filter_map(|(k, &i)| {
                (0..objects.len())
                    .filter(|&a| a != b)
                    .filter_map(|a| inside(&rings[a], footprint[i]).map(|depth| (a, depth)))
                    .min_by(|x, y| x.1.total_cmp(&y.1))
                    .map(|(a, _)| (k, a))
            })
            .collect();
        if !leaving.is_empty() && 2 * leaving.len() <= members.len() {
            moves.push((b, leaving));
        }
    }
    for (b, leaving) in moves {
        let taken: HashSet<usize> = leaving.iter().map(|&(k, _)| k).collect();
        for &(k, a) in &leaving {
            let point = objects[b][k];
            objects[a].push(point);
        }
        let kept: Vec<usize> = objects[b].iter().enumerate().filter(|(k, _)| !taken.contains(k)).map(|(_, &i)| i).collect();
        objects[b] = kept;
    }
}

/// The wall ring of an object's points ([`crate::circle::fit_wall_ring`] of their footprints and
/// heights).
fn wall_ring(members: &[usize], footprint: &[Vec2], heights: &[f32]) -> Option<crate::circle::Circle> {
    let points: Vec<Vec2> = members.iter().map(|&i| footprint[i]).collect();
    let hs: Vec<f32> = members.iter().map(|&i| heights[i]).collect();
    crate::circle::fit_wall_ring(&points, &hs)
}

/// Cuts the skirts of haze off the objects (`footprint` and `heights` are indexed by the objects'
/// members, desk frame, m): where an object has a wall ring ([`crate::circle::fit_wall_ring`]),
/// its points more than `max_protrusion` beyond the wall leave it. Nothing of a glass, a cup or a can stands that far
/// out of its wall (a mug's handle reaches 20–35 mm), but a NeRF's fog at the edge of the scene,
/// 1–8 cm high, spreads 10 cm and more over the desk and the region growing joins it to the
/// object it surrounds. Objects without a wall ring (a box) keep their points. Returns the
/// number of points cut.
fn trim_skirts(objects: &mut [Vec<usize>], footprint: &[Vec2], heights: &[f32], max_protrusion: f32) -> usize {
    let mut cut = 0;
    for members in objects.iter_mut() {
        let Some(ring) = wall_ring(members, footprint, heights) else { continue };
        let before = members.len();
        members.retain(|&i| footprint[i].distance(ring.centre) <= ring.radius + max_protrusion);
        cut += before - members.len();
    }
    cut
}

/// Merges objects that must be one (two objects cannot stand in one place; a noisy cloud splits
/// a glass into its walls or halves), by any of three tests on their footprints (desk frame, m;
/// `footprint` and `heights` are indexed by the objects' members):
/// - concentric: the centroid of one lies within half the smaller footprint radius of the
///   other's and the radii differ by at most 2×;
/// - one ring: the union is a clean ring ([`clean_ring`]: the pose stage's ring fit keeps at
///   least 3/4 of the sectors with an RMS of at most 10 % of its radius), and at least 80 % of
///   each object's points lie within its wall's reach. Two halves of a glass's wall, each an arc
///   of the same circle, pass; two neighbours make a waisted contour,
///   and a blob of haze beside an object lies outside its ring. Objects of under 20 points are
///   left to the concentric test (the size filter drops them later). On the default scene's
///   NeRF cloud (def18) the halves of the cylindrical cup fit one ring at 7-10 % and every pair
///   of neighbours at 13 % or worse (or fails the sector or inside tests);
/// - one base: at least 80 % of one object's base (its points up to `contact_height`, 20 at
///   least) stands within the other's wall ([`crate::circle::fit_wall_ring`], its radius plus
///   [`BASE_REACH`]).
///   A NeRF's mug wall can split between the side that carries the handle and the rest, each
///   standing on the desk; the first's base is a stretch of the second's wall (seed 2 of the
///   default preset), while a neighbour stands a layout clearance (15 mm) away.
fn merge_concentric(objects: &mut Vec<Vec<usize>>, footprint: &[Vec2], heights: &[f32], contact_height: f32) {
    let circle = |members: &[usize]| {
        let c = members.iter().map(|&i| footprint[i]).sum::<Vec2>() / members.len().max(1) as f32;
        (c, members.iter().map(|&i| footprint[i].distance(c)).fold(0.0, f32::max))
    };
    let one_ring = |a: &[usize], b: &[usize]| {
        let union: Vec<usize> = a.iter().chain(b).copied().collect();
        let Some((ring, reach)) = clean_ring(&union, footprint) else { return false };
        let inside =
            |m: &[usize]| m.iter().filter(|&&i| footprint[i].distance(ring.centre) <= reach).count() as f32 / m.len() as f32;
        inside(a) >= 0.8 && inside(b) >= 0.8
    };
    let base_within = |base_of: &[usize], wall: &Option<crate::circle::Circle>| {
        let Some(w) = wall else { return false };
        let base: Vec<Vec2> = base_of.iter().filter(|&&i| heights[i] <= contact_height).map(|&i| footprint[i]).collect();
        base.len() >= 20
            && base.iter().filter(|f| f.distance(w.centre) <= w.radius + BASE_REACH).count() as f32 >= 0.8 * base.len() as f32
    };
    let mut walls: Vec<Option<crate::circle::Circle>> = objects.iter().map(|m| wall_ring(m, footprint, heights)).collect();
    loop {
        let circles: Vec<(Vec2, f32)> = objects.iter().map(|m| circle(m)).collect();
        let pair = (0..objects.len()).flat_map(|a| (a + 1..objects.len()).map(move |b| (a, b))).find(|&(a, b)| {
            let ((ca, ra), (cb, rb)) = (circles[a], circles[b]);
            let d = ca.distance(cb);
            (d < 0.5 * ra.min(rb) && ra.max(rb) <= 2.0 * ra.min(rb))
                || (d < ra + rb && objects[a].len().min(objects[b].len()) >= 20 && one_ring(&objects[a], &objects[b]))
                || (d < ra + rb && (base_within(&objects[b], &walls[a]) || base_within(&objects[a], &walls[b])))
        });
        let Some((a, b)) = pair else { break };
        let moved = objects.swap_remove(b);
        walls.swap_remove(b);
        objects[a].extend(moved);
        walls[a] = wall_ring(&objects[a], footprint, heights);
    }
}

/// Shape features of a footprint and heights (desk frame, m).
pub fn shape_features(footprint: &[Vec2], heights: &[f32], mean_curvature: f32) -> ShapeFeatures {
    let n = footprint.len().max(1) as f32;
    let c = footprint.iter().copied().sum::<Vec2>() / n;
    let pca = local_pca(footprint.iter().map(|q| (*q - c).extend(0.0)));
    let (spread, angle) = match pca {
        Some(p) => {
            let major = p.axes[2];
            let mut a = major.y.atan2(major.x);
            if a > std::f32::consts::FRAC_PI_2 {
                a -= std::f32::consts::PI;
            } else if a <= -std::f32::consts::FRAC_PI_2 {
                a += std::f32::consts::PI;
            }
            ([p.eigenvalues[2].sqrt(), p.eigenvalues[1].sqrt()], a)
        }
        None => ([0.0; 2], 0.0),
    };
    ShapeFeatures {
        points: footprint.len(),
        height_range: [
            heights.iter().copied().fold(f32::INFINITY, f32::min),
            heights.iter().copied().fold(f32::NEG_INFINITY, f32::max),
        ],
        footprint_centroid: c,
        footprint_spread: spread,
        footprint_major_angle: angle,
        footprint_radius: footprint.iter().map(|q| q.distance(c)).fold(0.0, f32::max),
        mean_curvature,
    }
}

/// A synthetic-cloud label for IoU checks: the index of the segment holding each input point,
/// or `None` (desk, dropped, unassigned).
pub fn point_labels(seg: &Segmentation, points: usize) -> Vec<Option<usize>> {
    let mut labels = vec![None; points];
    for s in &seg.segments {
        for &i in &s.indices {
            if let Some(l) = labels.get_mut(i) {
                *l = Some(s.id);
            }
        }
    }
    labels
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::TAU;

    /// `n` points on a circle of radius `r` about `c`, scattered radially by up to ±`noise` m,
    /// between the angles `from` and `to` (radians).
    fn arc(c: Vec2, r: f32, from: f32, to: f32, n: usize, noise: f32, seed: u64) -> Vec<Vec2> {
        (0..n)
            .map(|i| {
                let a = from + (to - from) * (i as f32 + 0.5) / n as f32;
                let dr = noise * (2.0 * scenes::rng::uniform(seed, &[i as u64]) - 1.0);
                c + (r + dr) * Vec2::from_angle(a)
            })
            .collect()
    }

    #[test]
    fn a_hanging_part_joins_the_larger_object_it_touches() {
        // Points 0..10, heights in m; base height 15 mm. Object 0: a wall down to 15.5 mm
        // (0..5); 1: a handle from 24 mm up, linked to it by 3 edges (5..7); 2: a lid at 80 mm
        // alone (7); 3: a neighbour standing on the desk (8..10), linked to the wall by 3 edges.
        let heights = [0.0155, 0.03, 0.05, 0.07, 0.09, 0.024, 0.05, 0.08, 0.016, 0.04];
        let mut graph = vec![Vec::new(); 10];
        for (i, j) in [(5, 0), (5, 1), (6, 2), (8, 3), (9, 3), (8, 4)] {
            graph[i].push(j);
            graph[j].push(i);
        }
        let objects = vec![vec![0, 1, 2, 3, 4], vec![5, 6], vec![7], vec![8, 9]];
        let mut joined = objects.clone();
        attach_hanging_parts(&mut joined, &graph, &heights, 10, 0.015, 3);
        assert_eq!(joined, vec![vec![0, 1, 2, 3, 4, 5, 6], vec![7], vec![8, 9]]);
        // Two links are too few; a handle that reaches down to the base band stands.
        let mut few = objects.clone();
        attach_hanging_parts(&mut few, &graph, &heights, 10, 0.015, 4);
        assert_eq!(few, objects);
        let mut low = objects.clone();
        attach_hanging_parts(&mut low, &graph, &[0.0155, 0.03, 0.05, 0.07, 0.09, 0.018, 0.05, 0.08, 0.016, 0.04], 10, 0.015, 3);
        assert_eq!(low, objects);
    }

    #[test]
    fn a_glass_gets_back_the_wall_its_neighbour_grew_over_and_a_handle_stays() {
        // Glass A (r 35 mm at x = −50 mm): its wall facing B (±35° about +x) grew into B's
        // region over a floater. Mug B (r 30 mm at x = +45 mm, so 15 mm between the walls) has
        // a handle on its far side (+x, out to 50 mm from its centre).
        let (ca, cb) = (Vec2::new(-0.05, 0.0), Vec2::new(0.045, 0.0));
        let wall = 35f32.to_radians();
        let a_own = arc(ca, 0.035, wall, TAU - wall, 400, 0.002, 1);
        let a_stolen = arc(ca, 0.035, -wall, wall, 80, 0.002, 2);
        let b_own = arc(cb, 0.03, 0.0, TAU, 400, 0.002, 3);
        let handle: Vec<Vec2> = (0..40).map(|i| cb + Vec2::new(0.032 + 0.0005 * i as f32, 0.0)).collect();
        let mut footprint = a_own.clone();
        let n_a = footprint.len();
        footprint.extend(&a_stolen);
        let n_stolen = footprint.len();
        footprint.extend(&b_own);
        footprint.extend(&handle);
        let mut objects = vec![(0..n_a).collect::<Vec<usize>>(), (n_a..footprint.len()).collect()];
        reclaim_walls(&mut objects, &footprint);
        let mut a = objects[0].clone();
        a.sort_unstable();
        assert_eq!(a, (0..n_stolen).collect::<Vec<_>>(), "A holds its whole wall and nothing of B");
        assert_eq!(objects[1].len(), footprint.len() - n_stolen, "B keeps its ring and its handle");
        // Without A's ring clean (a third of its sectors), nothing moves.
        let few: Vec<usize> = (0..n_a / 3).collect();
        let mut objects = vec![few.clone(), (n_a..footprint.len()).collect()];
        reclaim_walls(&mut objects, &footprint);
        assert_eq!(objects[0], few);
    }

    /// `n` heights uniform in [`lo`, `hi`) m (random numbers of `seed`).
    fn heights_between(lo: f32, hi: f32, n: usize, seed: u64) -> Vec<f32> {
        (0..n as u64).map(|i| lo + (hi - lo) * scenes::rng::uniform(seed, &[i])).collect()
    }

    /// `n` points between the radii `r0` and `r1` about `c` and the angles `from` and `to`
    /// (random numbers of `seed`).
    fn sector_points(c: Vec2, r0: f32, r1: f32, from: f32, to: f32, n: usize, seed: u64) -> Vec<Vec2> {
        let u = |i: u64, d: u64| scenes::rng::uniform(seed, &[i, d]);
        (0..n as u64).map(|i| c + Vec2::from_angle(from + (to - from) * u(i, 0)) * (r0 + (r1 - r0) * u(i, 1))).collect()
    }

    #[test]
    fn a_skirt_of_haze_is_cut_off_a_glass_and_its_handle_stays() {
        // A mug: a wall of radius 35 mm (0–100 mm high), a handle at +x reaching 10–28 mm out of
        // it (30–70 mm high), and a sheet of haze 0–60 mm high on its −x side from the wall out
        // to 120 mm, three times the wall's points. A box (a filled top, no wall) stands apart.
        let c = Vec2::new(0.05, 0.02);
        let mut footprint = arc(c, 0.035, 0.0, TAU, 600, 0.002, 1);
        let mut heights = heights_between(0.0, 0.1, 600, 2);
        footprint.extend(sector_points(c, 0.045, 0.063, -0.15, 0.15, 80, 3));
        heights.extend(heights_between(0.03, 0.07, 80, 4));
        let haze_from = footprint.len();
        footprint.extend(sector_points(c, 0.036, 0.12, 0.6 * TAU / 2.0, 1.4 * TAU / 2.0, 1800, 5));
        heights.extend(heights_between(0.0, 0.06, 1800, 6));
        let n_mug = footprint.len();
        let u = |i: u64, d: u64| scenes::rng::uniform(7, &[i, d]);
        footprint.extend((0..900).map(|i| Vec2::new(-0.2, -0.1) + 0.05 * Vec2::new(u(i, 0), u(i, 1))));
        heights.extend(heights_between(0.079, 0.081, 900, 8));
        let mut objects = vec![(0..n_mug).collect::<Vec<usize>>(), (n_mug..footprint.len()).collect()];
        let far = (haze_from..n_mug).filter(|&i| footprint[i].distance(c) > 0.035 + 0.045).count();
        let cut = trim_skirts(&mut objects, &footprint, &heights, 0.045);
        assert!((cut as i64 - far as i64).abs() <= far as i64 / 20, "cut {cut} of the {far} haze points beyond 45 mm");
        assert!((0..haze_from).all(|i| objects[0].contains(&i)), "the wall and the handle stay");
        assert!(objects[0].iter().all(|&i| footprint[i].distance(c) <= 0.035 + 0.045 + 0.002));
        assert_eq!(objects[1].len(), 900, "the box keeps its points");
    }

    #[test]
    fn a_stretch_of_wall_with_the_handle_joins_the_rest_of_its_mug_and_a_neighbour_stays_apart() {
        // A mug (wall radius 35 mm, 0–100 mm high) split as a NeRF's is: the 300° of wall
        // without the handle, and the 60° that carries it with the handle (both standing on the
        // desk). A cup stands 15 mm from the mug's wall.
        let (ca, cb) = (Vec2::ZERO, Vec2::new(0.035 + 0.015 + 0.03, 0.0));
        let mut footprint = arc(ca, 0.035, TAU / 12.0, TAU - TAU / 12.0, 500, 0.002, 1);
        let mut heights = heights_between(0.0, 0.1, 500, 2);
        let stretch_from = footprint.len();
        footprint.extend(arc(ca, 0.035, -TAU / 12.0, TAU / 12.0, 100, 0.002, 3));
        heights.extend(heights_between(0.0, 0.1, 100, 4));
        footprint.extend(sector_points(ca, 0.045, 0.063, -0.15, 0.15, 80, 5));
        heights.extend(heights_between(0.03, 0.07, 80, 6));
        let cup_from = footprint.len();
        footprint.extend(arc(cb, 0.03, 0.0, TAU, 500, 0.002, 7));
        heights.extend(heights_between(0.0, 0.09, 500, 8));
        let parts = vec![
            (0..stretch_from).collect::<Vec<usize>>(),
            (stretch_from..cup_from).collect(),
            (cup_from..footprint.len()).collect(),
        ];
        let mut objects = parts.clone();
        merge_concentric(&mut objects, &footprint, &heights, 0.025);
        assert_eq!(objects.len(), 2, "{:?}", objects.iter().map(|o| o.len()).collect::<Vec<_>>());
        assert_eq!(objects[0].len(), cup_from, "the mug is one");
        assert_eq!(objects[1], parts[2], "the cup stays apart");
    }
}
