//! Issue 10's check of the COLMAP baseline through the benchmark: on the same rendered views,
//! COLMAP triangulates the opaque textured box but covers far less of the glass cup's true
//! surface than the NeRF's density does. Skipped with a printed reason when `colmap` is not on
//! PATH, unless `GLASSGRASP_REQUIRE_COLMAP=1` (set by scripts/test.sh, which installs it).
mod common;

use common::{completeness_5mm, config_path, object, tmp};

/// COLMAP's completeness at 5 mm on the box must exceed this (measured 0.116–0.126 over four
/// runs: COLMAP's multi-threaded matching is not bit-reproducible).
const BOX_FLOOR: f64 = 0.04;
/// The NeRF's completeness at 5 mm on the glass cup must exceed this (measured 1.0 at 150 steps;
/// 0.43–0.76 per glass for the default config's 2000 steps on the default scene, README).
const NERF_GLASS_FLOOR: f64 = 0.2;

#[test]
fn colmap_covers_the_box_but_far_less_of_the_glass_cup_than_the_nerf() {
    if !pipeline::colmap::present_for_test("colmap_covers_the_box_but_far_less_of_the_glass_cup_than_the_nerf") {
        return;
    }
    let out = tmp("colmap-check");
    let r = common::bench_run(&config_path("colmap_check.toml"), &out);
    // A sparse or foggy cloud may fail a later stage (no desk plane to segment by); its
    // reconstruction is scored all the same. A failed cloud stage leaves no objects, which the
    // lookups below report with the method's error.
    let colmap_box = completeness_5mm(&r, "colmap", "box");
    let colmap_glass = completeness_5mm(&r, "colmap", "cylindrical_cup");
    let nerf_glass = completeness_5mm(&r, "nerf", "cylindrical_cup");
    let points = |m: &str, kind: &str| object(&r, m, kind)["reconstruction"]["predicted_points"].clone();
    eprintln!(
        "completeness at 5 mm: COLMAP box {colmap_box:.4} ({} points), glass cup {colmap_glass:.4} ({} points); NeRF glass cup {nerf_glass:.4} ({} points)",
        points("colmap", "box"),
        points("colmap", "cylindrical_cup"),
        points("nerf", "cylindrical_cup"),
    );

    // COLMAP works where its premise holds: the box's checker is painted on its faces, so its
    // corners look alike from neighbouring views, match, and triangulate onto the box with the
    // known poses (measured: ~12 % of the box's surface within 5 mm of ~60 sparse points; a run
    // that verified no image pair, as at 96×72, gives 0).
    assert!(colmap_box > BOX_FLOOR, "COLMAP covers only {colmap_box} of the box: too little to judge the glass by");
    // On glass the premise fails: the cup shows the desk and the box refracted and reflected
    // along paths that change with the view, so the features it shows are not fixed on its
    // surface; they fail verification or triangulate off the cup (measured: < 1 % of its surface
    // covered, against ~12 % of the box's, from the same views and matcher).
    assert!(colmap_glass < 0.5 * colmap_box, "COLMAP glass {colmap_glass} vs box {colmap_box}");
    // The NeRF has no refraction: to reproduce the distorted view through the cup it must put
    // density where the cup is. (At this CI budget of 150 steps it has not yet carved free
    // space: σ > 10 /m in ~99 % of the bound's cells, so it covers the cup, and the box, fully;
    // this floor rules out a NeRF that left the cup empty, and holds for the default config's
    // 2000-step NeRF, 25–76 % per glass.)
    assert!(nerf_glass > NERF_GLASS_FLOOR, "the NeRF covers only {nerf_glass} of the glass cup");
    assert!(colmap_glass < 0.5 * nerf_glass, "glass completeness at 5 mm: COLMAP {colmap_glass} vs NeRF {nerf_glass}");
    std::fs::remove_dir_all(&out).ok();
}
