//! An equirectangular environment map: an OpenEXR image of the radiance over the whole
//! sphere, importance-sampled by a 2D piecewise-constant distribution over its pixels.
//!
//! Map frame: z up; column `u = x / width` runs with the azimuth, `u = 0.5` towards -x and
//! `u = 0.75` towards +y (Blender's convention); row `v = y / height` runs from the zenith
//! (`v = 0`) to the nadir. The world sees it turned by the rotation about +z.

use std::f32::consts::{PI, TAU};
use std::path::Path;

use glam::Vec3;

use crate::RenderError;
use crate::light::{NORMAL_NODES, bilinear, sphere_square, square_sphere};

/// Largest accepted side of a map: 16384 x 8192 RGB f32 is 1.5 GiB.
const MAX_SIDE: usize = 16384;

/// Columns and rows of the coarse copy used for cosine means and the cloth's light bins
/// (2.8 degrees per cell).
const COARSE: (usize, usize) = (128, 64);

/// An environment map, its sampler and a coarse copy, ready for lookups in world directions.
#[derive(Debug)]
pub struct Envmap {
    width: usize,
    height: usize,
    /// Row-major radiance (times the intensity), row 0 at the zenith.
    pixels: Vec<Vec3>,
    /// `(cos, sin)` of the rotation about +z, map to world.
    rot: (f32, f32),
    /// Cumulative weights of the rows, from 0 to 1.
    rows: Vec<f32>,
    /// Per row, the cumulative weights of its pixels, from 0 to 1 (`width + 1` each).
    cols: Vec<f32>,
    /// Per pixel, its probability times `width * height` (density over the unit square).
    density: Vec<f32>,
    /// The coarse copy: per cell, the solid-angle-weighted mean radiance, its world
    /// direction (centre) and solid angle.
    coarse: Vec<(Vec3, Vec3, f32)>,
    coarse_size: (usize, usize),
    /// [`Envmap::cosine_mean`] at `NORMAL_NODES`^2 normals of the octahedral sphere map,
    /// interpolated bilinearly: a diffuse surface asks for it at every hit.
    cosine: Vec<Vec3>,
}

impl Envmap {
    /// Reads the RGB channels of the first layer of the OpenEXR file at `path`.
    pub fn load(path: &Path, rotation_deg: f32, intensity: f32) -> Result<Envmap, RenderError> {
        use exr::prelude::*;
        let bad = |message: String| RenderError::BadEnvmap {
            path: path.to_path_buf(),
            message,
        };
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .rgb_channels(
                |res, _| {
                    let (w, h) = (res.width(), res.height());
                    if w > MAX_SIDE || h > MAX_SIDE / 2 {
                        (0, 0, Vec::new())
                    } else {
                        (w, h, vec![Vec3::ZERO; w * h])
                    }
                },
                |(w, _, px): &mut (usize, usize, Vec<Vec3>), pos, (r, g, b): (f32, f32, f32)| {
                    if *w > 0 {
                        px[pos.y() * *w + pos.x()] = Vec3::new(r, g, b);
                    }
                },
            )
            .first_valid_layer()
            .all_attributes()
            .from_file(path)
            .map_err(|e| bad(format!("cannot read as OpenEXR RGB: {e}")))?;
        let size = image.layer_data.size;
        let (w, h, pixels) = image.layer_data.channel_data.pixels;
        if w == 0 {
            return Err(bad(format!(
                "{} x {} pixels: at most {MAX_SIDE} x {} are accepted",
                size.width(),
                size.height(),
                MAX_SIDE / 2
            )));
        }
        Envmap::from_pixels(w, h, pixels, rotation_deg, intensity).map_err(bad)
    }

    /// A map of `width x height` row-major pixels (row 0 at the zenith); negative values
    /// count as 0, non-finite ones are refused.
    pub fn from_pixels(
        width: usize,
        height: usize,
        mut pixels: Vec<Vec3>,
        rotation_deg: f32,
        intensity: f32,
    ) -> Result<Envmap, String> {
        if width == 0 || height == 0 || pixels.len() != width * height {
            return Err(format!("{width} x {height} pixels: an empty image"));
        }
        if let Some(i) = pixels.iter().position(|p| !p.is_finite()) {
            return Err(format!(
                "pixel ({}, {}) is {}: radiance must be finite",
                i % width,
                i / width,
                pixels[i]
            ));
        }
        // Slightly negative values are common in processed HDR images (filtering, colour
        // conversion); as light they mean nothing, so they count as 0.
        pixels
            .iter_mut()
            .for_each(|p| *p = p.max(Vec3::ZERO) * intensity);
        let r = rotation_deg.to_radians();
        let mut map = Envmap {
            width,
            height,
            pixels,
            rot: (r.cos(), r.sin()),
            rows: Vec::new(),
            cols: Vec::new(),
            density: Vec::new(),
            coarse: Vec::new(),
            coarse_size: (0, 0),
            cosine: Vec::new(),
        };
        map.build_sampler();
        map.build_coarse();
        map.build_cosine();
        Ok(map)
    }

