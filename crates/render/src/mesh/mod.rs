//! Triangle meshes: OBJ files through tobj (after dropping the statements it does not know),
//! glTF 2.0 files ([`crate::gltf`]), a built-in quad; the file's up axis, transforms, smooth
//! normals or the file's own, and tangent frames from the UVs. A file's faces are split by
//! material name (OBJ `usemtl`, glTF materials) into one [`Mesh`] each.

mod obj;

use cloth_formats::scene::{ShapeSpec, TransformSpec, UpAxis};
use glam::{Mat3, Vec2, Vec3};
use yarn_geometry::Frame;

use crate::RenderError;

use obj::read_obj;

/// A mesh in world space. Normals and tangents are smooth (area-weighted per position) unless
/// the file gives normals (OBJ `vn`, glTF `NORMAL`): then each triangle corner has its own,
/// interpolated across the triangle. Texture coordinates are per triangle corner.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Vertex positions (world).
    pub positions: Vec<Vec3>,
    /// Unit smooth normal per position (area-weighted over the triangles that share it).
    pub normals: Vec<Vec3>,
    /// Unit shading normal per triangle corner where the file gives normals (corners
    /// without one take [`Mesh::normals`]); `None`: the smooth normals shade.
    pub corner_normals: Option<Vec<[Vec3; 3]>>,
    /// Unit smooth `dP/ds` per position, orthogonal to the normal.
    pub tangents: Vec<Vec3>,
    /// Position indices per triangle.
    pub triangles: Vec<[u32; 3]>,
    /// Texture coordinates per triangle corner, if the mesh has them.
    pub uvs: Option<Vec<[Vec2; 3]>>,
    /// Per triangle: +1 where `(dP/ds, dP/dt, n)` is right-handed, -1 where the UVs are
    /// mirrored.
    pub uv_sign: Vec<f32>,
    /// Per triangle whose corners agree on normal and tangent, its shading frame (the same
    /// at every point of it), found once: flat cloth is shaded at every sample.
    flat: Vec<Option<Frame>>,
    /// Per position, how fast the texture coordinates change along a world step: the
    /// area-weighted mean over its triangles of `grad s grad s^T` and `grad t grad t^T`
    /// (zero without UVs). Interpolated across a triangle it gives footprints that are
    /// continuous over its edges ([`Mesh::uv_length`]).
    uv_metric: Vec<[Mat3; 2]>,
}

/// A mesh file's triangles before they are split by material: positions, corner UVs and
/// normals where the file has them, and per triangle its index into `names`.
pub(crate) struct Geometry {
    pub positions: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Corner UVs, `None` unless every triangle has them.
    pub uvs: Option<Vec<[Vec2; 3]>>,
    /// Corner normals per triangle where the file gives them.
    pub normals: Vec<Option<[Vec3; 3]>>,
    /// Per triangle, its material name's index in `names`.
    pub material: Vec<u32>,
    /// Material names (`None`: faces without one).
    pub names: Vec<Option<String>>,
}

impl Geometry {
    /// `p' = m p + t` and normals by the inverse transpose of `m`; a mirroring `m` reverses
    /// each triangle's corners, so that the winding keeps its side.
    pub(crate) fn transform(&mut self, m: Mat3, t: Vec3) {
        for p in &mut self.positions {
            *p = m * *p + t;
        }
        let normal_m = m.inverse().transpose();
        for n in self.normals.iter_mut().flatten() {
            *n = n.map(|v| (normal_m * v).normalize_or_zero());
        }
        if m.determinant() < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
            for u in self.uvs.iter_mut().flatten() {
                u.swap(1, 2);
            }
            for n in self.normals.iter_mut().flatten() {
                n.swap(1, 2);
            }
        }
    }

    /// One [`Mesh`] per material name that has triangles, each with the positions it uses.
    fn split(self) -> Vec<(Option<String>, Mesh)> {
        let mut out = Vec::new();
        for (k, name) in self.names.iter().enumerate() {
            let tris: Vec<usize> = (0..self.triangles.len())
                .filter(|&t| self.material[t] as usize == k)
                .collect();
            if tris.is_empty() {
                continue;
            }
            let mut remap = vec![u32::MAX; self.positions.len()];
            let mut positions = Vec::new();
            let triangles: Vec<[u32; 3]> = tris
                .iter()
                .map(|&t| {
                    self.triangles[t].map(|i| {
                        let r = &mut remap[i as usize];
                        if *r == u32::MAX {
                            *r = positions.len() as u32;
                            positions.push(self.positions[i as usize]);
                        }
                        *r
                    })
                })
                .collect();
            let uvs = self
                .uvs
                .as_ref()
                .map(|u| tris.iter().map(|&t| u[t]).collect());
            let normals: Vec<Option<[Vec3; 3]>> = tris.iter().map(|&t| self.normals[t]).collect();
            out.push((
                name.clone(),
                Mesh::with_normals(positions, triangles, uvs, normals),
            ));
        }
        out
    }
}

