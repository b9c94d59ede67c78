"""The test scenes, rendered by Mitsuba with the woven plugin in a process of their own (a
JIT backend that fails takes the process down with it, not pytest). Prints one JSON line.

    python scenes.py quad VARIANT TABLE THETA_L PHI_L THETA_V PHI_V RES SPP
    python scenes.py sphere VARIANT TABLE OBJ RES SPP [PNG]
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

#: The sphere scene's sun (towards it, irradiance 1), its uniform sky over the upper
#: hemisphere, the orthographic camera and the tiling: clothrender's scene in
#: ``sphere_scene_toml`` says the same.
SUN = (0.4, -0.5, 0.75)
SKY = 0.08
CAMERA = ((0.0, -3.0, 1.6), 2.3)
SPHERE_TILES = (48.0, 24.0)


def direction(theta_deg: float, phi_deg: float) -> list[float]:
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)]


def quad(mi, table, light, view, res, spp, tiles=40.0, cells=8):
    """A 2 x 2 quad under a directional light of irradiance 1, seen by an orthographic
    camera along ``view`` whose image covers exactly ``cells`` x ``cells`` weave cells."""
    cell = 2.0 / tiles  # the rectangle's UV unit spans 2 world units
    theta_v = math.acos(view[2])
    # View in the xz plane: the image's width lies across x, foreshortened by cos(theta).
    sx, sy = cells * cell * math.cos(theta_v) / 2, cells * cell / 2
    T = mi.ScalarTransform4f
    return mi.load_dict(
        {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": 3},
            "sensor": {
                "type": "orthographic",
                "to_world": T().look_at(origin=[3 * x for x in view], target=[0, 0, 0], up=[0, 1, 0])
                @ T().scale([sx, sy, 1]),
                "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                "sampler": {"type": "stratified", "sample_count": spp},
            },
            "quad": {
                "type": "rectangle",
                "bsdf": {"type": "woven", "filename": table, "tiles": tiles, "model": "yarn"},
            },
            "sun": {
                "type": "directional",
                "direction": [-x for x in light],
                "irradiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]},
            },
        }
    )


def write_sphere_obj(path, rings=48, segments=96):
    """A unit UV sphere: u around z (0..1 over 2 pi), v from the south pole to the north."""
    lines = []
    for i in range(rings + 1):
        v = i / rings
        theta = math.pi * (1.0 - v)
        for j in range(segments + 1):
            u = j / segments
            phi = 2 * math.pi * u
            x, y, z = math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)
            lines.append(f"v {x:.6f} {y:.6f} {z:.6f}")
            lines.append(f"vt {u:.6f} {v:.6f}")
    w = segments + 1
    for i in range(rings):
        for j in range(segments):
            a, b, c, d = i * w + j + 1, i * w + j + 2, (i + 1) * w + j + 2, (i + 1) * w + j + 1
            lines.append(f"f {a}/{a} {b}/{b} {c}/{c}")
            lines.append(f"f {a}/{a} {c}/{c} {d}/{d}")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def sphere_scene_toml(table, obj, res, spp, exr):
    """clothrender's scene of the sphere: the same camera, sun, sky and tiling as
    ``sphere``; yarns traced everywhere (no footprint blending, as the plugin's ``yarn``)."""
    (cx, cy, cz), width = CAMERA
    return f"""
[camera]
projection = "orthographic"
position = [{cx}, {cy}, {cz}]
look_at = [0.0, 0.0, 0.0]
view_width = {width}
width = {res}
height = {res}
samples = {spp}

[output]
exr = {json.dumps(str(exr))}

[materials.cloth]
type = "cloth"
table = {json.dumps(str(table))}
tiles = [{SPHERE_TILES[0]}, {SPHERE_TILES[1]}]

[[mesh]]
obj = {json.dumps(str(obj))}
material = "cloth"

[sun]
direction = [{SUN[0]}, {SUN[1]}, {SUN[2]}]
irradiance = 1.0

[sky]
model = "uniform"
radiance = [{SKY}, {SKY}, {SKY}]

[render]
footprint = false
"""


def sphere(mi, table, obj, res, spp, model="yarn"):
    """The twill sphere under the sun and a uniform sky over the upper hemisphere (an
    environment map black below the horizon), ``volpath`` so that shadow rays cross the
    cloth's gaps as clothrender's do."""
    h = 512
    env = np.zeros((h, 2 * h, 3), np.float32)
    env[: h // 2] = SKY
    T = mi.ScalarTransform4f
    (cx, cy, cz), width = CAMERA
    sun = np.array(SUN) / np.linalg.norm(SUN)
    return mi.load_dict(
        {
            "type": "scene",
            "integrator": {"type": "volpath", "max_depth": 8},
            "sensor": {
                "type": "orthographic",
                "to_world": T().look_at(origin=[cx, cy, cz], target=[0, 0, 0], up=[0, 0, 1])
                @ T().scale([width / 2, width / 2, 1]),
                "film": {"type": "hdrfilm", "width": res, "height": res, "rfilter": {"type": "box"}},
                "sampler": {"type": "stratified", "sample_count": spp},
            },
            "sphere": {
                "type": "obj",
                "filename": str(obj),
                "flip_tex_coords": False,
                "bsdf": {"type": "woven", "filename": str(table), "tiles_u": SPHERE_TILES[0],
                         "tiles_v": SPHERE_TILES[1], "model": model},
            },
            "sun": {
                "type": "directional",
                "direction": (-sun).tolist(),
                "irradiance": {"type": "rgb", "value": [1.0, 1.0, 1.0]},
            },
            # Mitsuba's environment maps have +y up: turn it to +z.
            "sky": {"type": "envmap", "bitmap": mi.Bitmap(env), "to_world": T().rotate([1, 0, 0], 90)},
        }
    )


def main(argv):
    import mitsuba as mi

    what, variant = argv[1], argv[2]
    mi.set_variant(variant)
    import woven  # noqa: F401  (registers the plugin)

    if what == "quad":
        table = argv[3]
        tl, pl, tv, pv = map(float, argv[4:8])
        res, spp = int(argv[8]), int(argv[9])
        light, view = direction(tl, pl), direction(tv, pv)
        scene = quad(mi, table, light, view, res, spp)
        extra = {"brdf": woven.Cloth(table).brdf(tuple(light), tuple(view), 128)[0]}
    else:
        table, obj = argv[3], argv[4]
        res, spp = int(argv[5]), int(argv[6])
        scene = sphere(mi, table, obj, res, spp)
        extra = {}
    t0 = time.perf_counter()
    img = mi.render(scene)
    a = np.array(img, dtype=np.float64)
    seconds = time.perf_counter() - t0
    if what == "sphere" and len(argv) > 7:
        mi.util.write_bitmap(argv[7], img)
    mean = a.reshape(-1, a.shape[-1])[:, :3].mean(axis=0).tolist()
    print(json.dumps({"mean": mean, "seconds": seconds, "samples": res * res * spp, **extra}))


if __name__ == "__main__":
    main(sys.argv)
