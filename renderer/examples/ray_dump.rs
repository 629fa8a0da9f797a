//! Ray-query throughput of the obvhs traversal (`Geometry::intersect` / `unoccluded`) on a ray dump
//! of the default scene, and the dump itself for the Embree ceiling (`scripts/embree/ceiling.py`).
//!
//! ```text
//! cargo run --release -p renderer --example ray_dump -- --out /tmp/gg-rays [--reps N]
//! ```
//! The rays, from the first view of the `panoramic` rig (320×240) with the scene's seed:
//! - primary: one per pixel through a uniformly jittered position in it (the renderer's first
//!   camera sample of the pixel);
//! - secondary: for every primary hit, one cosine-hemisphere direction about the geometric normal
//!   on the side the ray came from, from the hit point offset by `geometry::offset_origin`,
//!   skipping the hit triangle (as the integrator spawns its rays);
//! - shadow: for every primary hit, one segment towards a uniform point on a uniformly picked area
//!   light, from the offset hit point, tmax = distance × (1 − 10⁻⁵) (the integrator's NEE segment).
//!
//! Primary and secondary rays are timed as closest-hit queries, shadow rays as occlusion queries,
//! on one thread (a plain loop) and on all rayon threads (`RAYON_NUM_THREADS` to change), best
//! and median of `--reps` (default 10) passes after one warm-up pass.
//!
//! Written into `--out` (NPY v1.0, little-endian, C order; float32 unless noted):
//! ```text
//! triangles.npy            (n_tri, 3, 3) world-frame corners, m, in BVH slot order (= prim id)
//! closest_origins.npy      (n, 3)        closest_dirs.npy (n, 3) unit
//! closest_tmin.npy (n) 0   closest_tmax.npy (n) inf
//! closest_kind.npy         (n) uint8: 0 primary, 1 secondary
//! closest_skip.npy         (n) int32: triangle the query ignores (-1 none)
//! closest_t.npy            (n) our hit distance, inf on a miss
//! closest_prim.npy         (n) int32 our triangle slot (-1 miss); closest_instance.npy int32 (-1 miss)
//! shadow_origins.npy, shadow_dirs.npy, shadow_tmin.npy, shadow_tmax.npy, shadow_skip.npy (as above)
//! shadow_occluded.npy      (n) uint8: 1 when our query finds a blocker
//! ours.json                ray counts, thread count, rays/s (best, median) per set and threading
//! ```
use glam::{Mat3, Vec2, Vec3};
use rayon::prelude::*;
use renderer::RenderScene;
use renderer::geometry::{Geometry, NO_PRIM, offset_origin};
use renderer::render::camera_key;
use renderer::sampling::{Sampler, basis, cosine_hemisphere};
use scenes::SceneSpec;
use std::hint::black_box;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

type AnyResult<T> = Result<T, Box<dyn std::error::Error>>;

/// One query: origin, unit direction, t range, the triangle to skip.
#[derive(Debug, Clone, Copy)]
struct Query {
    o: Vec3,
    d: Vec3,
    tmax: f32,
    skip: u32,
}

/// Writes an NPY v1.0 file: `descr` is the numpy dtype string (`<f4`, `<i4`, `|u1`), `data` the
/// raw little-endian values in C order.
fn write_npy(path: &Path, descr: &str, shape: &[usize], data: &[u8]) -> AnyResult<()> {
    let dims = match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    // Magic (6) + version (2) + header length (2) + header + '\n' is a multiple of 64.
    header.push_str(&" ".repeat((64 - (10 + header.len() + 1) % 64) % 64));
    header.push('\n');
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(b"\x93NUMPY\x01\x00")?;
    f.write_all(&u16::try_from(header.len())?.to_le_bytes())?;
    f.write_all(header.as_bytes())?;
    f.write_all(data)?;
    f.flush()?;
    Ok(())
}

fn f32_bytes(v: impl IntoIterator<Item = f32>) -> Vec<u8> {
    v.into_iter().flat_map(f32::to_le_bytes).collect()
}
fn i32_bytes(v: impl IntoIterator<Item = i32>) -> Vec<u8> {
    v.into_iter().flat_map(i32::to_le_bytes).collect()
}
fn vec3_bytes<'a>(v: impl IntoIterator<Item = &'a Vec3>) -> Vec<u8> {
    f32_bytes(v.into_iter().flat_map(|p| p.to_array()))
}
fn skip_id(skip: u32) -> i32 {
    if skip == NO_PRIM { -1 } else { skip as i32 }
}