impl Mesh {
    /// The mesh of a scene entry, transformed into world space, all its faces in one mesh
    /// (z-up files; see [`Mesh::load_parts`] for the up axis and materials).
    pub fn load(shape: &ShapeSpec, transform: &TransformSpec) -> Result<Mesh, RenderError> {
        let mut g = geometry(shape)?;
        g.material.iter_mut().for_each(|m| *m = 0);
        g.names = vec![None];
        g.transform(matrix(transform), Vec3::from(transform.translate));
        Ok(g.split().pop().expect("a mesh file has faces").1)
    }

    /// The meshes of a scene entry in world space, one per material name its faces carry
    /// (OBJ `usemtl`, glTF material names; `None` for faces without one): the file's `up`
    /// axis turned onto +z, then `transform`.
    pub fn load_parts(
        shape: &ShapeSpec,
        up: UpAxis,
        transform: &TransformSpec,
    ) -> Result<Vec<(Option<String>, Mesh)>, RenderError> {
        let mut g = geometry(shape)?;
        let m = matrix(transform) * up_matrix(up);
        g.transform(m, Vec3::from(transform.translate));
        Ok(g.split())
    }
}

/// The rotation taking a file's `up` axis onto +z: y-up `(x, y, z)` becomes `(x, -z, y)`.
pub fn up_matrix(up: UpAxis) -> Mat3 {
    match up {
        UpAxis::Z => Mat3::IDENTITY,
        UpAxis::Y => Mat3::from_cols(Vec3::X, Vec3::Z, Vec3::NEG_Y),
    }
}

