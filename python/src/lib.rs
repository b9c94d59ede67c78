//! `woven._woven`: the native half of the Mitsuba 3 plugin. Glue only: a cloth opened
//! through `cloth-render`, asked in batches of little-endian `f32` buffers (what
//! `numpy.ndarray.tobytes` gives) so that a vectorised Mitsuba variant crosses into Rust once
//! per wavefront. The shading is `cloth_render::Cloth::bsdf_eval` and its siblings, tested
//! there.

use std::path::PathBuf;

use cloth_formats::scene::TableSource;
use cloth_render::{BsdfQuery, Cloth};
use glam::{Vec2, Vec3};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

/// A baked cloth opened for shading: the table mapped, the cell's micro-geometry rebuilt.
#[pyclass(frozen, module = "woven._woven", name = "Cloth")]
struct PyCloth {
    cloth: Cloth,
}

/// `bytes` as `f32`s, `width` per lane: the lanes, or a message naming the argument.
fn floats(name: &str, b: &Bound<'_, PyBytes>, width: usize) -> PyResult<Vec<f32>> {
    let bytes = b.as_bytes();
    if bytes.len() % (4 * width) != 0 {
        return Err(PyValueError::new_err(format!(
            "{name}: {} bytes is not a whole number of {width}-float lanes",
            bytes.len()
        )));
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// The lanes of one call, every argument of the same lane count.
fn queries(
    uv: &Bound<'_, PyBytes>,
    wi: &Bound<'_, PyBytes>,
    wo: &Bound<'_, PyBytes>,
    wo_width: usize,
    average: &Bound<'_, PyBytes>,
) -> PyResult<Vec<BsdfQuery>> {
    let (uv, wi, wo, average) = (
        floats("uv", uv, 2)?,
        floats("wi", wi, 3)?,
        floats("wo", wo, wo_width)?,
        floats("average", average, 1)?,
    );
    let n = average.len();
    if uv.len() != 2 * n || wi.len() != 3 * n || wo.len() != wo_width * n {
        return Err(PyValueError::new_err(format!(
            "lane counts differ: uv {}, wi {}, wo {}, average {n}",
            uv.len() / 2,
            wi.len() / 3,
            wo.len() / wo_width
        )));
    }
    Ok((0..n)
        .map(|i| BsdfQuery {
            uv: Vec2::new(uv[2 * i], uv[2 * i + 1]),
            wi: Vec3::from_slice(&wi[3 * i..]),
            wo: if wo_width == 3 {
                Vec3::from_slice(&wo[3 * i..])
            } else {
                Vec3::new(wo[2 * i], wo[2 * i + 1], 0.0)
            },
            average: average[i],
        })
        .collect())
}

fn to_bytes<'py>(py: Python<'py>, v: &[f32]) -> Bound<'py, PyBytes> {
    PyBytes::new(py, bytemuck::cast_slice(v))
}