/// Writes origins, directions, tmin, tmax and skip ids of `rays` as `<prefix>_*.npy`.
fn write_rays(out: &Path, prefix: &str, rays: &[Query]) -> AnyResult<()> {
    let n = rays.len();
    write_npy(&out.join(format!("{prefix}_origins.npy")), "<f4", &[n, 3], &vec3_bytes(rays.iter().map(|r| &r.o)))?;
    write_npy(&out.join(format!("{prefix}_dirs.npy")), "<f4", &[n, 3], &vec3_bytes(rays.iter().map(|r| &r.d)))?;
    write_npy(&out.join(format!("{prefix}_tmin.npy")), "<f4", &[n], &f32_bytes(rays.iter().map(|_| 0.0)))?;
    write_npy(&out.join(format!("{prefix}_tmax.npy")), "<f4", &[n], &f32_bytes(rays.iter().map(|r| r.tmax)))?;
    write_npy(&out.join(format!("{prefix}_skip.npy")), "<i4", &[n], &i32_bytes(rays.iter().map(|r| skip_id(r.skip))))?;
    Ok(())
}

/// Best and median rays/s of `reps` timed passes of `pass` over `n` rays (after one warm-up).
fn time_passes(n: usize, reps: usize, mut pass: impl FnMut() -> u64) -> (f64, f64) {
    black_box(pass());
    let mut secs: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            black_box(pass());
            t.elapsed().as_secs_f64()
        })
        .collect();
    secs.sort_by(f64::total_cmp);
    let median = if reps % 2 == 1 { secs[reps / 2] } else { 0.5 * (secs[reps / 2 - 1] + secs[reps / 2]) };
    (n as f64 / secs[0], n as f64 / median)
}

/// Checksum of one closest-hit pass (hits and their summed prim ids), so no query is optimised away.
fn closest_one(g: &Geometry, q: &Query) -> u64 {
    g.intersect(q.o, q.d, q.tmax, q.skip).map_or(0, |h| 1 + h.prim as u64)
}
fn shadow_one(g: &Geometry, q: &Query) -> u64 {
    g.unoccluded(q.o, q.d, q.tmax, q.skip) as u64
}