/// The file's (or the quad's) triangles, untransformed.
fn geometry(shape: &ShapeSpec) -> Result<Geometry, RenderError> {
    Ok(match shape {
        ShapeSpec::Obj(path) => read_obj(path)?,
        ShapeSpec::Gltf(path) => crate::gltf::read_gltf(path)?,
        ShapeSpec::Quad { size } => {
            let (w, h) = (size[0] * 0.5, size[1] * 0.5);
            let p = vec![
                Vec3::new(-w, -h, 0.0),
                Vec3::new(w, -h, 0.0),
                Vec3::new(w, h, 0.0),
                Vec3::new(-w, h, 0.0),
            ];
            let uv = [
                Vec2::new(0.0, 0.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(1.0, 1.0),
                Vec2::new(0.0, 1.0),
            ];
            Geometry {
                positions: p,
                triangles: vec![[0, 1, 2], [0, 2, 3]],
                uvs: Some(vec![[uv[0], uv[1], uv[2]], [uv[0], uv[2], uv[3]]]),
                normals: vec![None; 2],
                material: vec![0; 2],
                names: vec![None],
            }
        }
    })
}

impl Mesh {
    /// A mesh from world positions, triangles and optional corner UVs: computes the smooth
    /// normals, tangents and UV orientation.
    pub fn from_parts(
        positions: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
        uvs: Option<Vec<[Vec2; 3]>>,
    ) -> Mesh {
        let n = triangles.len();
        Mesh::with_normals(positions, triangles, uvs, vec![None; n])
    }

    /// [`Mesh::from_parts`] with the file's corner normals per triangle (`None` for a
    /// triangle without; a zero normal also falls back to the smooth one).
    pub fn with_normals(
        positions: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
        uvs: Option<Vec<[Vec2; 3]>>,
        file_normals: Vec<Option<[Vec3; 3]>>,
    ) -> Mesh {
        let mut normals = vec![Vec3::ZERO; positions.len()];
        let mut tangents = vec![Vec3::ZERO; positions.len()];
        let mut uv_sign = vec![1.0; triangles.len()];
        let mut uv_metric = vec![[Mat3::ZERO; 2]; positions.len()];
        let mut uv_area = vec![0.0f32; positions.len()];
        for (i, t) in triangles.iter().enumerate() {
            let [a, b, c] = t.map(|k| positions[k as usize]);
            let (e1, e2) = (b - a, c - a);
            let n = e1.cross(e2);
            for &k in t {
                normals[k as usize] += n;
            }
            if let Some(uvs) = &uvs {
                let [ua, ub, uc] = uvs[i];
                let (d1, d2) = (ub - ua, uc - ua);
                if let Some(grads) = uv_gradients(e1, e2, d1, d2) {
                    let w = 0.5 * n.length();
                    for &k in t {
                        let m = &mut uv_metric[k as usize];
                        for (m, g) in m.iter_mut().zip(grads) {
                            *m += Mat3::from_cols(g * g.x, g * g.y, g * g.z) * w;
                        }
                        uv_area[k as usize] += w;
                    }
                }
                let det = d1.x * d2.y - d2.x * d1.y;
                let scale = d1.length_squared().max(d2.length_squared());
                if det.abs() > 1e-9 * scale && det.is_finite() {
                    let dpds = (e1 * d2.y - e2 * d1.y) / det;
                    let dpdt = (e2 * d1.x - e1 * d2.x) / det;
                    uv_sign[i] = if n.cross(dpds).dot(dpdt) < 0.0 {
                        -1.0
                    } else {
                        1.0
                    };
                    let w = 0.5 * n.length();
                    let dir = dpds.normalize_or_zero() * w;
                    for &k in t {
                        tangents[k as usize] += dir;
                    }
                }
            }
        }
        for (n, t) in normals.iter_mut().zip(&mut tangents) {
            *n = n.normalize_or(Vec3::Z);
            *t = orthonormal_tangent(*n, *t);
        }
        for (m, &w) in uv_metric.iter_mut().zip(&uv_area) {
            if w > 0.0 {
                m.iter_mut().for_each(|m| *m *= 1.0 / w);
            }
        }
        let corner_normals = file_normals.iter().any(Option::is_some).then(|| {
            triangles
                .iter()
                .zip(&file_normals)
                .map(|(t, given)| {
                    let smooth = t.map(|k| normals[k as usize]);
                    match given {
                        Some(g) => std::array::from_fn(|c| {
                            let n = g[c].normalize_or_zero();
                            if n == Vec3::ZERO || !n.is_finite() {
                                smooth[c]
                            } else {
                                n
                            }
                        }),
                        None => smooth,
                    }
                })
                .collect::<Vec<[Vec3; 3]>>()
        });
        let flat = triangles
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                let (mut ns, ts) = corners(&normals, &tangents, t);
                if let Some(c) = &corner_normals {
                    ns = c[i];
                }
                (agree(&ns) && agree(&ts)).then(|| frame(ns[0].normalize_or(Vec3::Z), ts[0]))
            })
            .collect();
        Mesh {
            positions,
            normals,
            corner_normals,
            tangents,
            triangles,
            uvs,
            uv_sign,
            flat,
            uv_metric,
        }
    }

    /// The three vertices of triangle `t`.
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|k| self.positions[k as usize])
    }

    /// True when the corners of triangle `t` agree on normal and tangent: then
    /// [`Mesh::shading`] gives the same frame, bit for bit, at every point of it.
    pub fn is_flat(&self, t: usize) -> bool {
        self.flat[t].is_some()
    }

    /// Texture coordinates, the cloth frame `(x = dP/ds, y, z = normal)` made orthonormal
    /// and right-handed, and the UV orientation sign at barycentrics `b` of triangle `t`.
    pub fn shading(&self, t: usize, b: Vec3) -> (Vec2, Frame, f32) {
        // Where the corners agree (flat parts) the frame is theirs, bit for bit: interpolating
        // equal vectors would round differently from point to point, and the per-thread
        // caches of light weights key on the frame's bits.
        let frame = self.flat[t].unwrap_or_else(|| {
            let (mut ns, ts) = corners(&self.normals, &self.tangents, self.triangles[t]);
            if let Some(c) = &self.corner_normals {
                ns = c[t];
            }
            frame(
                (ns[0] * b.x + ns[1] * b.y + ns[2] * b.z).normalize_or(Vec3::Z),
                ts[0] * b.x + ts[1] * b.y + ts[2] * b.z,
            )
        });
        let uv = self.uvs.as_ref().map_or(Vec2::ZERO, |u| {
            u[t][0] * b.x + u[t][1] * b.y + u[t][2] * b.z
        });
        (uv, frame, self.uv_sign[t])
    }
}

/// The frame of unit normal `n` and tangent `tan` (made orthogonal to `n`).
fn frame(n: Vec3, tan: Vec3) -> Frame {
    let x = orthonormal_tangent(n, tan);
    Frame {
        x,
        y: n.cross(x),
        z: n,
    }
}

/// The normals and tangents at a triangle's corners.
fn corners(normals: &[Vec3], tangents: &[Vec3], t: [u32; 3]) -> ([Vec3; 3], [Vec3; 3]) {
    let idx = t.map(|k| k as usize);
    (idx.map(|i| normals[i]), idx.map(|i| tangents[i]))
}

