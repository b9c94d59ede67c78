"""The baked woven cloth of clothbake as a Mitsuba 3 BSDF (plugin name ``woven``).

Set a Mitsuba variant first (``scalar_rgb`` or ``llvm_ad_rgb``), then ``import woven``
registers the plugin for it (``woven.register()`` again after switching variants)::

    import mitsuba as mi
    mi.set_variant("llvm_ad_rgb")
    import woven
    bsdf = mi.load_dict({"type": "woven", "filename": "twill.ctab", "tiles": 40})

The shading is Rust (``cloth-render``): each call hands every active lane of the wavefront to
one batch call, never a Python loop per lane. In the JIT variants that needs Dr.Jit's
evaluated (wavefront) mode, which ``register`` selects: symbolic loops and calls off.
"""

from __future__ import annotations

import math
from pathlib import Path

import drjit as dr
import mitsuba as mi
import numpy as np

from . import _woven

__all__ = ["Cloth", "bsdf_class", "register", "table_for", "average_weight"]

Cloth = _woven.Cloth
table_for = _woven.table_for

#: Footprints (weave cells per pixel) up to which the yarns are traced, and from which the
#: cell average alone is used: clothrender's ``MICRO_UP_TO`` and ``AVERAGE_FROM``.
MICRO_UP_TO = 0.5
AVERAGE_FROM = 3.0

_MODELS = ("auto", "yarn", "average")


def average_weight(cells: np.ndarray) -> np.ndarray:
    """Share of the cell-averaged model at a footprint of ``cells`` weave cells per pixel:
    0 up to ``MICRO_UP_TO``, 1 from ``AVERAGE_FROM``, a smoothstep of the logarithm between
    (clothrender's ``average_weight``); NaN counts as 0."""
    cells = np.nan_to_num(np.asarray(cells, dtype=np.float64), nan=0.0)
    lo, hi = math.log(MICRO_UP_TO), math.log(AVERAGE_FROM)
    x = np.clip((np.log(np.maximum(cells, 1e-30)) - lo) / (hi - lo), 0.0, 1.0)
    return (x * x * (3.0 - 2.0 * x)).astype(np.float32)


def _f32(a) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float32).tobytes()


def _back(b: bytes, width: int) -> np.ndarray:
    a = np.frombuffer(b, dtype=np.float32)
    return a.reshape(-1, width) if width > 1 else a


def _prop(props, name, default):
    return props[name] if (name in props) else default


_CLASSES: dict = {}


def bsdf_class():
    """The ``WovenBSDF`` class of the current Mitsuba variant (each variant has its own
    ``mi.BSDF`` base)."""
    variant = mi.variant()
    if variant not in _CLASSES:
        _CLASSES[variant] = _make_class()
    return _CLASSES[variant]


