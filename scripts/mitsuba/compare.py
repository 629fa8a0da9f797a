#!/usr/bin/env python3
"""Pixel-by-pixel comparison of glassgrasp's path tracer with Mitsuba 3 (LLVM, volpath).

Renders one 320x240 view of a scene with our renderer in both shadow modes (default transparent
shadows, --exact-caustics) and with Mitsuba 3, at several spp and at two independent high-spp
references per renderer. Scenes (--scene):

- cup_mug (default): a clear cylindrical cup and an absorbing mug on a plain Lambertian desk, one
  area light, the procedural sky;
- default: the default benchmark scene (scenes/presets/default.toml: wood desk, four clear glasses,
  a checker box, a can, two area lights, the sky) seen from one panoramic-rig camera; the wood is
  baked into a bitmap for Mitsuba, the can's glossy material is replaced by a diffuse one in both
  renderers (see convert_materials).

It reports in one run:

- relMSE of every render against its own reference and against the other renderer's;
- the bias of the mean radiance of the glass and glass-shadow regions, ours against Mitsuba;
- time-to-equal-relMSE (log-log interpolation between spp levels) and the ratio ours / Mitsuba.

Usage (README § Renderer, scripts/mitsuba/README.md):

    /tmp/venv/bin/python scripts/mitsuba/compare.py --out /tmp/gg-mitsuba [--threads 2] [--scene cup_mug|default]

Not part of CI or the tests.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
LLVM_HINT = (
    "Mitsuba's LLVM variant needs a libLLVM that can compile Dr.Jit's kernels (LLVM 15 on Debian 12 "
    "cannot: 'Cannot select ... fminimum'): `apt-get install libllvm19`, then the script sets "
    "DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so unless it is set already."
)

# The comparison scene. Positions, yaws and lights are fixed; the glass dimensions are drawn from
# the spec's seed once (`glassgrasp scene`), and every render then reads the same scene.json.
SPEC = """\
# scripts/mitsuba/compare.py: a clear cylindrical cup and an absorbing mug on a plain
# Lambertian desk, one area light, the procedural sky, one 320x240 view.
name = "mitsuba_compare"
seed = 3

[desk]
size = [1.2, 0.8]
thickness = 0.03
texture = { type = "constant", color = [0.5, 0.45, 0.4] }

[layout]
area = [0.3, 0.26]
clearance = 0.02

[[objects]]
kind = "cylindrical_cup"
position = [-0.06, 0.04]
yaw_deg = 0.0

[[objects]]
kind = "mug"
position = [0.06, -0.04]
yaw_deg = 120.0
absorption = [30.0, 12.0, 4.0]

[[lights]]
centre = [0.3, -0.25, 0.6]
size = [0.3, 0.3]
radiance = [12.0, 12.0, 12.0]

[environment]
type = "sky"
zenith = [0.55, 0.6, 0.68]
horizon = [0.45, 0.44, 0.42]
ground = [0.12, 0.11, 0.1]

[rigs.panoramic]
views = 1
width = 320
height = 240
fov_y_deg = 40.0
radius = 0.42
elevation_deg = [35.0, 35.0]
target = [0.0, 0.0, 0.04]

[rigs.top_down]
width = 64
height = 48