/// The three corners' vectors are equal.
fn agree(v: &[Vec3; 3]) -> bool {
    v[0] == v[1] && v[0] == v[2]
}

impl Mesh {
    /// The length in weave cells (`tiles` per UV unit) of a small world step `dp` at
    /// barycentrics `b` of triangle `t`: the positions' UV metrics interpolated, so that the
    /// same step gives the same length on both sides of an edge even where the triangles'
    /// UVs stretch differently. `None` without UVs or where they are degenerate.
    pub fn uv_length(&self, t: usize, b: Vec3, dp: Vec3, tiles: Vec2) -> Option<f32> {
        self.uvs.as_ref()?;
        let m = self.triangles[t].map(|k| &self.uv_metric[k as usize]);
        let at = |c: usize| m[0][c] * b.x + m[1][c] * b.y + m[2][c] * b.z;
        let (ms, mt) = (at(0), at(1));
        let len2 = tiles.x * tiles.x * dp.dot(ms * dp) + tiles.y * tiles.y * dp.dot(mt * dp);
        (len2 > 0.0 && len2.is_finite()).then(|| len2.sqrt())
    }
}

/// The world gradients of `s` and `t` on a triangle with edges `e1`, `e2` and their UV
/// differences `d1`, `d2`: the vectors in its plane whose dot product with a step gives
/// the step's change of `s` and `t`. `None` for a degenerate triangle.
fn uv_gradients(e1: Vec3, e2: Vec3, d1: Vec2, d2: Vec2) -> Option<[Vec3; 2]> {
    let (g11, g12, g22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let det = g11 * g22 - g12 * g12;
    if det.is_nan() || det <= 1e-12 * g11 * g22 {
        return None;
    }
    // A step `dp` in the plane is `a e1 + b e2` with `a = dp . ga`, `b = dp . gb`.
    let (ga, gb) = ((e1 * g22 - e2 * g12) / det, (e2 * g11 - e1 * g12) / det);
    let grads = [ga * d1.x + gb * d2.x, ga * d1.y + gb * d2.y];
    grads.iter().all(|g| g.is_finite()).then_some(grads)
}

/// `t` made orthogonal to the unit `n` and unit length; where it vanishes, the tangent of
/// Duff et al.'s branchless basis (singular only at `n = -z`).
pub fn orthonormal_tangent(n: Vec3, t: Vec3) -> Vec3 {
    let p = t - n * n.dot(t);
    if p.length_squared() > 1e-12 {
        return p.normalize();
    }
    reference_frame(n).0
}

/// The continuous tangent frame of Duff et al. 2017 ("Building an orthonormal basis,
/// revisited") rotating +z onto `n`: `(tangent, bitangent)`; +z gives `(x, y)`.
pub fn reference_frame(n: Vec3) -> (Vec3, Vec3) {
    let a = 1.0 / (1.0 + n.z).max(1e-6);
    let b = -n.x * n.y * a;
    (
        Vec3::new(1.0 - n.x * n.x * a, b, -n.x),
        Vec3::new(b, 1.0 - n.y * n.y * a, -n.y),
    )
}

/// The unit vector of `u` (uniform in `[0, 1)^2`) distributed with density `cos / pi`
/// about the unit `n`, in the frame of [`reference_frame`].
pub(crate) fn cosine_about(n: Vec3, u: [f32; 2]) -> Vec3 {
    let (r, phi) = (u[0].sqrt(), std::f32::consts::TAU * u[1]);
    let (t, b) = reference_frame(n);
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - u[0]).max(0.0).sqrt()).normalize()
}

