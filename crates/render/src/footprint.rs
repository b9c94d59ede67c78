//! Pixel footprints on cloth in weave cells, from ray differentials, and the weight with
//! which a cloth hit blends from the traced micro-geometry into the cell-averaged BRDF: a
//! pixel that covers many cells would otherwise alias the weave (moire) and need many
//! samples to converge.

use std::cell::Cell;

use glam::{Vec2, Vec3};

use crate::camera::Camera;
use crate::mesh::Mesh;

/// The rays (origin, unit direction) through the image positions one pixel to the right of
/// and one pixel below a camera ray's: with it they span the pixel's footprint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayDifferential {
    pub x: (Vec3, Vec3),
    pub y: (Vec3, Vec3),
}

/// Footprints (cells per pixel) up to which a cloth hit is shaded from the micro-geometry
/// alone.
pub const MICRO_UP_TO: f32 = 0.5;
/// Footprints from which a cloth hit is shaded from the cell average alone.
pub const AVERAGE_FROM: f32 = 3.0;

/// The side in weave cells of the pixel footprint at point `p` (barycentrics `b`) of
/// triangle `tri` of `mesh` (shading normal `n`), with `tiles` cells per UV unit: the
/// longer of the two pixel steps, each found where the neighbouring pixel's ray meets the
/// plane through `p` across `n` and measured with the UV metric interpolated over the
/// triangle ([`Mesh::uv_length`]). Normal and metric are the mesh's smooth ones, so the
/// footprint, and the blend into the cell average, does not jump at triangle edges.
/// Infinite where a neighbouring ray misses the plane (the pixel reaches the horizon); 0
/// where the UVs are degenerate (no footprint known).
#[allow(clippy::too_many_arguments)]
pub fn footprint_cells(
    diff: &RayDifferential,
    p: Vec3,
    n: Vec3,
    mesh: &Mesh,
    tri: usize,
    b: Vec3,
    tiles: Vec2,
) -> f32 {
    let mut side = 0.0f32;
    for (o, d) in [diff.x, diff.y] {
        let t = n.dot(p - o) / n.dot(d);
        if !(t > 0.0 && t.is_finite()) {
            return f32::INFINITY;
        }
        let Some(len) = mesh.uv_length(tri, b, o + d * t - p, tiles) else {
            return 0.0;
        };
        side = side.max(len);
    }
    side
}

/// A pixel's footprints, found once per triangle: its samples meet a triangle within a
/// pixel of each other, where the footprint changes by a fraction of a pixel's own share,
/// far below what the blend ([`average_weight`]) resolves. So the first sample to meet a
/// triangle measures it and the pixel's next samples on it reuse the value; a pixel's
/// samples are shaded in order by one thread, so the image stays the same for any thread
/// count.
pub(crate) struct PixelFootprint<'a> {
    camera: &'a Camera,
    /// The scene triangle the pixel last measured, and its footprint in cells.
    last: Cell<Option<(u32, f32)>>,
}

impl<'a> PixelFootprint<'a> {
    pub(crate) fn new(camera: &'a Camera) -> Self {
        Self {
            camera,
            last: Cell::new(None),
        }
    }

    /// The footprint in cells of the camera sample at image position `at` on scene triangle
    /// `prim`: the pixel's earlier value there, or `measure` of the sample's ray
    /// differential (with [`footprint_cells`]).
    pub(crate) fn cells(
        &self,
        at: (f32, f32),
        prim: u32,
        measure: impl FnOnce(&RayDifferential) -> f32,
    ) -> f32 {
        if let Some((last, cells)) = self.last.get()
            && last == prim
        {
            return cells;
        }
        let cells = measure(&self.camera.differential(at.0, at.1));
        self.last.set(Some((prim, cells)));
        cells
    }
}

/// How much of a hit with a footprint of `cells` goes to the cell average: 0 up to
/// [`MICRO_UP_TO`], 1 from [`AVERAGE_FROM`], a smoothstep of the footprint's logarithm
/// between.
pub fn average_weight(cells: f32) -> f32 {
    if cells.is_nan() {
        return 0.0;
    }
    let (lo, hi) = (MICRO_UP_TO.ln(), AVERAGE_FROM.ln());
    let x = ((cells.max(1e-30).ln() - lo) / (hi - lo)).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cloth_formats::scene::{ShapeSpec, TransformSpec};

    #[test]
    fn weight_is_monotone_and_saturates() {
        assert_eq!(average_weight(0.1), 0.0);
        assert_eq!(average_weight(MICRO_UP_TO), 0.0);
        assert_eq!(average_weight(AVERAGE_FROM), 1.0);
        assert_eq!(average_weight(f32::INFINITY), 1.0);
        assert_eq!(average_weight(f32::NAN), 0.0);
        let mut last = 0.0;
        for i in 1..100 {
            let w = average_weight(0.4 + i as f32 * 0.03);
            assert!(w >= last, "{i}");
            last = w;
        }
        let mid = (MICRO_UP_TO * AVERAGE_FROM).sqrt();
        assert!((average_weight(mid) - 0.5).abs() < 1e-5);
    }

    /// The middle of a triangle.
    const B: Vec3 = Vec3::splat(1.0 / 3.0);

    #[test]
    fn footprint_of_an_oblique_view_stretches_by_the_secant() {
        let quad = Mesh::load(
            &ShapeSpec::Quad { size: [2.0, 2.0] },
            &TransformSpec {
                scale: [1.0; 3],
                rotate_deg: [0.0; 3],
                translate: [0.0; 3],
            },
        )
        .unwrap();
        // Parallel rays (orthographic) one pixel = 0.01 apart, 60 degrees from the normal in
        // the xz plane: the x step stretches by 1 / cos 60 = 2 on the plane. 2 x 2 quad with
        // UV 0..1 and 10 tiles: 5 cells per world unit.
        let d = Vec3::new(60f32.to_radians().sin(), 0.0, -60f32.to_radians().cos());
        let right = Vec3::new(60f32.to_radians().cos(), 0.0, 60f32.to_radians().sin());
        let o = Vec3::ZERO - d * 3.0;
        let diff = RayDifferential {
            x: (o + right * 0.01, d),
            y: (o + Vec3::Y * 0.01, d),
        };
        let f = footprint_cells(&diff, Vec3::ZERO, Vec3::Z, &quad, 0, B, Vec2::splat(10.0));
        assert!((f - 0.02 * 5.0).abs() < 1e-4, "{f}");
        // A neighbouring ray parallel to the plane: the footprint reaches the horizon.
        let grazing = RayDifferential {
            x: (o, Vec3::X),
            y: diff.y,
        };
        let f = footprint_cells(
            &grazing,
            Vec3::ZERO,
            Vec3::Z,
            &quad,
            0,
            B,
            Vec2::splat(10.0),
        );
        assert_eq!(f, f32::INFINITY);
    }
}