    /// The sampler's tables: a pixel's weight is its luminance times `sin(theta)` at its
    /// row's centre (its share of the sphere per unit of the square).
    fn build_sampler(&mut self) {
        let (w, h) = (self.width, self.height);
        let weight: Vec<f64> = (0..w * h)
            .map(|i| {
                let theta = PI * ((i / w) as f32 + 0.5) / h as f32;
                f64::from(luminance(self.pixels[i]) * theta.sin())
            })
            .collect();
        let row_sums: Vec<f64> = weight.chunks(w).map(|r| r.iter().sum()).collect();
        let total: f64 = row_sums.iter().sum();
        self.rows = cumulative(&row_sums);
        self.cols = weight.chunks(w).flat_map(cumulative).collect();
        let cells = (w * h) as f64;
        self.density = weight
            .iter()
            .map(|&x| {
                if total > 0.0 {
                    (x / total * cells) as f32
                } else {
                    0.0
                }
            })
            .collect();
    }

    /// Box-filters the map onto [`COARSE`] cells (or keeps it where it is smaller).
    fn build_coarse(&mut self) {
        let (cw, ch) = (COARSE.0.min(self.width), COARSE.1.min(self.height));
        let mut sum = vec![(Vec3::ZERO, 0.0f32); cw * ch];
        for y in 0..self.height {
            let omega = row_solid_angle(y, self.height) / self.width as f32;
            let cy = y * ch / self.height;
            for x in 0..self.width {
                let c = &mut sum[cy * cw + x * cw / self.width];
                c.0 += self.pixels[y * self.width + x] * omega;
                c.1 += omega;
            }
        }
        self.coarse = (0..cw * ch)
            .map(|k| {
                let (x, y) = (k % cw, k / cw);
                let d = self.to_world(map_direction(
                    (x as f32 + 0.5) / cw as f32,
                    (y as f32 + 0.5) / ch as f32,
                ));
                let (l, omega) = sum[k];
                let mean = if omega > 0.0 { l / omega } else { Vec3::ZERO };
                (mean, d, row_solid_angle(y, ch) / cw as f32)
            })
            .collect();
        self.coarse_size = (cw, ch);
    }

    /// The cosine means at the nodes of the normals' table: midpoint quadrature over the
    /// coarse copy.
    fn build_cosine(&mut self) {
        use rayon::prelude::*;
        let step = 2.0 / (NORMAL_NODES - 1) as f32;
        let coarse = &self.coarse;
        self.cosine = (0..NORMAL_NODES * NORMAL_NODES)
            .into_par_iter()
            .map(|k| {
                let (i, j) = (k / NORMAL_NODES, k % NORMAL_NODES);
                let n = square_sphere(i as f32 * step - 1.0, j as f32 * step - 1.0);
                coarse
                    .iter()
                    .map(|&(l, d, omega)| l * (d.dot(n).max(0.0) * omega))
                    .sum::<Vec3>()
                    / PI
            })
            .collect();
    }

    fn to_world(&self, d: Vec3) -> Vec3 {
        let (c, s) = self.rot;
        Vec3::new(c * d.x - s * d.y, s * d.x + c * d.y, d.z)
    }

    fn to_map(&self, d: Vec3) -> Vec3 {
        let (c, s) = self.rot;
        Vec3::new(c * d.x + s * d.y, -s * d.x + c * d.y, d.z)
    }

    /// The pixel that world direction `d` (unit) falls in.
    fn pixel(&self, d: Vec3) -> usize {
        let (u, v) = map_uv(self.to_map(d));
        let x = ((u * self.width as f32) as usize).min(self.width - 1);
        let y = ((v * self.height as f32) as usize).min(self.height - 1);
        y * self.width + x
    }

