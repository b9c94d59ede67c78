"""The woven plugin in Mitsuba 3: the image of a quad against clothbake brdf, the sphere
against clothrender, the batch against single lanes, and the parameters' errors."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent
ROOT = HERE.parent.parent

#: A 2/1 twill on coarse direction and surface grids: bakes in about a second.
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
theta_bins = 3
phi_bins = 8
u_cells = 4
v_cells_per_crossing = 2
photons = 500
"""


@pytest.fixture(scope="session")
def table(tmp_path_factory) -> str:
    import woven._woven as native

    weave = tmp_path_factory.mktemp("weave") / "twill.toml"
    weave.write_text(WEAVE)
    return str(native.table_for(weave))


def run_scene(*args) -> dict:
    """``scenes.py`` in its own process: its JSON line, or a skip where the JIT backend
    cannot run here (Dr.Jit's LLVM backend needs a libLLVM it can compile for)."""
    p = subprocess.run(
        [sys.executable, str(HERE / "scenes.py"), *map(str, args)],
        capture_output=True,
        text=True,
        cwd=HERE,
    )
    if p.returncode != 0:
        err = p.stderr.strip()
        if args[1].startswith("llvm") and ("LLVM" in err or "llvm" in err):
            pytest.skip(f"Dr.Jit's LLVM backend cannot run here: {err.splitlines()[0][:200]}")
        raise AssertionError(f"scenes.py {' '.join(map(str, args))} failed:\n{err[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


PAIRS = [(30.0, 20.0, 40.0, 0.0), (60.0, 200.0, 20.0, 0.0)]


@pytest.mark.parametrize("variant,res,spp", [("scalar_rgb", 48, 16), ("llvm_ad_rgb", 96, 16)])
@pytest.mark.parametrize("pair", PAIRS)
def test_quad_image_mean_is_clothbake_brdf(table, variant, res, spp, pair):
    """A quad under a directional light of irradiance 1, seen by an orthographic camera
    whose image covers exactly 8 x 8 weave cells: the image mean is clothbake brdf's
    cell-averaged reflectance at the same pair within 1%, per colour."""
    r = run_scene("quad", variant, table, *pair, res, spp)
    mean, brdf = np.array(r["mean"]), np.array(r["brdf"])
    assert np.all(brdf > 0)
    assert np.all(np.abs(mean / brdf - 1) < 0.01), f"image mean {mean} against brdf {brdf}"


def test_sphere_matches_clothrender(table, tmp_path):
    """The twill sphere under sun and sky: Mitsuba's image mean within 3% of clothrender's
    same scene. Needs the clothrender binary ($CLOTHRENDER, or target/*/clothrender)."""
    exe = os.environ.get("CLOTHRENDER") or next(
        (str(p) for p in [ROOT / "target/release/clothrender", ROOT / "target/debug/clothrender"]
         if p.exists()),
        shutil.which("clothrender"),
    )
    if not exe:
        pytest.skip("no clothrender binary: build it (cargo build -p cloth-cli) or set $CLOTHRENDER")
    sys.path.insert(0, str(HERE))
    import scenes

    obj, exr, toml = tmp_path / "sphere.obj", tmp_path / "sphere.exr", tmp_path / "sphere.toml"
    scenes.write_sphere_obj(obj)
    toml.write_text(scenes.sphere_scene_toml(table, obj, 96, 16, exr))
    subprocess.run([exe, str(toml)], check=True, capture_output=True)
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    theirs = np.array(mi.Bitmap(str(exr)))[..., :3].reshape(-1, 3).mean(axis=0)
    ours = np.array(run_scene("sphere", "llvm_ad_rgb", table, obj, 96, 16)["mean"])
    assert np.all(np.abs(ours / theirs - 1) < 0.03), f"mitsuba {ours} against clothrender {theirs}"


BATCH_CHECK = r"""
import json, sys
import numpy as np, drjit as dr, mitsuba as mi
mi.set_variant("llvm_ad_rgb")
import woven
table = sys.argv[1]
rng = np.random.default_rng(3)
n = 200
uv = rng.random((n, 2)).astype(np.float32)
def unit(a): return a / np.linalg.norm(a, axis=1, keepdims=True)
wi = unit(rng.normal(size=(n, 3))); wi[:, 2] = np.abs(wi[:, 2]) + 0.05; wi = unit(wi)
wi[: n // 4, 2] *= -1  # a quarter seen from behind
wo = unit(rng.normal(size=(n, 3)))
bsdf = mi.load_dict({"type": "woven", "filename": table, "tiles": 3, "rotation": 30, "model": "yarn"})
si = dr.zeros(mi.SurfaceInteraction3f, n)
si.uv = mi.Point2f(uv[:, 0], uv[:, 1])
si.wi = mi.Vector3f(*(wi[:, c].astype(np.float32) for c in range(3)))
wo_v = mi.Vector3f(*(wo[:, c].astype(np.float32) for c in range(3)))
ctx = mi.BSDFContext()
value, pdf = bsdf.eval_pdf(ctx, si, wo_v)
active = mi.Bool(np.arange(n) % 3 != 0)
masked = bsdf.eval(ctx, si, wo_v, active)
cloth = woven.Cloth(table, (3.0, 3.0), 30.0)
one = [cloth.eval(uv[i].tobytes(), wi[i].astype(np.float32).tobytes(),
                  wo[i].astype(np.float32).tobytes(), np.zeros(1, np.float32).tobytes())
       for i in range(n)]
single = np.array([np.frombuffer(r[0], np.float32) for r in one])
print(json.dumps({"batch": np.array(value).T.tolist(), "masked": np.array(masked).T.tolist(),
                  "single": single.tolist(), "pdf": np.array(pdf).tolist(),
                  "wi_z": wi[:, 2].tolist(), "wo": wo.tolist()}))
"""


def test_vectorised_lanes_equal_single_lanes(table):
    """In llvm_ad_rgb the BSDF hands the wavefront to Rust in one call: every lane equals
    the same query asked alone, inactive lanes are 0, and the pdf is the cosine on the
    viewer's side (no gap lane has a pdf)."""
    p = subprocess.run(
        [sys.executable, "-c", BATCH_CHECK, table], capture_output=True, text=True, cwd=HERE
    )
    if p.returncode != 0 and "LLVM" in p.stderr:
        pytest.skip("Dr.Jit's LLVM backend cannot run here")
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout.strip().splitlines()[-1])
    batch, single, masked = (np.array(r[k]) for k in ("batch", "single", "masked"))
    assert np.array_equal(batch, single)
    active = np.arange(len(batch)) % 3 != 0
    assert np.array_equal(masked[active], batch[active]) and not masked[~active].any()
    assert (batch > 0).any(axis=1).sum() > len(batch) // 4
    wo, wi_z, pdf = np.array(r["wo"]), np.array(r["wi_z"]), np.array(r["pdf"])
    same = wo[:, 2] * wi_z > 0
    assert np.all(pdf[~same] == 0)
    lit = same & (pdf > 0)
    assert np.allclose(pdf[lit], np.abs(wo[lit, 2]) / np.pi, rtol=1e-5)


