//! Where the truth meets the predictions, and nowhere else: the attribution of cloud points to
//! the true objects, the `match` stage (segments renamed to the instance ids of the objects they
//! cover), pose errors, the grasps the twin executes, and the evaluation of one method. The
//! pipeline stages never see the truth.
use crate::grasp_eval::GraspEval;
use crate::layout::{ATTRIBUTION_M, DESK_BAND_M, MATCH_IOU};
use crate::metrics;
use crate::results::{Execution, GraspFigures, MethodResult, ObjectResult, PoseError, SegmentMatch};
use anyhow::{Context, bail};
use glam::Vec3;
use pipeline::PointCloud;
use pipeline::cloud::read_ply;
use pipeline::pose::ObjectPose;
use pipeline::segmentation::{PoseEstimate, SegmentEntry, SegmentIds, SegmentationFile};
use pipeline::stage_file::StageFile;
use scenes::ResolvedScene;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// The true surfaces of the objects without their desk-contact band (scene order, world, m).
pub fn reference_surfaces(scene: &ResolvedScene) -> Vec<Vec<Vec3>> {
    crate::truth::object_surfaces(scene, scene.seed)
        .into_iter()
        .map(|(points, _)| points.into_iter().filter(|p| p.z > DESK_BAND_M).collect())
        .collect()
}

/// Object index (scene order) of each point, or None (desk band, background, floaters).
pub fn attribute(points: &[Vec3], surfaces: &[Vec<Vec3>]) -> anyhow::Result<Vec<Option<usize>>> {
    let mut labels = metrics::label_points(points, surfaces, ATTRIBUTION_M)?;
    for (l, p) in labels.iter_mut().zip(points) {
        if p.z <= DESK_BAND_M {
            *l = None;
        }
    }
    Ok(labels)
}

/// What the `match` stage writes beside the renamed segmentation.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct MatchFile {
    /// Per object (scene order): the matched segment, its pose error, whether it was completed.
    pub objects: Vec<(Option<SegmentMatch>, Option<PoseError>, bool)>,
    /// Segments matched to no object.
    pub spurious: usize,
}

/// The `k` grasps of each object the twin executes (objects in id order): those whose approach
/// has a world z component of at most `approach_max_z` and, with an arm, that the arm's own
/// kinematics reach (an IK plan for approach, grasp and lift; the robot knows this without the
/// truth), in the grasp file's order, which is the grasp stage's rank within each object (its
/// scores saturate, so they are not re-sorted).
pub fn executable_top_k(
    mut grasps: Vec<twin::Grasp>,
    k: usize,
    approach_max_z: f64,
    arm: Option<&twin::ArmKinematics>,
) -> Vec<twin::Grasp> {
    grasps.retain(|g| g.frame_f64().0.x_axis.z <= approach_max_z && arm.is_none_or(|a| a.reaches(g)));
    grasps.sort_by_key(|g| g.object_id);
    let mut out: Vec<twin::Grasp> = Vec::new();
    for g in grasps {
        if out.iter().filter(|x| x.object_id == g.object_id).count() < k {
            out.push(g);
        }
    }
    out
}

/// Matches the segments of `seg_dir` (subsets of `segmented`) to the true objects by IoU with
/// the truth's attribution of the cloud points, writes the matched ones into `out` as a
/// segmentation folder whose ids are the objects' instance ids (completed objects' surfaces in
/// place of their partial segments), and measures their pose errors.
pub fn match_segments(
    scene: &ResolvedScene,
    segmented: &PointCloud,
    surfaces: &[Vec<Vec3>],
    seg_dir: &Path,
    completed: &HashMap<usize, PathBuf>,
    out: &Path,
) -> anyhow::Result<MatchFile> {
    let seg = SegmentationFile::read_from(seg_dir)?;
    if seg.ids != SegmentIds::Discovery || seg.input_points != segmented.len() {
        bail!(
            "{}: not the segmentation of this {}-point cloud ({:?} ids over {} points)",
            SegmentationFile::path_in(seg_dir).display(),
            segmented.len(),
            seg.ids,
            seg.input_points
        );
    }
    let (segment_of_object, spurious) = assign_segments(scene, segmented, surfaces, &seg)?;
    let mut objects = Vec::new();
    let mut listed = Vec::new();
    let mut poses = Vec::new();
    for (oi, o) in scene.objects.iter().enumerate() {
        let Some((si, iou)) = segment_of_object[oi] else {
            objects.push((None, None, false));
            continue;
        };
        let s = &seg.segments[si];
        let done = completed.get(&s.id);
        let ply = seg_dir.join(&s.ply);
        let name = format!("objects/object_{:02}.ply", o.id);
        std::fs::create_dir_all(out.join("objects"))?;
        let source = done.unwrap_or(&ply);
        std::fs::copy(source, out.join(&name)).with_context(|| format!("copying {}", source.display()))?;
        let points = if done.is_some() { read_ply(source)?.len() } else { s.points };
        listed.push(SegmentEntry {
            id: o.id as usize,
            ply: name,
            points,
            indices: s.indices.clone(),
            features: s.features,
            source_segment: Some(s.id),
            completed: done.is_some(),
        });
        let pose = seg.pose_of(s.id);
        if let Some(p) = pose {
            poses.push(PoseEstimate::Estimated(ObjectPose { segment: o.id as usize, ..p.clone() }));
        }
        objects.push((
            Some(SegmentMatch { segment_id: s.id as u64, points: s.indices.len(), iou }),
            pose.map(|p| pose_error(o, p)),
            done.is_some(),
        ));
    }
    let file = SegmentationFile {
        ids: SegmentIds::Instance,
        note: Some(
            "segments of the method renamed to the instance ids of the true objects they match (bench `match` stage); unmatched segments are left out".into(),
        ),
        segments: listed,
        poses,
        dropped: Vec::new(),
        unassigned_points: 0,
        timings_s: None,
        config: None,
        ..seg
    };
    file.write_to(out)?;
    Ok(MatchFile { objects, spurious })
}

