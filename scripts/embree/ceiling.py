#!/usr/bin/env python3
"""Embree as the ceiling for the renderer's obvhs ray queries (issue 21).

Reads the ray dump written by `cargo run --release -p renderer --example ray_dump -- --out DIR`,
builds an Embree scene over the same world-frame triangles (embreex), times closest-hit and
occlusion queries on the same rays, checks that Embree agrees with our hits, prints a table and
writes DIR/results.json (or --out). Nothing else is written.

    /tmp/venv/bin/python scripts/embree/ceiling.py --dump /tmp/gg-rays [--reps 10] [--out DIR]

embreex's `EmbreeScene.run` loops over the rays calling rtcIntersect1 / rtcOccluded1 (Embree's
single-ray API) in the calling thread while holding the GIL, so its queries run on one thread;
Embree's TBB threads only build the BVH. The script measures this (process CPU time / wall time
of each timed pass) instead of assuming it.
"""
import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import embreex
from embreex.mesh_construction import TriangleMesh
from embreex.rtcore_scene import EmbreeScene


def load(dump: Path, name: str) -> np.ndarray:
    return np.load(dump / f"{name}.npy")


def timed(n: int, reps: int, fn):
    """Best and median rays/s over `reps` passes after one warm-up, and CPU/wall of the passes."""
    fn()
    secs, cpu = [], []
    for _ in range(reps):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        secs.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    secs = np.array(secs)
    return {"best": n / secs.min(), "median": n / float(np.median(secs)), "cpu_per_wall": float(sum(cpu) / secs.sum())}