def test_size_is_tiles_times_the_period_and_bad_parameters_are_named(table):
    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    import woven

    woven.register()
    period = woven.Cloth(table).period
    b = mi.load_dict({"type": "woven", "filename": table, "size_u": 20.0, "size_v": 10.0})
    assert f"tiles=({20.0 / period[0]}, {10.0 / period[1]})" in str(b)
    for props, message in [
        ({}, "the parameter 'filename'"),
        ({"filename": table, "tiles": 4, "size": 3.0}, "either tiles or size"),
        ({"filename": table, "model": "far"}, "model 'far': expected one of auto, yarn, average"),
        ({"filename": table, "tiles": -1.0}, "tiles: expected two numbers > 0"),
        ({"filename": str(Path(table).with_name("missing.ctab"))}, "missing.ctab"),
    ]:
        with pytest.raises(Exception, match=message.replace("(", r"\(")):
            mi.load_dict({"type": "woven", **props})


def test_auto_blends_by_the_footprint_from_pixel_angle(table):
    """``auto`` with ``pixel_angle``: a footprint far below half a cell per pixel is the
    yarn model, far above three cells the cell average, and between the blend of the two
    with clothrender's weight for the footprint ``t * pixel_angle / cos`` in cells."""
    import math

    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    import woven

    woven.register()
    si = mi.SurfaceInteraction3f()
    si.uv = mi.Point2f(0.31, 0.72)
    wi = np.array([0.3, 0.2, 0.9])
    wi /= np.linalg.norm(wi)
    si.wi = mi.Vector3f(*wi)
    si.dp_du, si.dp_dv = mi.Vector3f(2, 0, 0), mi.Vector3f(0, 2, 0)
    wo = mi.Vector3f(-0.2, 0.1, 0.97)
    ctx = mi.BSDFContext()

    def value(t, **props):
        si.t = t
        b = mi.load_dict({"type": "woven", "filename": table, "tiles": 4.0, **props})
        return np.array(b.eval(ctx, si, wo))

    yarn, average = value(1.0, model="yarn"), value(1.0, model="average")
    assert not np.allclose(yarn, average)
    assert np.array_equal(value(1.0, model="auto"), yarn), "no footprint: the yarn model"
    assert np.array_equal(value(1.0, model="auto", pixel_angle=1e-4), yarn)
    assert np.array_equal(value(100.0, model="auto", pixel_angle=0.1), average)
    # 4 tiles over 2 world units: 2 cells per unit; t * angle = 0.6 units across the
    # surface at cos 0.9 -> 1.33 cells, between 0.5 and 3.
    cells = 0.6 / wi[2] * 2.0
    a = float(woven.average_weight(np.array([cells]))[0])
    assert 0.05 < a < 0.95
    blend = value(6.0, model="auto", pixel_angle=0.1)
    assert np.allclose(blend, (1 - a) * yarn + a * average, rtol=1e-5, atol=1e-9)