[render]
spp = 64
max_depth = 24
"""

# The default benchmark scene (scenes/presets/default.toml, read from the preset so the two never
# drift apart: same seed, objects, desk, lights and sky) seen from one camera of a panoramic rig
# like the preset's (its elevations span 20-70 degrees; this view sits at 35). The top-down rig
# shrinks to a thumbnail (no render reads it).
def default_spec() -> str:
    preset = (REPO / "scenes" / "presets" / "default.toml").read_text()
    rigs = {
        "panoramic": "views = 1\nwidth = 320\nheight = 240\nfov_y_deg = 45.0\nradius = 0.55\n"
        "elevation_deg = [35.0, 35.0]\ntarget = [0.0, 0.0, 0.04]\n",
        "top_down": "width = 64\nheight = 48\n",
    }
    for rig, body in rigs.items():
        section = re.compile(rf"^\[rigs\.{rig}\]\n(?:(?!\[).*\n)*", re.MULTILINE)
        if not section.search(preset):
            die(f"scenes/presets/default.toml has no [rigs.{rig}] section to replace")
        preset = section.sub(lambda _m: f"[rigs.{rig}]\n{body}\n", preset, count=1)
    return "# scripts/mitsuba/compare.py --scene default: scenes/presets/default.toml with one panoramic view.\n" + preset


SPECS = {"cup_mug": lambda: SPEC, "default": default_spec}

EPS = 1e-2  # relMSE = mean (x - ref)^2 / (ref^2 + EPS), over pixels and channels


def die(msg: str) -> None:
    print(f"compare.py: {msg}", file=sys.stderr)
    sys.exit(2)


def import_mitsuba(threads: int):
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so")
    try:
        import drjit as dr
        import mitsuba as mi
    except ImportError as e:
        die(f"Mitsuba 3 is not installed ({e}).\n  Install it into this Python with:  {sys.executable} -m pip install mitsuba OpenEXR pillow\n  {LLVM_HINT}")
    try:
        import numpy  # noqa: F401 - the metrics
        import OpenEXR  # noqa: F401 - our renders and the references
        import PIL  # noqa: F401 - masks and compare.png
    except ImportError as e:
        die(f"a Python module the comparison reads with is missing ({e}).\n  Install them with:  {sys.executable} -m pip install numpy OpenEXR pillow")
    try:
        mi.set_variant("llvm_ad_rgb")
    except Exception as e:  # noqa: BLE001 - any failure here means no usable LLVM
        die(f"cannot use Mitsuba's llvm_ad_rgb variant: {e}\n  {LLVM_HINT}")
    dr.set_thread_count(threads)
    dr.set_flag(dr.JitFlag.KernelHistory, True)  # per-kernel execution times
    return mi, dr


# ---------------------------------------------------------------------------------------------
# Our renderer


def run(cmd: list[str], env: dict | None = None) -> str:
    p = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        die(f"`{' '.join(cmd)}` failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return p.stdout


def target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))


def build(skip: bool) -> tuple[Path, Path, Path]:
    """glassgrasp and the examples sky_exr (the sky as a lat-long map) and desk_texture_exr (the
    desk top's albedo as a bitmap)."""
    if not skip:
        print("building glassgrasp and the sky_exr and desk_texture_exr examples (cargo, release) ...", flush=True)
        run(["cargo", "build", "--release", "-p", "bench"])
        run(["cargo", "build", "--release", "-p", "renderer", "--example", "sky_exr", "--example", "desk_texture_exr"])
    examples = target_dir() / "release" / "examples"
    gg, sky, desk = target_dir() / "release" / "glassgrasp", examples / "sky_exr", examples / "desk_texture_exr"
    for p in (gg, sky, desk):
        if not p.exists():
            die(f"{p} is missing: build it (drop --no-build) or set CARGO_TARGET_DIR")
    return gg, sky, desk


def read_exr(path: Path) -> dict:
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return {k: v.pixels.copy() for k, v in f.channels().items()}


def read_rgb(path: Path):
    import numpy as np

    c = read_exr(path)
    if "RGB" in c:
        return c["RGB"].astype(np.float64)
    return np.stack([c["R"], c["G"], c["B"]], axis=-1).astype(np.float64)


def render_ours(gg: Path, scene_json: Path, out: Path, spp: int, seed: int, exact: bool, threads: int) -> tuple:
    """Renders view 0 of the panoramic rig; returns (linear RGB, tracing wall seconds, process wall
    seconds, process CPU seconds: BVH, ground-truth buffers and file writing included)."""
    if out.exists():
        import shutil

        shutil.rmtree(out)
    cmd = [str(gg), "render", "--scene", str(scene_json), "--out", str(out), "--rig", "panoramic", "--views", "1",
           "--spp", str(spp), "--seed", str(seed), "--exr", "--clamp", "0"]
    if exact:
        cmd.append("--exact-caustics")
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    t0, r0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    stdout = run(cmd, env)
    wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    m = re.search(r"tracing ([0-9.]+) s per view", stdout)
    if not m:
        die(f"no tracing time in the output of {' '.join(cmd)}:\n{stdout}")
    threads_seen = re.search(r"on (\d+) threads", stdout)
    if threads_seen and int(threads_seen.group(1)) != threads:
        die(f"glassgrasp ran on {threads_seen.group(1)} threads, not {threads}")
    img = read_rgb(out / "panoramic" / "images" / "view_000.exr")
    return img, float(m.group(1)), wall, cpu


# ---------------------------------------------------------------------------------------------
# Mitsuba scene from our scene.json


def quat_matrix(q) -> list:
    x, y, z, w = q
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def pose_matrix(pose: dict):
    import numpy as np

    m = np.eye(4)
    m[:3, :3] = quat_matrix(pose["rotation"])
    m[:3, 3] = pose["translation"]
    return m


# renderer/src/scene.rs DESK_CONTACT_GAP: our renderer lowers the desk top by 10 um.
DESK_CONTACT_GAP = 1e-5
# Mitsuba's envmap looks up local v = (d.y, d.z, -d.x) of a world direction d (u = atan2(v.x, -v.z),
# polar angle from +y); this to_world makes that our lat-long convention (u = azimuth from +x
# towards +y, v = polar angle from +z). Checked against the map in check_envmap().
ENVMAP_TO_WORLD = [[0, 0, -1, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]]


def convert_materials(scene: dict) -> list[str]:
    """Replaces, in the scene.json that both renderers read, the materials Mitsuba has no exact
    counterpart for, and returns a note per replacement.

    `glossy` (renderer/src/bsdf.rs Ggx: GGX D(m) with alpha = roughness, the height-correlated Smith
    G2 = 1 / (1 + L(wo) + L(wi)), Schlick F with F0 = specular at wi.h): Mitsuba's microfacet
    BSDFs (roughconductor, principled) use the separable Smith G1(wo) G1(wi) (render/microfacet.h),
    up to 7 % darker at 80 degrees and alpha 0.25, and roughconductor has no Schlick F0. So both
    renderers get a Lambertian of albedo = specular instead.

    Checker textures need no replacement: ours is a 2D checker of the world x and y of the hit point
    (scenes/src/material.rs Texture::eval), affine in the point on a flat triangle, so per-vertex
    UVs = world xy / (2 size) and Mitsuba's `checkerboard` reproduce it exactly (object_shape;
    checked at random hit points by check_checker)."""
    notes = []
    for o in scene["objects"]:
        mat = o["material"]
        if mat["type"] == "glossy":
            o["material"] = {"type": "diffuse", "texture": {"type": "constant", "color": list(mat["specular"])}}
            notes.append(f"{o['name']}: glossy (GGX alpha {mat['roughness']}, Schlick F0 {mat['specular']}) replaced by a "
                         f"Lambertian of albedo {mat['specular']} in both renderers (Mitsuba has no height-correlated "
                         "Smith GGX with Schlick Fresnel)")
    return notes


def obj_with_world_xy_uv(src: Path, dst: Path, world_from_object, scale: float) -> None:
    """Copies our OBJ `src` to `dst` with a texture coordinate per vertex = its world (x, y) / scale."""
    import numpy as np

    lines = src.read_text().splitlines()
    verts = np.array([[float(t) for t in ln.split()[1:4]] for ln in lines if ln.startswith("v ")])
    world = verts @ world_from_object[:3, :3].T + world_from_object[:3, 3]
    uv = world[:, :2] / scale
    out = [ln for ln in lines if ln.startswith(("v ", "vn "))] + [f"vt {u:.9g} {v:.9g}" for u, v in uv]
    for ln in lines:
        if not ln.startswith("f "):
            continue
        corners = []
        for tok in ln.split()[1:]:
            parts = tok.split("/")
            if int(parts[0]) < 1:
                die(f"{src}: relative OBJ indices are not converted")
            vn = parts[2] if len(parts) == 3 else ""
            corners.append(f"{parts[0]}/{parts[0]}/{vn}" if vn else f"{parts[0]}/{parts[0]}")
        out.append("f " + " ".join(corners))
    dst.write_text("\n".join(out) + "\n")


def slab_sides_obj(dst: Path, half: list, centre: list) -> None:
    """An OBJ of the four sides and the bottom of an axis-aligned slab (the desk without its top),
    each face two triangles wound counter-clockwise seen from outside, with its normal."""
    import numpy as np

    hx, hy, hz = half
    c = np.array(centre, dtype=float)
    faces = [((1, 0, 0), (0, hy, 0), (0, 0, hz)), ((-1, 0, 0), (0, 0, hz), (0, hy, 0)),
             ((0, 1, 0), (0, 0, hz), (hx, 0, 0)), ((0, -1, 0), (hx, 0, 0), (0, 0, hz)),
             ((0, 0, -1), (0, hy, 0), (hx, 0, 0))]
    v, vn, f = [], [], []
    for k, (n, a, b) in enumerate(faces):
        n, a, b = (np.array(x, dtype=float) for x in (n, a, b))
        assert np.dot(np.cross(a, b), n) > 0
        o = c + n * np.array(half)
        v += [o - a - b, o + a - b, o + a + b, o - a + b]
        vn.append(n)
        i = 4 * k + 1
        f += [(i, i + 1, i + 2, k + 1), (i, i + 2, i + 3, k + 1)]
    text = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v] + [f"vn {x:g} {y:g} {z:g}" for x, y, z in vn]
    text += [f"f {a}//{n} {b}//{n} {c}//{n}" for a, b, c, n in f]
    dst.write_text("\n".join(text) + "\n")