/// A segment (index into a segmentation's `segments`) and its IoU with an object.
type SegmentAndIou = (usize, f64);

/// Per object (scene order), the segment (index into `seg.segments`) matched to it and their IoU,
/// greedily by decreasing IoU (at least [`MATCH_IOU`]); and the number of segments left unmatched.
fn assign_segments(
    scene: &ResolvedScene,
    segmented: &PointCloud,
    surfaces: &[Vec<Vec3>],
    seg: &SegmentationFile,
) -> anyhow::Result<(Vec<Option<SegmentAndIou>>, usize)> {
    let labels = attribute(&segmented.points, surfaces)?;
    let truth_sets: Vec<Vec<usize>> = (0..scene.objects.len())
        .map(|i| labels.iter().enumerate().filter(|(_, l)| **l == Some(i)).map(|(j, _)| j).collect())
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (si, s) in seg.segments.iter().enumerate() {
        for (oi, t) in truth_sets.iter().enumerate() {
            let iou = metrics::iou(&s.indices, t);
            if iou >= MATCH_IOU {
                pairs.push((iou, si, oi));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut object_of_segment = vec![None; seg.segments.len()];
    let mut segment_of_object = vec![None; scene.objects.len()];
    for (iou, si, oi) in pairs {
        if object_of_segment[si].is_none() && segment_of_object[oi].is_none() {
            object_of_segment[si] = Some(oi);
            segment_of_object[oi] = Some((si, iou));
        }
    }
    let spurious = object_of_segment.iter().filter(|o| o.is_none()).count();
    Ok((segment_of_object, spurious))
}

/// The pose error of an estimated pose against the object.
pub fn pose_error(o: &scenes::SceneObject, p: &ObjectPose) -> PoseError {
    let t = o.world_from_object.translation;
    let (dx, dy) = ((p.position.x - t.x) as f64, (p.position.y - t.y) as f64);
    let yaw_error_deg = (o.shape.kind() == "mug").then_some(p.yaw).flatten().map(|yaw| {
        let x = o.world_from_object.rotation * Vec3::X;
        let truth = x.y.atan2(x.x);
        metrics::angle_error(yaw, truth, std::f32::consts::TAU).to_degrees() as f64
    });
    PoseError {
        class: p.class.name().to_string(),
        centre_error_mm: 1e3 * (dx * dx + dy * dy).sqrt(),
        height_error_mm: 1e3 * (p.height as f64 - o.shape.height() as f64),
        yaw_error_deg,
    }
}

/// Joins one method's outputs with the truth: per object reconstruction (the points of the cloud
/// the grasp stage saw, attributed to their nearest true surface), segmentation and pose (from
/// the match stage), grasp figures (from `grasp --truth`) and the twin's outcomes.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_method(
    method: &str,
    scene: &ResolvedScene,
    surfaces: &[Vec<Vec3>],
    cloud: &PointCloud,
    matched: &MatchFile,
    grasp_eval: Option<&GraspEval>,
    outcomes: &[twin::TrialResult],
    top_k: usize,
) -> anyhow::Result<MethodResult> {
    let labels = attribute(&cloud.points, surfaces)?;
    let mut objects = Vec::new();
    for (i, o) in scene.objects.iter().enumerate() {
        let mine: Vec<Vec3> = cloud.points.iter().zip(&labels).filter(|(_, l)| **l == Some(i)).map(|(p, _)| *p).collect();
        let reconstruction = Some(metrics::reconstruction(&mine, &surfaces[i])?);
        let (segment, pose, completed) = matched.objects.get(i).cloned().unwrap_or((None, None, false));
        let grasps = grasp_eval
            .and_then(|e| e.objects.iter().find(|g| g.object_id == o.id as u32))
            .filter(|g| g.table.count > 0)
            .map(|g| GraspFigures { table: g.table, ap: g.ap.ap, truth_collision: g.collision, truth_empty: g.empty });
        let mut execution = Execution { attempts: top_k, ..Default::default() };
        let trials: Vec<&twin::TrialResult> = outcomes.iter().filter(|t| t.object_id == o.id).collect();
        for t in &trials {
            match t.outcome {
                twin::Outcome::Success => execution.success += 1,
                twin::Outcome::Unreachable => execution.unreachable += 1,
                twin::Outcome::TransitCollision => execution.transit_collision += 1,
                twin::Outcome::Collision => execution.collision += 1,
                twin::Outcome::Empty => execution.empty += 1,
                twin::Outcome::Slipped => execution.slipped += 1,
            }
        }
        execution.no_grasp = top_k.saturating_sub(trials.len());
        execution.unstable = trials.iter().filter(|t| t.unstable).count();
        objects.push(ObjectResult {
            object_id: o.id,
            kind: o.shape.kind().to_string(),
            reconstruction,
            segment,
            pose,
            completed,
            grasps,
            execution,
        });
    }
    Ok(MethodResult {
        method: method.to_string(),
        error: None,
        cloud_points: cloud.len(),
        spurious_segments: matched.spurious,
        scene_ap: grasp_eval.map(|e| e.scene_ap.ap),
        stage_s: BTreeMap::new(),
        objects,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DVec3, Mat3, Vec3};

    /// A grasp approaching along `approach` (world) at `at`.
    fn grasp(object_id: u32, score: f32, approach: DVec3, at: DVec3) -> twin::Grasp {
        let x = approach.as_vec3().normalize();
        let y = x.any_orthonormal_vector();
        twin::Grasp {
            score,
            width: 0.05,
            height: 0.02,
            depth: 0.02,
            rotation: Mat3::from_cols(x, y, x.cross(y)),
            translation: at.as_vec3(),
            object_id,
            mu_min: 1.1 - score,
            contacts: [Vec3::ZERO; 2],
            contact_normals: [Vec3::ZERO; 2],
        }
    }

    #[test]
    fn the_executed_grasps_are_the_first_reachable_ones_of_each_object_in_rank_order() {
        let (down, o) = (-DVec3::Z, DVec3::new(0.0, 0.0, 0.05));
        let g = vec![
            grasp(2, 0.1, down, o),
            grasp(1, 0.5, down, o),
            grasp(2, 0.9, down, o),
            grasp(1, 0.7, down, o),
            grasp(2, 0.4, down, o),
        ];
        let k = executable_top_k(g, 2, 0.0, None);
        let got: Vec<(u32, f32)> = k.iter().map(|g| (g.object_id, g.score)).collect();
        assert_eq!(got, vec![(1, 0.5), (1, 0.7), (2, 0.1), (2, 0.9)]);
        // From below is never executed.
        let side = DVec3::new(1.0, 0.0, -0.2);
        let k = executable_top_k(vec![grasp(1, 1.0, DVec3::Z, o), grasp(1, 1.0, side, o), grasp(1, 1.0, down, o)], 3, 0.0, None);
        assert_eq!(k.len(), 2);
        assert!(k[1].rotation.x_axis.z < -0.99);
        // The arm (base at x = -0.3 m, 0.5 m reach) cannot reach 1.5 m away, but reaches 0.3 m in front of it.
        let arm = twin::ArmKinematics::new(&twin::ArmPlacement::default());
        let far = grasp(1, 1.0, down, DVec3::new(1.2, 0.0, 0.05));
        let near = grasp(1, 0.5, down, DVec3::new(0.0, 0.0, 0.05));
        let k = executable_top_k(vec![far, near], 2, 0.0, Some(&arm));
        assert_eq!(k.len(), 1);
        assert_eq!(k[0].score, 0.5);
    }

    #[test]
    fn a_mug_pose_error_measures_centre_height_and_handle_direction() {
        let spec = scenes::SceneSpec::load("default").unwrap();
        let scene = spec.resolve().unwrap();
        let mug = scene.objects.iter().find(|o| o.shape.kind() == "mug").unwrap();
        let t = mug.world_from_object.translation;
        let x = mug.world_from_object.rotation * Vec3::X;
        let yaw = x.y.atan2(x.x) + 0.1;
        let p = ObjectPose {
            segment: 0,
            class: pipeline::pose::SymmetryClass::KeyRegion,
            ring: pipeline::circle::Circle { centre: glam::Vec2::ZERO, radius: 0.04, rms: 0.0, inliers: 0 },
            wall: None,
            position: Vec3::new(t.x + 0.003, t.y - 0.004, 0.0),
            up: Vec3::Z,
            height: mug.shape.height() + 0.002,
            yaw: Some(yaw.rem_euclid(std::f32::consts::TAU)),
            yaw_period: std::f32::consts::TAU,
            protrusion_points: 0,
            cloud_from_object: scenes::Pose::IDENTITY,
            h_std: 0.1,
            alpha: 1.0,
        };
        let e = pose_error(mug, &p);
        assert!((e.centre_error_mm - 5.0).abs() < 1e-3, "{e:?}");
        assert!((e.height_error_mm - 2.0).abs() < 1e-3, "{e:?}");
        assert!((e.yaw_error_deg.unwrap() - 0.1f64.to_degrees()).abs() < 1e-3, "{e:?}");
        assert_eq!(e.class, "key_region");
    }
}
