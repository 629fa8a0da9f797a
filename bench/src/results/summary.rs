//! The paper's tables from the scenes' results: per method and object kind, the means of the
//! reconstruction, segmentation, pose, grasp and execution figures; and the paper's own numbers.
use super::{Execution, GraspFigures, KindSummary, MethodResult, ObjectResult, SceneResult, Summary};
use crate::metrics::ReconstructionMetrics;
use std::collections::BTreeMap;

/// The paper's own numbers, printed beside ours: (what, paper value).
pub const PAPER_TABLE1: [(&str, f64, f64); 3] =
    [("max", 0.7259, 0.9327), ("top-5 mean", 0.4799, 0.8132), ("top-10 mean", 0.4273, 0.7485)];
/// The paper's Table II success rates, per kind as our kinds name them.
pub const PAPER_TABLE2: [(&str, &str, f64); 4] = [
    ("cylindrical_cup", "nerf", 0.9077),
    ("prismatic_cup", "nerf", 0.8772),
    ("mug", "nerf", 0.2727),
    ("mug", "nerf+prior", 0.8378),
];

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

pub(super) fn summarise(method: &str, kind: &str, objects: &[&ObjectResult]) -> KindSummary {
    let recon: Vec<&ReconstructionMetrics> = objects.iter().filter_map(|o| o.reconstruction.as_ref()).collect();
    let per_threshold = |f: &dyn Fn(&ReconstructionMetrics) -> &Vec<f64>| -> Vec<f64> {
        let n = recon.first().map_or(0, |r| f(r).len());
        (0..n).map(|i| mean(recon.iter().map(|r| f(r)[i])).unwrap_or(0.0)).collect()
    };
    let mut execution = Execution::default();
    for o in objects {
        execution.add(&o.execution);
    }
    let grasps: Vec<&GraspFigures> = objects.iter().filter_map(|o| o.grasps.as_ref()).collect();
    KindSummary {
        method: method.to_string(),
        kind: kind.into(),
        objects: objects.len(),
        chamfer_mm: mean(recon.iter().filter_map(|r| r.chamfer_mm)),
        accuracy: per_threshold(&|r| &r.accuracy),
        completeness: per_threshold(&|r| &r.completeness),
        fscore: per_threshold(&|r| &r.fscore),
        segmented: if objects.is_empty() {
            0.0
        } else {
            objects.iter().filter(|o| o.segment.is_some()).count() as f64 / objects.len() as f64
        },
        iou: mean(objects.iter().filter_map(|o| o.segment.as_ref().map(|s| s.iou))),
        centre_error_mm: mean(objects.iter().filter_map(|o| o.pose.as_ref().map(|p| p.centre_error_mm))),
        height_error_mm: mean(objects.iter().filter_map(|o| o.pose.as_ref().map(|p| p.height_error_mm.abs()))),
        yaw_error_deg: mean(objects.iter().filter_map(|o| o.pose.as_ref().and_then(|p| p.yaw_error_deg))),
        // Objects without grasps score 0 in Table I: the method found nothing to grasp there.
        score_max: mean(objects.iter().map(|o| o.grasps.as_ref().and_then(|g| g.table.max).unwrap_or(0.0))),
        score_top5_mean: mean(objects.iter().map(|o| o.grasps.as_ref().and_then(|g| g.table.top5_mean).unwrap_or(0.0))),
        score_top10_mean: mean(objects.iter().map(|o| o.grasps.as_ref().and_then(|g| g.table.top10_mean).unwrap_or(0.0))),
        ap: mean(grasps.iter().map(|g| g.ap)),
        success_rate: execution.success_rate(),
        execution,
    }
}

/// Recomputes the aggregate tables from the scenes.
pub fn summarise_scenes(methods: &[String], scenes: &[SceneResult]) -> Summary {
    let mut rows = Vec::new();
    for method in methods {
        let results: Vec<&MethodResult> =
            scenes.iter().flat_map(|s| s.methods.iter().filter(move |m| &m.method == method)).collect();
        let objects: Vec<&ObjectResult> = results.iter().flat_map(|m| m.objects.iter()).collect();
        let mut kinds: Vec<&str> = objects.iter().map(|o| o.kind.as_str()).collect();
        kinds.sort();
        kinds.dedup();
        for kind in kinds {
            let of_kind: Vec<&ObjectResult> = objects.iter().copied().filter(|o| o.kind == kind).collect();
            rows.push(summarise(method, kind, &of_kind));
        }
        rows.push(summarise(method, "all", &objects));
    }
    let mut stage_s = BTreeMap::new();
    for s in scenes {
        for (k, v) in &s.stage_s {
            *stage_s.entry(k.clone()).or_insert(0.0) += v;
        }
        for m in &s.methods {
            for (k, v) in &m.stage_s {
                *stage_s.entry(format!("{}/{k}", m.method)).or_insert(0.0) += v;
            }
        }
    }
    Summary {
        scenes: scenes.len(),
        failed_scenes: scenes.iter().filter(|s| s.error.is_some()).count(),
        failed_methods: scenes.iter().flat_map(|s| &s.methods).filter(|m| m.error.is_some()).count(),
        rows,
        stage_s,
    }
}