fn main() -> AnyResult<()> {
    let mut out: Option<PathBuf> = None;
    let mut reps = 10usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => out = Some(args.next().ok_or("--out needs a directory")?.into()),
            "--reps" => reps = args.next().ok_or("--reps needs a number")?.parse()?,
            other => return Err(format!("unknown argument `{other}` (usage: --out <dir> [--reps N])").into()),
        }
    }
    let out = out.ok_or("usage: ray_dump --out <dir> [--reps N]")?;
    if reps == 0 {
        return Err("--reps must be ≥ 1".into());
    }
    std::fs::create_dir_all(&out)?;

    let resolved = SceneSpec::load("default")?.resolve()?;
    let scene = RenderScene::from_resolved(&resolved)?;
    let g = scene.geometry();
    let rig = resolved.rig("panoramic").ok_or("the default scene has no `panoramic` rig")?;
    let cam = rig.cameras.first().ok_or("the panoramic rig has no camera")?;
    let lights = &resolved.lights;
    let key = camera_key(&rig.name, &cam.name);
    let rot = Mat3::from_quat(cam.world_from_camera.rotation);
    let eye = cam.centre();

    // Build the dump: primary rays, then per primary hit one diffuse bounce and one shadow ray.
    let (mut primary, mut secondary, mut shadow) = (Vec::new(), Vec::new(), Vec::new());
    for y in 0..cam.height {
        for x in 0..cam.width {
            let index = (y * cam.width + x) as u64;
            let mut s = Sampler::new(resolved.seed, key, index, 0);
            let u = s.next2();
            let d = (rot * cam.direction_camera(Vec2::new(x as f32, y as f32) + u)).normalize();
            let q = Query { o: eye, d, tmax: f32::INFINITY, skip: NO_PRIM };
            primary.push(q);
            let Some(h) = g.intersect(q.o, q.d, q.tmax, q.skip) else { continue };
            let ng = if d.dot(h.ng) > 0.0 { -h.ng } else { h.ng };
            let (t, b) = basis(ng);
            let l = cosine_hemisphere(s.next2());
            let wi = (l.x * t + l.y * b + l.z * ng).normalize();
            secondary.push(Query { o: offset_origin(h.p, h.p_err, ng, wi), d: wi, tmax: f32::INFINITY, skip: h.prim });
            if lights.is_empty() {
                continue;
            }
            let pick = ((s.next() * lights.len() as f32) as usize).min(lights.len() - 1);
            let light = &lights[pick];
            let u = s.next2();
            let target = light.corner + u.x * light.edge_u + u.y * light.edge_v;
            let so = offset_origin(h.p, h.p_err, ng, target - h.p);
            let to = target - so;
            let dist = to.length();
            shadow.push(Query { o: so, d: to / dist, tmax: dist * (1.0 - 1e-5), skip: h.prim });
        }
    }
    let n_primary = primary.len();
    let mut closest = primary;
    closest.extend_from_slice(&secondary);
    let kinds: Vec<u8> = (0..closest.len()).map(|i| (i >= n_primary) as u8).collect();

    // Timings: one thread (a plain loop), then all rayon threads.
    let threads = rayon::current_num_threads();
    let chunk = 256;
    let c1 = time_passes(closest.len(), reps, || closest.iter().map(|q| closest_one(g, q)).sum());
    let s1 = time_passes(shadow.len(), reps, || shadow.iter().map(|q| shadow_one(g, q)).sum());
    let cn = time_passes(closest.len(), reps, || {
        closest.par_chunks(chunk).map(|c| c.iter().map(|q| closest_one(g, q)).sum::<u64>()).sum()
    });
    let sn = time_passes(shadow.len(), reps, || {
        shadow.par_chunks(chunk).map(|c| c.iter().map(|q| shadow_one(g, q)).sum::<u64>()).sum()
    });

    // Our results, for the agreement check.
    let hits: Vec<_> = closest.iter().map(|q| g.intersect(q.o, q.d, q.tmax, q.skip)).collect();
    let occluded: Vec<u8> = shadow.iter().map(|q| !g.unoccluded(q.o, q.d, q.tmax, q.skip) as u8).collect();

    let n_tri = g.len();
    let tris = f32_bytes((0..n_tri).flat_map(|i| g.triangle(i)).flat_map(|p| p.to_array()));
    write_npy(&out.join("triangles.npy"), "<f4", &[n_tri, 3, 3], &tris)?;
    write_rays(&out, "closest", &closest)?;
    write_npy(&out.join("closest_kind.npy"), "|u1", &[kinds.len()], &kinds)?;
    write_npy(
        &out.join("closest_t.npy"),
        "<f4",
        &[hits.len()],
        &f32_bytes(hits.iter().map(|h| h.map_or(f32::INFINITY, |h| h.t))),
    )?;
    write_npy(
        &out.join("closest_prim.npy"),
        "<i4",
        &[hits.len()],
        &i32_bytes(hits.iter().map(|h| h.map_or(-1, |h| h.prim as i32))),
    )?;
    let inst = i32_bytes(hits.iter().map(|h| h.map_or(-1, |h| h.instance as i32)));
    write_npy(&out.join("closest_instance.npy"), "<i4", &[hits.len()], &inst)?;
    write_rays(&out, "shadow", &shadow)?;
    write_npy(&out.join("shadow_occluded.npy"), "|u1", &[occluded.len()], &occluded)?;

    let rate = |(best, median): (f64, f64)| serde_json::json!({ "best": best, "median": median });
    let summary = serde_json::json!({
        "scene": "default",
        "camera": format!("{}/{}", rig.name, cam.name),
        "width": cam.width,
        "height": cam.height,
        "triangles": n_tri,
        "lights": lights.len(),
        "rays": { "primary": n_primary, "secondary": secondary.len(), "closest": closest.len(), "shadow": shadow.len() },
        "reps": reps,
        "threads_all": threads,
        "closest_rays_per_s": { "one_thread": rate(c1), "all_threads": rate(cn) },
        "shadow_rays_per_s": { "one_thread": rate(s1), "all_threads": rate(sn) },
    });
    std::fs::write(out.join("ours.json"), serde_json::to_string_pretty(&summary)?)?;

    let hit_count = hits.iter().filter(|h| h.is_some()).count();
    let occ_count = occluded.iter().filter(|&&o| o == 1).count();
    println!(
        "default scene, {}/{} {}×{}: {n_tri} triangles, {} lights; {} closest-hit rays ({n_primary} primary + {} secondary, {hit_count} hit), {} shadow rays ({occ_count} occluded)",
        rig.name,
        cam.name,
        cam.width,
        cam.height,
        lights.len(),
        closest.len(),
        secondary.len(),
        shadow.len()
    );
    let m = |(best, median): (f64, f64)| format!("{:.2} M/s best, {:.2} M/s median", best / 1e6, median / 1e6);
    println!("closest hit, 1 thread:        {}", m(c1));
    println!("closest hit, {threads} threads:       {}", m(cn));
    println!("shadow (occlusion), 1 thread:  {}", m(s1));
    println!("shadow (occlusion), {threads} threads: {}", m(sn));
    println!("({reps} repetitions after a warm-up; dump in {})", out.display());
    Ok(())
}