def _make_class():
    class WovenBSDF(mi.BSDF):
        """A baked cloth table on a surface: the yarn-level model near, the cell average far.

        Parameters (see python/README.md): ``filename`` (a ``.ctab``, or a weave ``.toml``
        baked on first use as clothrender does), ``tiles`` or ``tiles_u``/``tiles_v`` (weave
        cells per UV unit), or ``size``/``size_u``/``size_v`` (the length of one UV unit in the
        table's units, millimetres for woven drafts: tiles = size / cell period), ``rotation``
        (degrees, the weave turned counter-clockwise in UV space), ``model`` (``auto``,
        ``yarn`` or ``average``) and ``pixel_angle`` (radians per pixel, for ``auto``).
        """

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            if "filename" not in props:
                raise ValueError("woven: the parameter 'filename' (a .ctab or weave .toml) is required")
            path = Path(str(props["filename"]))
            self.path = table_for(path)
            rotation = float(_prop(props, "rotation", 0.0))
            probe = Cloth(self.path, (1.0, 1.0), 0.0)
            period = probe.period
            sizes = [(k in props) for k in ("size", "size_u", "size_v")]
            tiles = [(k in props) for k in ("tiles", "tiles_u", "tiles_v")]
            if any(sizes) and any(tiles):
                raise ValueError("woven: give either tiles or size, not both")
            if any(sizes):
                s = float(_prop(props, "size", 1.0))
                su, sv = float(_prop(props, "size_u", s)), float(_prop(props, "size_v", s))
                self.tiles = (su / period[0], sv / period[1])
            else:
                t = float(_prop(props, "tiles", 1.0))
                self.tiles = (float(_prop(props, "tiles_u", t)), float(_prop(props, "tiles_v", t)))
            self.model = str(_prop(props, "model", "auto"))
            self.pixel_angle = float(_prop(props, "pixel_angle", 0.0))
            if self.model not in _MODELS:
                raise ValueError(f"woven: model '{self.model}': expected one of {', '.join(_MODELS)}")
            self.cloth = Cloth(self.path, self.tiles, rotation)
            self.rotation = rotation
            self._scalar = mi.variant().startswith("scalar")
            two_sided = mi.BSDFFlags.FrontSide | mi.BSDFFlags.BackSide
            smooth = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.SpatiallyVarying | two_sided
            null = mi.BSDFFlags.Null | mi.BSDFFlags.SpatiallyVarying | two_sided
            self.m_components = [smooth, null]
            self.m_flags = smooth | null

        # -- lanes between Dr.Jit and numpy -------------------------------------------------

        def _active(self, active, n):
            if self._scalar:
                return np.array([bool(active)])
            a = np.array(active, dtype=bool).reshape(-1)
            return np.broadcast_to(a, (n,)) if a.size != n else a

        def _lanes(self, x, width, n):
            """``x`` (a Dr.Jit vector or scalar) as an ``(n, width)`` float32 array."""
            a = np.asarray(np.array(x), dtype=np.float32)
            if self._scalar:
                return a.reshape(1, width)
            if width == 1:
                a = a.reshape(-1)
                return np.broadcast_to(a, (n,)) if a.size != n else a
            a = a.reshape(width, -1).T
            return np.broadcast_to(a, (n, width)) if a.shape[0] != n else a

        def _width(self, *xs):
            if self._scalar:
                return 1
            return max(dr.width(x) for x in xs)

        def _average(self, si, n):
            if self.model == "yarn":
                return np.zeros(n, np.float32)
            if self.model == "average":
                return np.ones(n, np.float32)
            # The pixel's footprint in weave cells, as clothrender measures it (the longer
            # pixel step): from texture-space differentials where the host computed them,
            # else from the distance along the ray and the camera's `pixel_angle`.
            tu, tv = self.tiles
            dx, dy = self._lanes(si.duv_dx, 2, n), self._lanes(si.duv_dy, 2, n)
            cells = np.maximum(
                np.hypot(dx[:, 0] * tu, dx[:, 1] * tv), np.hypot(dy[:, 0] * tu, dy[:, 1] * tv)
            )
            if self.pixel_angle > 0:
                step = self._lanes(si.t, 1, n) * np.float32(self.pixel_angle)
                cos = np.maximum(np.abs(self._lanes(si.wi, 3, n)[:, 2]), 0.02)
                per_u = tu / np.maximum(np.linalg.norm(self._lanes(si.dp_du, 3, n), axis=1), 1e-30)
                per_v = tv / np.maximum(np.linalg.norm(self._lanes(si.dp_dv, 3, n), axis=1), 1e-30)
                by_distance = step / cos * np.maximum(per_u, per_v)
                cells = np.where(cells > 0, cells, by_distance)
            return average_weight(cells)

        def _out(self, a, kind):
            """numpy lanes back into a Dr.Jit type (``Color3f``, ``Vector3f`` or ``Float``)."""
            if self._scalar:
                return kind(*a[0]) if a.ndim == 2 else kind(float(a[0]))
            if a.ndim == 2:
                return kind(*(mi.Float(np.ascontiguousarray(a[:, c])) for c in range(a.shape[1])))
            return kind(np.ascontiguousarray(a))

        def _guard(self):
            if not self._scalar and dr.flag(dr.JitFlag.SymbolicScope):
                raise RuntimeError(
                    "woven: called inside a symbolic Dr.Jit loop or call; the plugin shades in "
                    "Rust and needs evaluated mode: call woven.register() (it turns "
                    "dr.JitFlag.SymbolicLoops and SymbolicCalls off) before rendering"
                )

        def _inputs(self, si, extra, active):
            n = self._width(si.uv, si.wi, extra, active)
            mask = self._active(active, n)
            idx = np.nonzero(mask)[0]
            uv = self._lanes(si.uv, 2, n)[idx]
            wi = self._lanes(si.wi, 3, n)[idx]
            return n, idx, uv, wi, self._average(si, n)[idx]

        def _eval_lanes(self, si, wo, active):
            self._guard()
            n, idx, uv, wi, avg = self._inputs(si, wo, active)
            wo = self._lanes(wo, 3, n)[idx]
            value, pdf = np.zeros((n, 3), np.float32), np.zeros(n, np.float32)
            if idx.size:
                v, _, p = self.cloth.eval(_f32(uv), _f32(wi), _f32(wo), _f32(avg))
                value[idx], pdf[idx] = _back(v, 3), _back(p, 1)
            return value, pdf

        # -- the BSDF interface ---------------------------------------------------------------

        def eval(self, ctx, si, wo, active=True):
            if not ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0):
                return dr.zeros(mi.Color3f, self._width(si.uv, wo))
            value, _ = self._eval_lanes(si, wo, active)
            return self._out(value, mi.Color3f)

        def pdf(self, ctx, si, wo, active=True):
            if not ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0):
                return dr.zeros(mi.Float, self._width(si.uv, wo))
            _, pdf = self._eval_lanes(si, wo, active)
            return self._out(pdf, mi.Float)

        def eval_pdf(self, ctx, si, wo, active=True):
            if not ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 0):
                n = self._width(si.uv, wo)
                return dr.zeros(mi.Color3f, n), dr.zeros(mi.Float, n)
            value, pdf = self._eval_lanes(si, wo, active)
            return self._out(value, mi.Color3f), self._out(pdf, mi.Float)

        def sample(self, ctx, si, sample1, sample2, active=True):
            self._guard()
            n, idx, uv, wi, avg = self._inputs(si, sample2, active)
            u = self._lanes(sample2, 2, n)[idx]
            wo, weight = np.zeros((n, 3), np.float32), np.zeros((n, 3), np.float32)
            pdf, kind = np.zeros(n, np.float32), np.zeros(n, np.float32)
            if idx.size:
                r = self.cloth.sample(_f32(uv), _f32(wi), _f32(u), _f32(avg))
                wo[idx], weight[idx] = _back(r[0], 3), _back(r[1], 3)
                pdf[idx], kind[idx] = _back(r[2], 1), _back(r[3], 1)
            null = kind == 2
            smooth_type = int(mi.BSDFFlags.GlossyReflection)
            types = np.where(null, int(mi.BSDFFlags.Null), np.where(kind == 1, smooth_type, 0))
            bs = dr.zeros(mi.BSDFSample3f, n) if not self._scalar else mi.BSDFSample3f()
            bs.wo = self._out(wo, mi.Vector3f)
            bs.pdf = self._out(pdf, mi.Float)
            bs.eta = 1.0
            if self._scalar:
                bs.sampled_type = int(types[0])
                bs.sampled_component = 1 if null[0] else 0
            else:
                bs.sampled_type = mi.UInt32(types.astype(np.uint32))
                bs.sampled_component = mi.UInt32(null.astype(np.uint32))
            return bs, self._out(weight, mi.Color3f)

        def eval_null_transmission(self, si, active=True):
            """What a ray crossing the cloth without scattering keeps: the cell's gap fraction
            for its direction (as clothrender's shadow rays; Mitsuba's volpath uses it)."""
            self._guard()
            n = self._width(si.wi, active)
            idx = np.nonzero(self._active(active, n))[0]
            gap = np.zeros(n, np.float32)
            if idx.size:
                wi = self._lanes(si.wi, 3, n)[idx]
                gap[idx] = _back(self.cloth.gap_fraction(_f32(wi)), 1)
            g = np.repeat(gap[:, None], 3, axis=1)
            return self._out(g, mi.Color3f)

        def traverse(self, callback):
            pass

        def parameters_changed(self, keys):
            pass

        def to_string(self):
            return (
                f"WovenBSDF[filename={self.path}, tiles={self.tiles}, "
                f"rotation={self.rotation}, model={self.model}, pixel_angle={self.pixel_angle}]"
            )

    return WovenBSDF


def register() -> None:
    """Registers ``woven`` for the current Mitsuba variant and, in the JIT variants, turns
    Dr.Jit's symbolic loops and calls off (the BSDF reads its lanes into numpy)."""
    if not mi.variant():
        raise RuntimeError("woven.register: set a Mitsuba variant first (mi.set_variant)")
    if not mi.variant().startswith("scalar"):
        dr.set_flag(dr.JitFlag.SymbolicLoops, False)
        dr.set_flag(dr.JitFlag.SymbolicCalls, False)
    cls = bsdf_class()
    mi.register_bsdf("woven", lambda props: cls(props))


if mi.variant():
    register()
