"""Renders docs/images/mitsuba-twill.png: a 2/1 twill sphere on a grey floor under the sun
and a uniform sky, in Mitsuba 3 with the woven plugin (llvm_ad_rgb).

    python python/examples/picture.py [OUT.png] [RES] [SPP]    # defaults 320, 64
"""

import math
import sys
import time
from pathlib import Path

import numpy as np
import mitsuba as mi

mi.set_variant("llvm_ad_rgb")
import woven  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
WEAVE = """
[weave]
preset = "twill"
over = 2
under = 1
[cell]
ends_per_cm = 12
picks_per_cm = 12
[[yarn]]
radius = 0.23
albedo = "#3b5b92"
[bake]
theta_bins = 9
phi_bins = 24
u_cells = 4
v_cells_per_crossing = 2
photons = 2000
"""


def main(out, res, spp):
    work = ROOT / "target" / "woven-picture"
    work.mkdir(parents=True, exist_ok=True)
    weave = work / "twill.toml"
    weave.write_text(WEAVE)
    sys.path.insert(0, str(ROOT / "python" / "tests"))
    import scenes

    obj = work / "sphere.obj"
    scenes.write_sphere_obj(obj, 96, 192)
    fov = 30.0
    h = 512
    env = np.zeros((h, 2 * h, 3), np.float32)
    env[: h // 2] = (0.15, 0.18, 0.24)
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": 6},
        "sensor": {
            "type": "perspective", "fov": fov,
            "to_world": T().look_at(origin=[0, -4.2, 2.2], target=[0, 0, 0.1], up=[0, 0, 1]),
            "film": {"type": "hdrfilm", "width": res, "height": res},
            "sampler": {"type": "stratified", "sample_count": spp},
        },
        "sphere": {
            "type": "obj", "filename": str(obj), "flip_tex_coords": False,
            "bsdf": {"type": "woven", "filename": str(weave), "tiles_u": 60.0, "tiles_v": 30.0,
                     "model": "auto", "pixel_angle": math.radians(fov) / res},
        },
        "floor": {
            "type": "rectangle", "to_world": T().translate([0, 0, -1]) @ T().scale(40),
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.45, 0.42, 0.38]}},
        },
        "sun": {"type": "directional", "direction": [-0.45, 0.4, -0.8],
                "irradiance": {"type": "rgb", "value": [4.0, 3.85, 3.6]}},
        "sky": {"type": "envmap", "bitmap": mi.Bitmap(env), "to_world": T().rotate([1, 0, 0], 90)},
    })
    t0 = time.perf_counter()
    img = mi.render(scene)
    print(f"rendered {res} x {res}, {spp} spp in {time.perf_counter() - t0:.1f} s")
    mi.util.write_bitmap(str(out), img)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "docs/images/mitsuba-twill.png"),
         int(sys.argv[2]) if len(sys.argv) > 2 else 320, int(sys.argv[3]) if len(sys.argv) > 3 else 64)