def desk_shapes(mi, desk: dict, work: Path | None, desk_map: Path | None) -> dict:
    """Mitsuba shapes of our desk: a slab whose top is DESK_CONTACT_GAP below z = 0. A constant
    albedo: one `cube`. A texture: the top a `rectangle` with the map that desk_texture_exr baked
    (row 0 at +y, so its rows are flipped for Mitsuba's bitmap, whose v = 0 is row 0; the
    rectangle's uv = (x / size_x + 1/2, y / size_y + 1/2)), bilinear and clamped at the edges, and
    the sides and bottom an OBJ of the map's mean albedo (the camera sees at most a few side
    pixels; counted in regions())."""
    import numpy as np

    T = mi.ScalarTransform4f
    tex = desk["texture"]
    sx, sy, th = desk["size"][0], desk["size"][1], desk["thickness"]
    if tex["type"] == "constant":
        return {"desk": {
            "type": "cube",
            "to_world": T().translate([0, 0, -0.5 * th - DESK_CONTACT_GAP]).scale([0.5 * sx, 0.5 * sy, 0.5 * th]),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": tex["color"]}},
        }}
    if desk_map is None or work is None:
        die(f"desk texture {tex['type']}: needs the baked map (desk_texture_exr)")
    meta = json.loads(Path(f"{desk_map}.json").read_text())
    if abs(meta["size"][0] - sx) > 1e-6 or abs(meta["size"][1] - sy) > 1e-6:
        die(f"{desk_map} was baked for a desk of {meta['size']}, not {desk['size']}")
    rgb = np.ascontiguousarray(np.flipud(read_rgb(desk_map)).astype(np.float32))
    sides = work / "desk_sides.obj"
    slab_sides_obj(sides, [0.5 * sx, 0.5 * sy, 0.5 * th], [0, 0, -0.5 * th - DESK_CONTACT_GAP])
    return {
        "desk_top": {
            "type": "rectangle",
            "to_world": T().translate([0, 0, -DESK_CONTACT_GAP]).scale([0.5 * sx, 0.5 * sy, 1.0]),
            "bsdf": {"type": "diffuse", "reflectance": {
                "type": "bitmap", "bitmap": mi.Bitmap(rgb), "raw": True, "filter_type": "bilinear", "wrap_mode": "clamp"}},
        },
        "desk_sides": {
            "type": "obj", "filename": str(sides), "face_normals": True,
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": meta["mean"]}},
        },
    }


def object_shape(mi, o: dict, scene_dir: Path, work: Path | None, glass_only: bool) -> dict | None:
    """The Mitsuba shape of one of our objects (None: left out of a glass-only scene)."""
    T = mi.ScalarTransform4f
    mat = o["material"]
    if o.get("liquid"):
        die(f"object {o['name']}: liquids are not converted")
    pose = pose_matrix(o["world_from_object"])
    shape = {"type": "obj", "filename": str(scene_dir / "meshes" / f"{o['name']}.obj"), "to_world": T(pose.tolist())}
    if mat["type"] == "dielectric":
        shape["bsdf"] = {"type": "dielectric", "int_ior": float(mat["ior"]), "ext_ior": 1.0}
        if any(a > 0 for a in mat["absorption"]):
            # Beer-Lambert per metre (renderer/src/media.rs: exp(-a t), t in m; the scene is in m).
            # Mitsuba takes an RGB in [0, 1] times a scale.
            top = max(mat["absorption"])
            shape["interior"] = {"type": "homogeneous", "albedo": 0.0, "scale": float(top),
                                 "sigma_t": {"type": "rgb", "value": [a / top for a in mat["absorption"]]}}
        return shape
    if glass_only:
        return None
    tex = mat.get("texture", {})
    if mat["type"] == "diffuse" and tex["type"] == "constant":
        shape["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": tex["color"]}}
    elif mat["type"] == "diffuse" and tex["type"] == "checker":
        # Ours: colour a where floor(x / size) + floor(y / size) is even (world x, y of the hit).
        # Mitsuba's checkerboard: color0 where (frac(u) > 1/2) == (frac(v) > 1/2); with
        # (u, v) = (x, y) / (2 size) that is the same set.
        if work is None:
            die(f"object {o['name']}: a checker needs a work folder for its OBJ with UVs")
        uv_obj = work / f"{o['name']}_uv.obj"
        obj_with_world_xy_uv(Path(shape["filename"]), uv_obj, pose, 2 * tex["size"])
        shape["filename"], shape["flip_tex_coords"] = str(uv_obj), False
        shape["bsdf"] = {"type": "diffuse", "reflectance": {
            "type": "checkerboard", "color0": {"type": "rgb", "value": tex["a"]}, "color1": {"type": "rgb", "value": tex["b"]}}}
    else:
        die(f"object {o['name']}: material {mat['type']} {tex.get('type', '')} is not converted")
    return shape


