#!/usr/bin/env python3
"""White-furnace test of the default scene's glassware, ours against Mitsuba 3 (LLVM, volpath).

The default benchmark scene (scripts/mitsuba/compare.py --scene default: one 35-degree panoramic
view) with its four clear glasses only, every absorption set to 0, on a white Lambertian desk
(albedo 1), no area light, under a uniform environment of radiance 1. Lossless glass and a white
desk in a uniform environment return exactly the environment's radiance along every path, so
every pixel's expectation is 1 when paths are long enough: what a glass region falls short of 1
is the energy a renderer loses (path truncation at max_depth, shading normals). Both renderers
read the same scene.json (the glass lifted 1 mm off the desk, as compare.py does) at each
max_depth given (Mitsuba's max_depth is ours + 1: it counts the camera vertex), exact caustics
for ours, two seeds each; per glass object (our mask) the mean over its pixels and its standard
error from the two seeds' per-pixel differences.

Usage (README § Renderer):

    /tmp/venv/bin/python scripts/mitsuba/furnace.py --out /tmp/gg-furnace [--depths 24,256,1024] [--spp 512]

Not part of CI or the tests.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import compare  # noqa: E402 - the scene conversion and both renderers' runners


def furnace_scene(scene: dict, max_depth: int, lift_mm: float) -> dict:
    """The scene with its dielectrics only (absorption 0, lifted `lift_mm`), a white constant desk,
    no lights and a uniform environment of radiance 1."""
    s = json.loads(json.dumps(scene))
    s["objects"] = [o for o in s["objects"] if o["material"]["type"] == "dielectric"]
    if not s["objects"]:
        compare.die("the scene has no dielectric object")
    for o in s["objects"]:
        if o.get("liquid"):
            compare.die(f"object {o['name']}: liquids are not converted")
        o["material"]["absorption"] = [0.0, 0.0, 0.0]
        o["world_from_object"]["translation"][2] += lift_mm * 1e-3
    s["desk"]["texture"] = {"type": "constant", "color": [1.0, 1.0, 1.0]}
    s["lights"] = []
    s["environment"] = {"type": "uniform", "radiance": [1.0, 1.0, 1.0]}
    s["render"]["max_depth"] = max_depth
    return s


def region_stats(a, b, region) -> tuple[float, float]:
    """Mean over `region` of the two renders' RGB average and its standard error, from the
    per-pixel differences of the two."""
    import numpy as np

    x, y = a[region].mean(axis=-1), b[region].mean(axis=-1)
    n = x.size
    return float(0.5 * (x.mean() + y.mean())), float(np.sqrt(np.mean((x - y) ** 2) / 2.0 / (2.0 * n)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("/tmp/gg-furnace"), help="work folder")
    ap.add_argument("--depths", default="24,256,1024", help="max_depth values (ours; Mitsuba gets each + 1)")
    ap.add_argument("--spp", type=int, default=512, help="samples per pixel of each render")
    ap.add_argument("--threads", type=int, default=2, help="threads of both renderers")
    ap.add_argument("--lift-mm", type=float, default=1.0, help="lift every glass this far off the desk")
    ap.add_argument("--no-build", action="store_true", help="do not run cargo build")
    args = ap.parse_args()
    mi, dr = compare.import_mitsuba(args.threads)
    import numpy as np
    from PIL import Image

    depths = [int(s) for s in args.depths.split(",")]
    gg, sky_bin, _ = compare.build(args.no_build)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.toml").write_text(compare.default_spec())
    scene_dir = out / "scene"
    compare.run([str(gg), "scene", "--scene", str(out / "spec.toml"), "--out", str(scene_dir), "--force"])
    base = json.loads((scene_dir / "scene.json").read_text())
    scenes = {depth: furnace_scene(base, depth, args.lift_mm) for depth in depths}
    for depth, scene in scenes.items():
        (scene_dir / f"furnace_{depth}.json").write_text(json.dumps(scene, indent=2))
    # The uniform environment as the lat-long map Mitsuba reads (the same at every depth).
    sky_exr = out / "uniform.exr"
    compare.run([str(sky_bin), str(scene_dir / f"furnace_{depths[0]}.json"), str(sky_exr), "256"])
    results = []
    for depth, scene in scenes.items():
        scene_json = scene_dir / f"furnace_{depth}.json"
        ours = [compare.render_ours(gg, scene_json, out / f"ours_{depth}_{seed}", args.spp, seed, True, args.threads)[0]
                for seed in (1, 2)]
        mask = np.array(Image.open(out / f"ours_{depth}_1" / "panoramic" / "mask" / "view_000.png")).astype(np.int64)
        mscene, _ = compare.mitsuba_scene(mi, scene, scene_dir, sky_exr, depth, work=out)
        theirs = [compare.render_mitsuba(mi, dr, mscene, args.spp, seed)[0] for seed in (1, 2)]
        regions = {o["name"]: mask == o["id"] for o in scene["objects"]}
        regions["all glass"] = mask > 0
        regions["desk"] = mask == 0
        for name, region in regions.items():
            o_mean, o_se = region_stats(*ours, region)
            m_mean, m_se = region_stats(*theirs, region)
            results.append({"max_depth": depth, "region": name, "pixels": int(region.sum()),
                            "ours": o_mean, "ours_se": o_se, "mitsuba": m_mean, "mitsuba_se": m_se})
            print(f"max_depth {depth:5d}  {name:18s} {int(region.sum()):6d} px  ours {o_mean:.5f} ± {o_se:.5f}  "
                  f"Mitsuba {m_mean:.5f} ± {m_se:.5f}  ours / Mitsuba - 1 {100 * (o_mean / m_mean - 1):+.2f} %", flush=True)
    (out / "furnace.json").write_text(json.dumps({"spp": args.spp, "results": results}, indent=2))
    print(f"wrote {out / 'furnace.json'}")


if __name__ == "__main__":
    main()