#[pymethods]
impl PyCloth {
    /// Opens the table `path` (`.ctab`), `tiles` weave cells per UV unit in u and v, the
    /// weave turned counter-clockwise by `rotation` degrees in UV space.
    #[new]
    #[pyo3(signature = (path, tiles = (1.0, 1.0), rotation = 0.0))]
    fn new(py: Python<'_>, path: PathBuf, tiles: (f32, f32), rotation: f32) -> PyResult<Self> {
        if !(tiles.0.is_finite() && tiles.1.is_finite() && tiles.0 > 0.0 && tiles.1 > 0.0) {
            return Err(PyValueError::new_err(format!(
                "tiles: expected two numbers > 0, got {tiles:?}"
            )));
        }
        if !rotation.is_finite() {
            return Err(PyValueError::new_err(format!(
                "rotation: expected a finite number of degrees, got {rotation}"
            )));
        }
        let cloth = py
            .detach(|| Cloth::open(&path, [tiles.0, tiles.1], rotation))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyCloth { cloth })
    }

    /// The weave cell's size `(W, H)` in the table's units (millimetres for a draft's
    /// `ends_per_cm`).
    #[getter]
    fn period(&self) -> (f32, f32) {
        let p = self.cloth.period();
        (p.x, p.y)
    }

    /// BSDF times the cosine of `wo` (3 floats per lane), the gap share and the pdf of
    /// `wo` (1 float each) per lane, from `uv` (2 floats), `wi` and `wo` (3 floats, local
    /// frame) and `average`.
    fn eval<'py>(
        &self,
        py: Python<'py>,
        uv: &Bound<'py, PyBytes>,
        wi: &Bound<'py, PyBytes>,
        wo: &Bound<'py, PyBytes>,
        average: &Bound<'py, PyBytes>,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let q = queries(uv, wi, wo, 3, average)?;
        let out = py.detach(|| self.cloth.bsdf_eval_batch(&q));
        let value: Vec<f32> = out.iter().flat_map(|v| v.value.to_array()).collect();
        let gap: Vec<f32> = out.iter().map(|v| v.gap).collect();
        let pdf: Vec<f32> = q
            .iter()
            .zip(&out)
            .map(|(q, v)| Cloth::bsdf_pdf(q.wi, q.wo, v.gap))
            .collect();
        pyo3::types::PyTuple::new(py, [&value, &gap, &pdf].map(|v| to_bytes(py, v)))
    }

    /// Draws a direction per lane from two uniform numbers `u` (2 floats): `wo` (3 floats),
    /// the weight (3 floats), the pdf (1 float) and the component (1 float: 0 nothing was
    /// drawn, 1 smooth, 2 null).
    fn sample<'py>(
        &self,
        py: Python<'py>,
        uv: &Bound<'py, PyBytes>,
        wi: &Bound<'py, PyBytes>,
        u: &Bound<'py, PyBytes>,
        average: &Bound<'py, PyBytes>,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let q = queries(uv, wi, u, 2, average)?;
        let out = py.detach(|| self.cloth.bsdf_sample_batch(&q));
        let n = out.len();
        let (mut wo, mut weight) = (Vec::with_capacity(3 * n), Vec::with_capacity(3 * n));
        let (mut pdf, mut kind) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for s in &out {
            let s_or = s.unwrap_or_default();
            wo.extend(s_or.wo.to_array());
            weight.extend(s_or.weight.to_array());
            pdf.push(s_or.pdf);
            kind.push(match s {
                None => 0.0,
                Some(s) if s.null => 2.0,
                Some(_) => 1.0,
            });
        }
        pyo3::types::PyTuple::new(py, [&wo, &weight, &pdf, &kind].map(|v| to_bytes(py, v)))
    }

    /// The cell's gap fraction per lane for directions `wi` (3 floats, local frame): what a
    /// shadow ray crossing the cloth lets through.
    fn gap_fraction<'py>(
        &self,
        py: Python<'py>,
        wi: &Bound<'py, PyBytes>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let wi = floats("wi", wi, 3)?;
        let dirs: Vec<Vec3> = wi.chunks_exact(3).map(Vec3::from_slice).collect();
        let out = py.detach(|| self.cloth.bsdf_gap_fraction_batch(&dirs));
        Ok(to_bytes(py, &out))
    }

    /// `clothbake brdf`'s value: the cloth's radiance towards `view` per unit irradiance
    /// from `light` (unit vectors of the cell frame, z > 0), averaged over `rays`^2
    /// stratified points of the cell (seed 1, as the command), as `(rgb, l1, l2, l3)`.
    #[pyo3(signature = (light, view, rays = 64))]
    fn brdf(
        &self,
        py: Python<'_>,
        light: (f32, f32, f32),
        view: (f32, f32, f32),
        rays: usize,
    ) -> PyResult<[[f32; 3]; 4]> {
        let (l, v) = (Vec3::from(light), Vec3::from(view));
        if !(l.z > 0.0 && v.z > 0.0 && l.is_finite() && v.is_finite()) || rays == 0 {
            return Err(PyValueError::new_err(
                "brdf: expected light and view above the cloth (z > 0) and rays >= 1",
            ));
        }
        let r = py.detach(|| cloth_render::cell_average(&self.cloth, l, v, rays, 1));
        Ok([r.l1 + r.l2 + r.l3, r.l1, r.l2, r.l3].map(|c| c.to_array()))
    }
}

/// The table of `path`: a `.ctab` as it is, or a weave file's table, baked on first use
/// into the table cache as `clothrender` does (the same file the renderer would use).
#[pyfunction]
fn table_for(py: Python<'_>, path: PathBuf) -> PyResult<PathBuf> {
    let source = if path.extension().is_some_and(|e| e == "toml") {
        TableSource::Weave(path)
    } else {
        TableSource::Table(path)
    };
    let cache = cloth_render::TableCache::for_scene(None);
    let opts = cloth_precompute::BakeOptions::default();
    py.detach(|| cloth_render::open_table(&source, &opts, &cache, &cloth_precompute::Silent))
        .map(|(p, _)| p)
        .map_err(|e| PyOSError::new_err(e.to_string()))
}

#[pymodule]
fn _woven(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCloth>()?;
    m.add_function(wrap_pyfunction!(table_for, m)?)?;
    Ok(())
}