def mitsuba_scene(mi, scene: dict, scene_dir: Path, sky_exr: Path, max_depth: int, glass_only: bool = False,
                  work: Path | None = None, desk_map: Path | None = None):
    import numpy as np

    T = mi.ScalarTransform4f
    cam = scene["rigs"][[r["name"] for r in scene["rigs"]].index("panoramic")]["cameras"][0]
    w, h = cam["width"], cam["height"]
    if abs(cam["fx"] - cam["fy"]) > 1e-3 * cam["fx"] or abs(cam["cx"] - w / 2) > 1e-3 or abs(cam["cy"] - h / 2) > 1e-3:
        die(f"camera {cam['name']}: only square pixels with a centred principal point are converted ({cam})")
    # OpenCV camera (x right, y down, z forward) -> Mitsuba camera (x left, y up, z forward).
    to_world = pose_matrix(cam["world_from_camera"]) @ np.diag([-1.0, -1.0, 1.0, 1.0])
    d: dict = {"type": "scene"}
    if not glass_only:
        d["integrator"] = {"type": "volpath", "max_depth": max_depth + 1}  # Mitsuba counts the camera vertex
        d["sensor"] = {
            "type": "perspective",
            "fov_axis": "x",
            "fov": math.degrees(2 * math.atan(0.5 * w / cam["fx"])),
            "near_clip": 1e-3,
            "far_clip": 100.0,
            "to_world": T(to_world.tolist()),
            "sampler": {"type": "independent"},
            "film": {
                "type": "hdrfilm",
                "width": w,
                "height": h,
                "pixel_format": "rgb",
                "component_format": "float32",
                "sample_border": True,  # ours samples a one-pixel ring beyond the border too
                "rfilter": {"type": "tent", "radius": 1.0},  # ours: the same tent, splatted into 2 x 2 pixels
            },
        }
        d.update(desk_shapes(mi, scene["desk"], work, desk_map))
        for i, l in enumerate(scene["lights"]):
            c, u, v = (np.array(l[k], dtype=float) for k in ("corner", "edge_u", "edge_v"))
            n = np.cross(u, v)
            m = np.eye(4)
            m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = 0.5 * u, 0.5 * v, n / np.linalg.norm(n), c + 0.5 * (u + v)
            d[f"light_{i}"] = {
                "type": "rectangle",
                "to_world": T(m.tolist()),
                # Ours: a light absorbs what hits it (the path ends); Mitsuba's default BSDF would reflect 50 %.
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}},
                "emitter": {"type": "area", "radiance": {"type": "rgb", "value": l["radiance"]}},
            }
        env = scene["environment"]
        if env["type"] not in ("sky", "uniform", "studio"):
            die(f"environment {env['type']}: only procedural environments are converted")
        d["sky"] = {"type": "envmap", "filename": str(sky_exr), "to_world": T(ENVMAP_TO_WORLD)}
    for o in scene["objects"]:
        shape = object_shape(mi, o, scene_dir, work, glass_only)
        if shape is not None:
            d[o["name"]] = shape
    return mi.load_dict(d), cam