/// Scale, then rotate about x, y, z (degrees), as [`TransformSpec`] says.
fn matrix(t: &TransformSpec) -> Mat3 {
    let [rx, ry, rz] = t.rotate_deg.map(f32::to_radians);
    Mat3::from_rotation_z(rz)
        * Mat3::from_rotation_y(ry)
        * Mat3::from_rotation_x(rx)
        * Mat3::from_diagonal(Vec3::from(t.scale))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quad_has_the_tangent_frame_of_its_uvs() {
        let t = TransformSpec {
            scale: [2.0; 3],
            rotate_deg: [0.0, 0.0, 90.0],
            translate: [1.0, 0.0, 0.0],
        };
        let m = Mesh::load(&ShapeSpec::Quad { size: [1.0, 1.0] }, &t).unwrap();
        let (uv, f, sign) = m.shading(0, Vec3::new(0.2, 0.3, 0.5));
        assert_eq!(sign, 1.0);
        // u runs along +x before the 90 degree turn, so along +y after it.
        assert!(
            (f.x - Vec3::Y).length() < 1e-5 && (f.z - Vec3::Z).length() < 1e-5,
            "{f:?}"
        );
        assert!((f.y - Vec3::NEG_X).length() < 1e-5);
        assert!((uv - Vec2::new(0.8, 0.5)).length() < 1e-5, "{uv}");
    }

    #[test]
    fn uv_length_follows_the_mapping() {
        // The quad scaled by 2 along x: one UV unit spans 2 world units in x, 1 in y.
        let t = TransformSpec {
            scale: [2.0, 1.0, 1.0],
            rotate_deg: [0.0; 3],
            translate: [0.0; 3],
        };
        let m = Mesh::load(&ShapeSpec::Quad { size: [1.0, 1.0] }, &t).unwrap();
        let b = Vec3::splat(1.0 / 3.0);
        for tri in 0..2 {
            // 10 cells per unit of s, 20 per unit of t: a step (0.1, 0.3) is (0.5, 6) cells.
            let len = |dp| m.uv_length(tri, b, dp, Vec2::new(10.0, 20.0)).unwrap();
            let want = Vec2::new(0.5, 6.0).length();
            assert!((len(Vec3::new(0.1, 0.3, 0.0)) - want).abs() < 1e-4);
            // Out of the plane steps do not count.
            assert!((len(Vec3::new(0.1, 0.3, 5.0)) - want).abs() < 1e-4);
        }
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        let line = Mesh::from_parts(p, vec![[0, 1, 2]], Some(vec![[Vec2::ZERO; 3]]));
        assert_eq!(line.uv_length(0, b, Vec3::X, Vec2::ONE), None);
    }

    /// Two triangles of a square whose UVs stretch differently (the second twice as fast in
    /// t): at a point of their shared edge both give the same length of a step, where each
    /// triangle's own mapping gives lengths twice apart.
    #[test]
    fn uv_length_is_continuous_across_an_edge() {
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
        let uv = |x: f32, y: f32| Vec2::new(x, y);
        let uvs = vec![
            [uv(0.0, 0.0), uv(1.0, 0.0), uv(1.0, 1.0)],
            [uv(0.0, 0.0), uv(1.0, 1.0), uv(0.0, 2.0)],
        ];
        let m = Mesh::from_parts(p, vec![[0, 1, 2], [0, 2, 3]], Some(uvs));
        let dp = Vec3::new(0.0, 0.01, 0.0);
        // The edge's midpoint (0.5, 0.5): corners 0 and 2 of the first triangle, 0 and 1 of
        // the second.
        let a = m
            .uv_length(0, Vec3::new(0.5, 0.0, 0.5), dp, Vec2::ONE)
            .unwrap();
        let b = m
            .uv_length(1, Vec3::new(0.5, 0.5, 0.0), dp, Vec2::ONE)
            .unwrap();
        assert!((a - b).abs() < 1e-6 * a, "{a} {b}");
        // Each triangle's own gradients: t changes by 0.01 and by 0.02 along that step.
        let own = |e1, e2, d1, d2| {
            let g = uv_gradients(e1, e2, d1, d2).unwrap();
            Vec2::new(g[0].dot(dp), g[1].dot(dp)).length()
        };
        let first = own(
            Vec3::X,
            Vec3::new(1.0, 1.0, 0.0),
            uv(1.0, 0.0),
            uv(1.0, 1.0),
        );
        let second = own(
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::Y,
            uv(1.0, 1.0),
            uv(0.0, 2.0),
        );
        assert!((first - 0.01).abs() < 1e-6 && (second - 0.02).abs() < 1e-6);
        assert!(a > first && a < second, "{a} between {first} and {second}");
    }

    #[test]
    fn mirrored_and_degenerate_uvs_fall_back() {
        let p = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
        let mirrored = vec![[Vec2::ZERO, Vec2::new(-1.0, 0.0), Vec2::new(0.0, 1.0)]];
        let m = Mesh::from_parts(p.clone(), vec![[0, 1, 2]], Some(mirrored));
        assert_eq!(m.uv_sign[0], -1.0);
        let flat = vec![[Vec2::ZERO, Vec2::ZERO, Vec2::ZERO]];
        let m = Mesh::from_parts(p, vec![[0, 1, 2]], Some(flat));
        let (_, f, _) = m.shading(0, Vec3::splat(1.0 / 3.0));
        assert!(f.x.is_finite() && f.x.dot(f.z).abs() < 1e-6 && (f.x.length() - 1.0).abs() < 1e-5);
    }
}