    /// Linear RGB radiance arriving from world direction `d` (unit): the pixel's value.
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        self.pixels[self.pixel(d)]
    }

    /// The coarse copy's radiance towards `d`: the map averaged over about 2.8 degrees,
    /// for sums over solid angles larger than a pixel.
    pub fn coarse_radiance(&self, d: Vec3) -> Vec3 {
        let (cw, ch) = self.coarse_size;
        let (u, v) = map_uv(self.to_map(d));
        let x = ((u * cw as f32) as usize).min(cw - 1);
        let y = ((v * ch as f32) as usize).min(ch - 1);
        self.coarse[y * cw + x].0
    }

    /// The mean radiance over directions distributed with density `cos / pi` about the
    /// unit `n`: midpoint quadrature over the coarse copy at normals 3 degrees apart,
    /// interpolated.
    pub fn cosine_mean(&self, n: Vec3) -> Vec3 {
        bilinear(&self.cosine, NORMAL_NODES, sphere_square(n))
    }

    /// Whether every pixel is black.
    pub fn is_black(&self) -> bool {
        self.rows.last().is_none_or(|&c| c == 0.0)
    }

    /// The world direction for `u` (uniform in `[0, 1)^2`): a pixel with probability in
    /// proportion to its weight, then uniformly over the pixel's square. `None` for a black
    /// map or a pole.
    pub fn sample(&self, [u0, u1]: [f32; 2]) -> Option<Vec3> {
        if self.is_black() {
            return None;
        }
        let (y, fy) = invert(&self.rows, u0);
        let row = &self.cols[y * (self.width + 1)..(y + 1) * (self.width + 1)];
        let (x, fx) = invert(row, u1);
        let (u, v) = (
            (x as f32 + fx) / self.width as f32,
            (y as f32 + fy) / self.height as f32,
        );
        let d = map_direction(u, v);
        (d.z.abs() < 1.0).then(|| self.to_world(d))
    }

    /// The density over solid angle with which [`Envmap::sample`] gives world direction `d`:
    /// the pixel's density over the square over the square's solid angle per area,
    /// `2 pi^2 sin(theta)`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        let sin_theta = (1.0 - d.z * d.z).max(0.0).sqrt();
        if sin_theta <= 0.0 {
            return 0.0;
        }
        self.density[self.pixel(d)] / (2.0 * PI * PI * sin_theta)
    }
}

/// The luminance weight of a linear sRGB radiance (Rec. 709).
fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// The solid angle of row `y` of `h` rows over the whole circle.
fn row_solid_angle(y: usize, h: usize) -> f32 {
    let (t0, t1) = (PI * y as f32 / h as f32, PI * (y + 1) as f32 / h as f32);
    TAU * (t0.cos() - t1.cos())
}

/// `(u, v)` in `[0, 1]^2` of a unit direction in the map frame.
fn map_uv(d: Vec3) -> (f32, f32) {
    let u = 0.5 + d.y.atan2(-d.x) / TAU;
    let v = d.z.clamp(-1.0, 1.0).acos() / PI;
    (u.rem_euclid(1.0), v)
}

/// The unit direction (map frame) at `(u, v)`.
fn map_direction(u: f32, v: f32) -> Vec3 {
    let (theta, phi) = (PI * v, TAU * (u - 0.5));
    let s = theta.sin();
    Vec3::new(-s * phi.cos(), s * phi.sin(), theta.cos())
}

/// Cumulative sums of `w` from 0, normalised to end at exactly 1 (all 0 if the weights are).
fn cumulative(w: &[f64]) -> Vec<f32> {
    let total: f64 = w.iter().sum();
    let mut acc = 0.0;
    let mut c = Vec::with_capacity(w.len() + 1);
    c.push(0.0);
    for &x in w {
        acc += x;
        c.push(if total > 0.0 {
            (acc / total) as f32
        } else {
            0.0
        });
    }
    if total > 0.0 {
        *c.last_mut().expect("pushed") = 1.0;
    }
    c
}

/// The interval `i` of cumulative `c` holding `u` (the last with `c[i] <= u` and
/// `c[i + 1] > u`, so never an empty one), and where in it `u` lies.
fn invert(c: &[f32], u: f32) -> (usize, f32) {
    let n = c.len() - 1;
    let i = c.partition_point(|&x| x <= u).saturating_sub(1).min(n - 1);
    let width = c[i + 1] - c[i];
    let f = if width > 0.0 { (u - c[i]) / width } else { 0.5 };
    (i, f.clamp(0.0, 1.0 - f32::EPSILON))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_map_frame_round_trips() {
        for d in [
            Vec3::new(0.3, -0.5, 0.8).normalize(),
            Vec3::new(-0.9, 0.1, -0.3).normalize(),
            Vec3::new(0.0, 1.0, 0.0),
        ] {
            let (u, v) = map_uv(d);
            assert!((map_direction(u, v) - d).length() < 1e-5, "{d}");
        }
        // The image's centre looks towards -x, three quarters across towards +y.
        assert!((map_direction(0.5, 0.5) - Vec3::NEG_X).length() < 1e-6);
        assert!((map_direction(0.75, 0.5) - Vec3::Y).length() < 1e-6);
    }

    #[test]
    fn inverting_skips_empty_intervals() {
        let c = cumulative(&[1.0, 0.0, 0.0, 3.0]);
        assert_eq!(invert(&c, 0.0).0, 0);
        assert_eq!(invert(&c, 0.25).0, 3);
        assert_eq!(invert(&c, 0.999).0, 3);
    }
}