def check_envmap(mi, scene, sky_exr: Path) -> float:
    """Largest relative difference between Mitsuba's envmap and our map's bilinear lookup (ours
    renderer/src/envmap.rs convention) over random directions away from the poles."""
    import numpy as np

    sky = read_rgb(sky_exr)
    hh, ww, _ = sky.shape
    emitter = [e for e in scene.emitters() if e.is_environment()][0]
    rng = np.random.default_rng(1)
    v = rng.normal(size=(2000, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v = v[np.abs(v[:, 2]) < 0.95]
    phi = np.mod(np.arctan2(v[:, 1], v[:, 0]), 2 * np.pi)
    theta = np.arccos(np.clip(v[:, 2], -1, 1))
    x = phi / (2 * np.pi) * ww - 0.5
    y = np.clip(theta / np.pi * hh - 0.5, 0, hh - 1)
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    xa, xb = x0.astype(int) % ww, (x0.astype(int) + 1) % ww
    ya, yb = y0.astype(int), np.minimum(y0.astype(int) + 1, hh - 1)
    ours = (sky[ya, xa] * (1 - fx) + sky[ya, xb] * fx) * (1 - fy) + (sky[yb, xa] * (1 - fx) + sky[yb, xb] * fx) * fy
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f, len(v))
    si.wi = mi.Vector3f(-v[:, 0], -v[:, 1], -v[:, 2])  # wi points back towards the scene
    mits = np.array(emitter.eval(si)).T
    return float(np.max(np.abs(mits - ours) / np.maximum(ours, 1e-3)))


def check_desk(mi, desk: dict, work: Path, desk_map: Path) -> dict:
    """Mitsuba's albedo of the desk top (a desk-only scene, rays straight down) at the map's probe
    points and at random points, against (a) a bilinear lookup of the map in our orientation (row 0
    at +y: a wrong orientation or texel offset differs by O(10 %)); (b) the exact albedo of
    Texture::eval at the probe points (the wood's rings end in steps, which a bilinear lookup of
    texel means smooths over about a texel: large at a few points, about zero on average); (c)
    the exact mean over 2 x 2 mm around each probe (about a pixel's footprint), against Mitsuba's
    mean over the same 32 x 32 points (what the bake costs at the scale of a pixel)."""
    import drjit as dr
    import numpy as np

    meta = json.loads(Path(f"{desk_map}.json").read_text())
    scene = mi.load_dict({"type": "scene", **desk_shapes(mi, desk, work, desk_map)})
    sx, sy = meta["size"]
    (dx, dy), hh, ww = meta["texel"], meta["height"], meta["width"]
    probes = np.array([p["xy"] for p in meta["probes"]], dtype=float)
    exact = np.array([p["albedo"] for p in meta["probes"]], dtype=float)
    exact_2mm = np.array([p["mean_2mm"] for p in meta["probes"]], dtype=float)
    rng = np.random.default_rng(2)
    sub = ((np.arange(32) + 0.5) / 32 - 0.5) * 2e-3
    square = np.stack(np.meshgrid(sub, sub), -1).reshape(-1, 2)  # 32 x 32 offsets, x fastest
    squares = (probes[:, None, :] + square[None]).reshape(-1, 2)
    pts = np.concatenate([probes, rng.uniform([-0.5 * sx, -0.5 * sy], [0.5 * sx, 0.5 * sy], (4000, 2)), squares])
    ray = mi.Ray3f(mi.Point3f(pts[:, 0], pts[:, 1], np.full(len(pts), 0.1)), mi.Vector3f(0, 0, -1))
    si = scene.ray_intersect(ray)
    valid = np.array(si.is_valid())
    if not valid.all():
        die(f"desk check: {int((~valid).sum())} of {len(pts)} rays straight down missed the desk top")
    mits = np.array(si.bsdf().eval_diffuse_reflectance(si)).T
    dr.eval()
    img = read_rgb(desk_map)
    x = np.clip((pts[:, 0] + 0.5 * sx) / dx - 0.5, 0, ww - 1)
    y = np.clip((0.5 * sy - pts[:, 1]) / dy - 0.5, 0, hh - 1)
    x0, y0 = np.minimum(np.floor(x).astype(int), ww - 2), np.minimum(np.floor(y).astype(int), hh - 2)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    ours = (img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx) * (1 - fy) + (img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx) * fy
    rel = np.abs(mits - ours) / np.maximum(ours, 1e-3)
    rel_exact = np.abs(mits[: len(probes)] - exact) / np.maximum(exact, 1e-3)
    mits_2mm = mits[len(pts) - len(squares):].reshape(len(probes), -1, 3).mean(1)
    rel_2mm = np.abs(mits_2mm - exact_2mm) / np.maximum(exact_2mm, 1e-3)
    return {"texel_mm": [dx * 1e3, dy * 1e3], "supersample": meta["supersample"], "map": [ww, hh], "points": len(pts),
            "max_rel_vs_bilinear": float(rel.max()), "probes": len(probes),
            "max_rel_vs_exact": float(rel_exact.max()), "mean_rel_vs_exact": float(rel_exact.mean()),
            "max_rel_2mm": float(rel_2mm.max()), "mean_rel_2mm": float(rel_2mm.mean()),
            "mean_signed_rel_2mm": (mits_2mm / exact_2mm - 1).mean(0).tolist()}


def check_checker(mi, o: dict, scene_dir: Path, work: Path) -> dict:
    """Mitsuba's albedo of a checker object (alone in a scene) at random hit points against our
    Texture::eval rule at the same world points; points within 1e-5 m of a square's edge are
    left out (float rounding)."""
    import numpy as np

    tex = o["material"]["texture"]
    scene = mi.load_dict({"type": "scene", "o": object_shape(mi, o, scene_dir, work, False)})
    bb = scene.bbox()
    lo, hi = np.array(bb.min), np.array(bb.max)
    c, r = 0.5 * (lo + hi), np.linalg.norm(hi - lo)
    rng = np.random.default_rng(3)
    n = 20000
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = np.abs(d[:, 2])  # from above and around: what a camera over the desk sees
    origin = c + 2 * r * d
    target = lo + rng.uniform(size=(n, 3)) * (hi - lo)
    w = target - origin
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    si = scene.ray_intersect(mi.Ray3f(mi.Point3f(*origin.T), mi.Vector3f(*w.T)))
    valid = np.array(si.is_valid())
    p = np.array(si.p).T[valid]
    mits = np.array(si.bsdf().eval_diffuse_reflectance(si)).T[valid]
    size = tex["size"]
    q = p[:, :2] / size
    even = (np.floor(q[:, 0]) + np.floor(q[:, 1])) % 2 == 0
    ours = np.where(even[:, None], np.array(tex["a"]), np.array(tex["b"]))
    edge = np.abs(q - np.round(q)).min(1) * size < 1e-5
    bad = (np.abs(mits - ours).max(1) > 1e-5) & ~edge
    return {"hits": int(valid.sum()), "near_edge": int(edge.sum()), "mismatches": int(bad.sum())}


def render_mitsuba(mi, dr, scene, spp: int, seed: int) -> tuple:
    """Returns (linear RGB, seconds in Dr.Jit's kernels (wall, without JIT compilation), wall
    seconds of mi.render and the readback, CPU seconds of this process over the same)."""
    import numpy as np

    dr.kernel_history()  # clear
    t0, c0 = time.perf_counter(), time.process_time()
    img = mi.render(scene, spp=spp, seed=seed)
    arr = np.array(img, dtype=np.float64)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    kernels = sum(k.get("execution_time", 0.0) for k in dr.kernel_history()) / 1e3
    return arr[..., :3], kernels, wall, cpu


# ---------------------------------------------------------------------------------------------
# Regions and statistics


def regions(mi, scene_json: Path, scene: dict, scene_dir: Path, view_dir: Path):
    """Boolean masks: all pixels, glass pixels (first surface a glass object: any dielectric),
    glass-shadow pixels (the first surface is the desk top and, for at least one light, at least
    half of 16 points spread over that light are hidden from it by glass; opaque objects are left
    out of the test). Also returns the number of pixels whose first surface is a side of the desk."""
    import numpy as np

    from PIL import Image

    mask = np.array(Image.open(view_dir / "mask" / "view_000.png")).astype(np.int64)
    depth = read_exr(view_dir / "depth" / "view_000.exr")["Z"].astype(np.float64)
    glass_ids = [o["id"] for o in scene["objects"] if o["material"]["type"] == "dielectric"]
    glass = np.isin(mask, glass_ids)
    glass_scene, cam = mitsuba_scene(mi, scene, scene_dir, Path("unused"), 24, glass_only=True)
    h, w = depth.shape
    yy, xx = np.mgrid[0:h, 0:w]
    pc = np.stack([(xx + 0.5 - cam["cx"]) / cam["fx"], (yy + 0.5 - cam["cy"]) / cam["fy"], np.ones_like(depth)], -1) * depth[..., None]
    m = pose_matrix(cam["world_from_camera"])
    pw = pc @ m[:3, :3].T + m[:3, 3]
    desk = (mask == 0) & (depth > 0) & (np.abs(pw[..., 2]) < 1e-3)
    desk_side = int(((mask == 0) & (depth > 0) & (pw[..., 2] <= -1e-3)).sum())
    pts = desk.reshape(-1)
    origins = pw.reshape(-1, 3)[pts] + np.array([0, 0, 2e-4])
    in_shadow = np.zeros(len(origins), bool)
    for light in scene["lights"]:
        c, u, v = (np.array(light[k]) for k in ("corner", "edge_u", "edge_v"))
        hidden = np.zeros(len(origins))
        for a in (0.125, 0.375, 0.625, 0.875):
            for b in (0.125, 0.375, 0.625, 0.875):
                target = c + a * u + b * v
                dvec = target - origins
                dist = np.linalg.norm(dvec, axis=1)
                dvec /= dist[:, None]
                ray = mi.Ray3f(mi.Point3f(*origins.T), mi.Vector3f(*dvec.T))
                ray.maxt = mi.Float(dist)
                hidden += np.array(glass_scene.ray_test(ray), dtype=float)
        in_shadow |= hidden >= 8
    shadow = np.zeros(h * w, bool)
    shadow[np.flatnonzero(pts)] = in_shadow
    return {"all": np.ones((h, w), bool), "glass": glass, "glass shadow": shadow.reshape(h, w)}, desk_side


def relmse(x, ref, region, ref_var=None) -> float:
    """relMSE of x against ref over region; minus the reference's own noise when its per-pixel
    variance ref_var is given (so that it estimates E|x - truth|^2 / (truth^2 + EPS))."""
    d = (x - ref) ** 2
    if ref_var is not None:
        d = d - ref_var
    return float(((d / (ref ** 2 + EPS))[region]).mean())


def time_to(levels: list, target: float) -> float:
    """Seconds to reach relMSE `target`, interpolated log-log between (seconds, relMSE) levels
    (extrapolated along the nearest segment outside them)."""
    pts = sorted(levels)
    segs = list(zip(pts, pts[1:]))
    (t0, e0), (t1, e1) = segs[0] if target >= pts[0][1] else segs[-1]
    for (a0, f0), (a1, f1) in segs:
        if min(f0, f1) <= target <= max(f0, f1):
            (t0, e0), (t1, e1) = (a0, f0), (a1, f1)
            break
    if e0 <= 0 or e1 <= 0 or e0 == e1:
        return float("nan")
    s = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
    return math.exp(math.log(t0) + s * (math.log(t1) - math.log(t0)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("/tmp/gg-mitsuba"), help="work folder (renders, spec, sky map, results.json)")
    ap.add_argument("--scene", choices=sorted(SPECS), default="cup_mug",
                    help="cup_mug: a cup and a mug on a plain desk (default); default: the default benchmark scene, one view")
    ap.add_argument("--desk-texel-mm", type=float, default=0.25, help="texel of the baked desk-top map for Mitsuba (textured desks only)")
    ap.add_argument("--threads", type=int, default=2, help="threads of both renderers (RAYON_NUM_THREADS, dr.set_thread_count)")
    ap.add_argument("--spp", default="16,64,256", help="spp levels of the error curve")
    ap.add_argument("--ref-spp", type=int, default=1024, help="spp of each of the two references per renderer and mode")
    ap.add_argument("--lift-mm", type=float, default=1.0, help="lift every object this far off the desk (Mitsuba cannot resolve the 10 um contact gap)")
    ap.add_argument("--no-build", action="store_true", help="do not run cargo build (use the binaries in CARGO_TARGET_DIR or target/)")
    args = ap.parse_args()
    mi, dr = import_mitsuba(args.threads)
    import numpy as np

    levels = [int(s) for s in args.spp.split(",")]
    gg, sky_bin, desk_bin = build(args.no_build)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.toml").write_text(SPECS[args.scene]())
    scene_dir = out / "scene"
    run([str(gg), "scene", "--scene", str(out / "spec.toml"), "--out", str(scene_dir), "--force"])
    scene_json = scene_dir / "scene.json"
    scene = json.loads(scene_json.read_text())
    # Lift the glass off the desk (both renderers read this scene.json): Mitsuba offsets a ray's
    # origin by about 1e-4 m (its RayEpsilon scaled by the coordinates), so from the desk it
    # would step through a glass base 10 um above it unseen and break the glass's media.
    for o in scene["objects"]:
        o["world_from_object"]["translation"][2] += args.lift_mm * 1e-3
    notes = convert_materials(scene)
    scene_json.write_text(json.dumps(scene, indent=2))
    print(f"scene {args.scene}: {len(scene['objects'])} objects, {len(scene['lights'])} lights, desk texture {scene['desk']['texture']['type']}")
    for n in notes:
        print(f"  replaced: {n}")
    max_depth = scene["render"]["max_depth"]
    sky_exr = out / "sky.exr"
    run([str(sky_bin), str(scene_json), str(sky_exr), "2048"])
    work = out / "mitsuba"
    work.mkdir(exist_ok=True)
    desk_map = None
    if scene["desk"]["texture"]["type"] != "constant":
        desk_map = out / "desk.exr"
        print(run([str(desk_bin), str(scene_json), str(desk_map), str(args.desk_texel_mm)]).strip())
    t_start = time.perf_counter()

    mscene, cam = mitsuba_scene(mi, scene, scene_dir, sky_exr, max_depth, work=work, desk_map=desk_map)
    env_err = check_envmap(mi, mscene, sky_exr)
    print(f"envmap orientation check: max relative difference {env_err:.2e} (Mitsuba vs our lat-long lookup)")
    # A wrong orientation differs by O(1); Mitsuba's texel layout (an extra wrap-around column)
    # shifts the bilinear lookup by under a texel, about 1 % on the windows' slopes.
    if env_err > 5e-2:
        die("Mitsuba's envmap does not match our lat-long convention")
    checks: dict = {"envmap_max_rel": env_err}
    if desk_map is not None:
        c = checks["desk"] = check_desk(mi, scene["desk"], work, desk_map)
        print(f"desk map check ({c['map'][0]} x {c['map'][1]} texels of {c['texel_mm'][0]:.3f} x {c['texel_mm'][1]:.3f} mm): "
              f"Mitsuba vs a bilinear lookup of the map in our orientation, max relative difference {c['max_rel_vs_bilinear']:.2e} "
              f"at {c['points']} points; vs the exact texture at {c['probes']} probes: max {c['max_rel_vs_exact']:.2e}, "
              f"mean {c['mean_rel_vs_exact']:.2e}; 2 x 2 mm means: max {c['max_rel_2mm']:.2e}, mean {c['mean_rel_2mm']:.2e}, "
              f"signed mean (R, G, B) " + " ".join(f"{x:+.1e}" for x in c["mean_signed_rel_2mm"]))
        if c["max_rel_vs_bilinear"] > 1e-2:
            die("Mitsuba's desk bitmap does not match our orientation of the map")
    for o in scene["objects"]:
        if o["material"]["type"] == "diffuse" and o["material"]["texture"]["type"] == "checker":
            c = checks[o["name"]] = check_checker(mi, o, scene_dir, work)
            print(f"checker check {o['name']}: {c['mismatches']} of {c['hits']} random hits differ from our rule "
                  f"({c['near_edge']} within 10 um of an edge left out)")
            if c["mismatches"] > 1e-3 * c["hits"]:
                die(f"Mitsuba's checkerboard on {o['name']} does not match ours")

    results: dict = {"scene": args.scene, "replaced": notes, "checks": checks, "load_average_at_start": os.getloadavg(),
                     "threads": args.threads, "levels": levels, "ref_spp": args.ref_spp, "renders": {}}
    images: dict = {}

    def record(name: str, spp: int, seed: int, img, seconds: float, extra: dict) -> None:
        images[(name, spp, seed)] = img
        results["renders"][f"{name}/{spp}/{seed}"] = {"spp": spp, "seed": seed, "seconds": seconds, **extra}
        print(f"  {name:12s} {spp:5d} spp seed {seed}: {seconds:8.2f} s", flush=True)

    # Mitsuba: a warm-up render per curve level compiles its kernels (a new spp may recompile), so
    # that the timed renders' wall and CPU seconds hold no compilation.
    print(f"Mitsuba {mi.__version__} llvm_ad_rgb volpath and ours (glassgrasp render --clamp 0), "
          f"{args.threads} threads each, interleaved so that other load on the machine hits both alike", flush=True)
    for spp in levels:
        render_mitsuba(mi, dr, mscene, spp, 99)
    runs = [(s, 1) for s in levels] + [(args.ref_spp, 1001), (args.ref_spp, 1002)]
    for spp, seed in runs:
        img, secs, wall, cpu = render_mitsuba(mi, dr, mscene, spp, seed)
        record("mitsuba", spp, seed, img, secs, {"process_seconds": wall, "cpu_seconds": cpu})
        for name, exact in (("transparent", False), ("exact", True)):
            img, secs, wall, cpu = render_ours(gg, scene_json, out / "renders" / f"{name}_{spp}_{seed}", spp, seed, exact, args.threads)
            record(name, spp, seed, img, secs, {"process_seconds": wall, "cpu_seconds": cpu})
    view_dir = out / "renders" / f"exact_{args.ref_spp}_1001" / "panoramic"
    reg, desk_side = regions(mi, scene_json, scene, scene_dir, view_dir)
    results["region_pixels"] = {k: int(v.sum()) for k, v in reg.items()}
    results["desk_side_pixels"] = desk_side
    write_pictures(out, images, reg, args.ref_spp)

    names = ["mitsuba", "transparent", "exact"]
    refs, ref_var, floor = {}, {}, {}
    for n in names:
        a, b = images[(n, args.ref_spp, 1001)], images[(n, args.ref_spp, 1002)]
        refs[n] = 0.5 * (a + b)
        ref_var[n] = 0.25 * (a - b) ** 2  # variance of the mean of the two, per pixel and channel
        floor[n] = {k: relmse(a, b, r) for k, r in reg.items()}  # two independent refs: 2 x their variance
    results["ref_floor"] = floor

    # relMSE table: against the own reference and against the other renderer's (reference noise removed).
    table = {}
    for n in names:
        others = ["transparent", "exact"] if n == "mitsuba" else ["mitsuba"]
        for spp in levels + [args.ref_spp]:
            seeds = [1] if spp != args.ref_spp else [1001]
            img = images[(n, spp, seeds[0])]
            t = results["renders"][f"{n}/{spp}/{seeds[0]}"]["seconds"]
            row = {"seconds": t, "cpu_seconds": results["renders"][f"{n}/{spp}/{seeds[0]}"]["cpu_seconds"]}
            for k, r in reg.items():
                if spp == args.ref_spp:
                    row[f"own/{k}"] = floor[n][k] / 2  # one reference against the other: 2 x variance
                else:
                    row[f"own/{k}"] = relmse(img, refs[n], r, ref_var[n])
                for o in others:
                    row[f"vs {o}/{k}"] = relmse(img, refs[o], r, ref_var[o])
            table[f"{n}/{spp}"] = row
    results["relmse"] = table

    # Agreement of the references: relMSE between the two renderers' references against what
    # noise alone would give (each reference is the mean of two: floor / 4 each).
    agree = {}
    for n in ("transparent", "exact"):
        agree[n] = {k: {"cross": relmse(refs[n], refs["mitsuba"], r),
                        "noise_only": floor[n][k] / 4 + floor["mitsuba"][k] / 4} for k, r in reg.items()}
    results["reference_agreement"] = agree

    # Bias of the region means, ours / Mitsuba - 1 per RGB channel, with 2-sigma noise.
    bias = {}
    for n in ("transparent", "exact"):
        bias[n] = {}
        for k in ("glass", "glass shadow", "all"):
            r = reg[k]
            mo, mm = refs[n][r].mean(0), refs["mitsuba"][r].mean(0)
            var = (ref_var[n][r].sum(0) + ref_var["mitsuba"][r].sum(0)) / r.sum() ** 2
            bias[n][k] = {"ratio_minus_1": (mo / mm - 1).tolist(), "two_sigma": (2 * np.sqrt(var) / mm).tolist(),
                          "ours": mo.tolist(), "mitsuba": mm.tolist()}
    results["bias"] = bias

    # Time to equal relMSE: the target is Mitsuba's relMSE at the middle curve level. "wall":
    # ours' tracing seconds against Mitsuba's kernel seconds; "cpu": CPU seconds of the processes.
    mid = levels[len(levels) // 2]
    tte = {}
    for clock in ("seconds", "cpu_seconds"):
        for k in ("all", "glass"):
            target = table[f"mitsuba/{mid}"][f"own/{k}"]

            def curve(n, key):
                return [(table[f"{n}/{s}"][clock], table[f"{n}/{s}"][key]) for s in levels]

            t_m = time_to(curve("mitsuba", f"own/{k}"), target)
            entry = {"target_relmse": target, "mitsuba_s": t_m}
            for n in ("transparent", "exact"):
                t_o = time_to(curve(n, f"own/{k}"), target)
                t_x = time_to(curve(n, f"vs mitsuba/{k}"), target)
                entry[n] = {"own_ref_s": t_o, "ratio_own_ref": t_o / t_m, "mitsuba_ref_s": t_x, "ratio_mitsuba_ref": t_x / t_m}
            tte[f"{'wall' if clock == 'seconds' else 'cpu'}/{k}"] = entry
    results["time_to_equal_relmse"] = tte
    results["total_seconds"] = time.perf_counter() - t_start
    results["machine"] = {"cpus": os.cpu_count(), "cpu": cpu_name(), "mitsuba": mi.__version__}
    (out / "results.json").write_text(json.dumps(results, indent=1))
    report(results, names, levels, args.ref_spp)


def write_pictures(out: Path, images: dict, reg: dict, ref_spp: int) -> None:
    """compare.png: the references (ours transparent, ours exact, Mitsuba; sRGB), the differences
    ours - Mitsuba (grey = 0, x4) and the regions; and the references as EXR."""
    import numpy as np
    import OpenEXR
    from PIL import Image

    ref = {n: 0.5 * (images[(n, ref_spp, 1001)] + images[(n, ref_spp, 1002)]) for n in ("transparent", "exact", "mitsuba")}
    for n, img in ref.items():
        with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION}, {"RGB": img.astype(np.float32)}) as f:
            f.write(str(out / f"reference_{n}.exr"))

    def srgb(x):
        x = np.clip(x, 0, 1)
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)

    regions_rgb = np.stack([reg["glass"], reg["glass shadow"], np.zeros_like(reg["glass"])], -1).astype(float)
    top = np.concatenate([srgb(ref["transparent"]), srgb(ref["exact"]), srgb(ref["mitsuba"])], 1)
    bottom = np.concatenate([np.clip(0.5 + 4 * (ref[n] - ref["mitsuba"]), 0, 1) for n in ("transparent", "exact")] + [regions_rgb], 1)
    Image.fromarray((np.concatenate([top, bottom], 0) * 255).astype(np.uint8)).save(out / "compare.png")


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def report(res: dict, names: list, levels: list, ref_spp: int) -> None:
    print()
    print(f"machine: {res['machine']['cpu']}, {res['machine']['cpus']} CPUs; both renderers on {res['threads']} threads")
    print(f"scene {res['scene']}; region pixels: {res['region_pixels']}; desk side seen directly: {res['desk_side_pixels']} pixels")
    for n in res["replaced"]:
        print(f"replaced in both renderers: {n}")
    print("\nrelMSE (reference noise removed; the last row of each renderer: one reference against the other / 2)")
    print(f"{'renderer':12s} {'spp':>5s} {'s':>7s} {'cpu s':>7s} | {'own all':>9s} {'own glass':>9s} {'own shad':>9s} | {'x all':>9s} {'x glass':>9s} {'x shad':>9s}")
    for n in names:
        for spp in levels + [ref_spp]:
            r = res["relmse"][f"{n}/{spp}"]
            xk = "vs transparent" if n == "mitsuba" else "vs mitsuba"
            print(f"{n:12s} {spp:5d} {r['seconds']:7.2f} {r['cpu_seconds']:7.2f} | {r['own/all']:9.5f} {r['own/glass']:9.5f} {r['own/glass shadow']:9.5f} |"
                  f" {r[xk + '/all']:9.5f} {r[xk + '/glass']:9.5f} {r[xk + '/glass shadow']:9.5f}")
        if n == "mitsuba":
            print(f"{'':12s} (x = against ours transparent; against ours exact: "
                  + ", ".join(f"{s} spp {res['relmse'][f'mitsuba/{s}']['vs exact/all']:.5f}" for s in levels) + ")")
    print("\nreference agreement, relMSE of our reference against Mitsuba's (noise alone would give):")
    for n, a in res["reference_agreement"].items():
        print(f"  {n:12s} " + ", ".join(f"{k} {v['cross']:.5f} ({v['noise_only']:.5f})" for k, v in a.items()))
    print("\nbias of region means, ours / Mitsuba - 1 (R, G, B), +- 2 sigma of reference noise:")
    for n, b in res["bias"].items():
        for k, v in b.items():
            print(f"  {n:12s} {k:13s} " + " ".join(f"{x * 100:+6.2f}%" for x in v["ratio_minus_1"])
                  + "  +- " + " ".join(f"{x * 100:.2f}%" for x in v["two_sigma"]))
    print("\ntime to equal relMSE (log-log between spp levels; target: Mitsuba's relMSE at the middle level):")
    for k, t in res["time_to_equal_relmse"].items():
        print(f"  {k}: target {t['target_relmse']:.5f}, Mitsuba {t['mitsuba_s']:.2f} s")
        for n in ("transparent", "exact"):
            v = t[n]
            print(f"    ours {n:12s} {v['own_ref_s']:7.2f} s = {v['ratio_own_ref']:.2f} x Mitsuba (own reference);"
                  f" {v['mitsuba_ref_s']:7.2f} s = {v['ratio_mitsuba_ref']:.2f} x (against Mitsuba's reference)")
    print(f"\ntotal {res['total_seconds'] / 60:.1f} min; load average at the end {os.getloadavg()}; results.json written")


if __name__ == "__main__":
    main()