def percentiles(x: np.ndarray) -> dict:
    if x.size == 0:
        return {}
    q = [50, 90, 99, 99.9, 100]
    return {f"p{p:g}": float(v) for p, v in zip(q, np.percentile(x, q))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dump", type=Path, required=True, help="folder written by the ray_dump example")
    ap.add_argument("--reps", type=int, default=10, help="timed passes per query type (default 10)")
    ap.add_argument("--out", type=Path, help="where results.json goes (default: --dump)")
    args = ap.parse_args()
    dump, out = args.dump, args.out or args.dump
    if args.reps < 1:
        ap.error("--reps must be >= 1")
    ours = json.loads((dump / "ours.json").read_text())

    tris = np.ascontiguousarray(load(dump, "triangles"), dtype=np.float32)
    c_o, c_d = load(dump, "closest_origins"), load(dump, "closest_dirs")
    c_tmin, c_tmax = load(dump, "closest_tmin"), load(dump, "closest_tmax")
    c_t, c_prim, c_kind, c_skip = load(dump, "closest_t"), load(dump, "closest_prim"), load(dump, "closest_kind"), load(dump, "closest_skip")
    s_o, s_d = load(dump, "shadow_origins"), load(dump, "shadow_dirs")
    s_tmin, s_tmax, s_occ = load(dump, "shadow_tmin"), load(dump, "shadow_tmax"), load(dump, "shadow_occluded").astype(bool)
    # embreex's run() has no tnear argument (Embree's ray starts at t = 0); the dump must agree.
    if np.any(c_tmin != 0) or np.any(s_tmin != 0):
        raise SystemExit("the dump has tmin != 0, which embreex cannot express")

    w0, c0 = time.perf_counter(), time.process_time()
    scene = EmbreeScene()
    TriangleMesh(scene, tris)
    scene.run(c_o[:1], c_d[:1])  # the BVH is built (committed) on the first query
    build = {"wall_s": time.perf_counter() - w0, "cpu_s": time.process_time() - c0}

    c_dists = c_tmax.astype(np.float32).copy()
    s_dists = s_tmax.astype(np.float32).copy()
    # run(query='INTERSECT') writes each hit's t into `dists`: every pass gets a fresh copy, made
    # before the timing starts.
    fresh = [c_dists.copy() for _ in range(args.reps + 1)]
    emb_closest = timed(len(c_o), args.reps, lambda: scene.run(c_o, c_d, dists=fresh.pop(), query="INTERSECT"))
    emb_shadow = timed(len(s_o), args.reps, lambda: scene.run(s_o, s_d, dists=s_dists, query="OCCLUDED"))

    # Agreement with our hits.
    r = scene.run(c_o, c_d, dists=c_dists.copy(), query="INTERSECT", output=1)
    e_prim, e_t = r["primID"], r["tfar"]
    e_hit, o_hit = e_prim >= 0, np.isfinite(c_t)
    agree = {}
    for name, sel in [("all", np.ones(len(c_o), bool)), ("primary", c_kind == 0), ("secondary", c_kind == 1)]:
        both = sel & e_hit & o_hit
        agree[name] = {
            "rays": int(sel.sum()),
            "both_hit": float(both.sum() / sel.sum()),
            "both_miss": float((sel & ~e_hit & ~o_hit).sum() / sel.sum()),
            "only_ours": int((sel & o_hit & ~e_hit).sum()),
            "only_embree": int((sel & e_hit & ~o_hit).sum()),
            "same_triangle_of_shared_hits": float((e_prim[both] == c_prim[both]).mean()) if both.any() else None,
            "abs_dt_m_shared_hits": percentiles(np.abs(e_t[both].astype(np.float64) - c_t[both])),
            "embree_hits_skipped_triangle": int((sel & e_hit & (e_prim == c_skip)).sum()),
        }
    e_occ = scene.run(s_o, s_d, dists=s_dists.copy(), query="OCCLUDED") >= 0
    s_skip = load(dump, "shadow_skip")
    rs = scene.run(s_o, s_d, dists=s_dists.copy(), query="INTERSECT", output=1)
    shadow_agree = {
        "rays": len(s_o),
        "both_occluded": float((e_occ & s_occ).mean()),
        "both_unoccluded": float((~e_occ & ~s_occ).mean()),
        "only_ours_occluded": int((s_occ & ~e_occ).sum()),
        "only_embree_occluded": int((e_occ & ~s_occ).sum()),
        "embree_blocker_is_skipped_triangle": int((e_occ & (rs["primID"] == s_skip)).sum()),
    }

    threads = {
        "ours_all_threads": ours["threads_all"],
        "embree_queries_cpu_per_wall": {"closest": emb_closest["cpu_per_wall"], "shadow": emb_shadow["cpu_per_wall"]},
        "embree_build_cpu_per_wall": build["cpu_s"] / build["wall_s"],
        "os_cpus": os.cpu_count(),
    }
    rows = [
        ("ours, 1 thread", ours["closest_rays_per_s"]["one_thread"], ours["shadow_rays_per_s"]["one_thread"]),
        (f"ours, {ours['threads_all']} threads", ours["closest_rays_per_s"]["all_threads"], ours["shadow_rays_per_s"]["all_threads"]),
        ("Embree (embreex), 1 thread", emb_closest, emb_shadow),
    ]
    load_avg = os.getloadavg()
    print(f"default scene: {len(tris)} triangles, {len(c_o)} closest-hit rays, {len(s_o)} shadow rays; "
          f"embreex {embreex.__version__}, BVH build {build['wall_s'] * 1e3:.0f} ms")
    print(f"{'':30} {'closest hit M rays/s':>22} {'shadow M rays/s':>18} {'vs Embree (closest, shadow)':>30}")
    print(f"{'':30} {'best / median':>22} {'best / median':>18} {'best':>30}")
    for name, c, s in rows:
        ratio = f"{c['best'] / emb_closest['best']:.2f}x, {s['best'] / emb_shadow['best']:.2f}x"
        print(f"{name:30} {c['best'] / 1e6:10.2f} / {c['median'] / 1e6:6.2f}  {s['best'] / 1e6:8.2f} / {s['median'] / 1e6:6.2f}  {ratio:>30}")
    print(f"Embree queries: CPU/wall {emb_closest['cpu_per_wall']:.2f} (closest), {emb_shadow['cpu_per_wall']:.2f} (shadow) "
          f"-> one thread; load average {load_avg[0]:.2f} {load_avg[1]:.2f} {load_avg[2]:.2f} on {os.cpu_count()} CPUs")
    for name, a in agree.items():
        dt = a["abs_dt_m_shared_hits"]
        print(f"agreement {name:9}: both hit {a['both_hit']:.4%}, both miss {a['both_miss']:.4%}, "
              f"only ours {a['only_ours']}, only Embree {a['only_embree']}, same triangle {a['same_triangle_of_shared_hits']:.4%}, "
              f"|dt| p50 {dt.get('p50', 0):.2e} p99 {dt.get('p99', 0):.2e} max {dt.get('p100', 0):.2e} m, "
              f"Embree hit the skipped triangle {a['embree_hits_skipped_triangle']}")
    sa = shadow_agree
    print(f"agreement shadow   : both occluded {sa['both_occluded']:.4%}, both unoccluded {sa['both_unoccluded']:.4%}, "
          f"only ours occluded {sa['only_ours_occluded']}, only Embree occluded {sa['only_embree_occluded']} "
          f"(Embree's blocker is the skipped triangle: {sa['embree_blocker_is_skipped_triangle']})")

    results = {
        "dump": str(dump),
        "embreex_version": embreex.__version__,
        "reps": args.reps,
        "triangles": len(tris),
        "rays": {"closest": len(c_o), "shadow": len(s_o)},
        "ours": {"closest_rays_per_s": ours["closest_rays_per_s"], "shadow_rays_per_s": ours["shadow_rays_per_s"]},
        "embree": {"closest_rays_per_s": emb_closest, "shadow_rays_per_s": emb_shadow, "build": build},
        "ratio_ours_over_embree_best": {
            "closest": {"one_thread": rows[0][1]["best"] / emb_closest["best"], "all_threads": rows[1][1]["best"] / emb_closest["best"]},
            "shadow": {"one_thread": rows[0][2]["best"] / emb_shadow["best"], "all_threads": rows[1][2]["best"] / emb_shadow["best"]},
        },
        "threads": threads,
        "agreement_closest": agree,
        "agreement_shadow": shadow_agree,
        "load_average": list(load_avg),
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
