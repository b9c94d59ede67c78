//! The camera: pinhole or orthographic, rays through image positions.

use cloth_formats::scene::{CameraSpec, Projection};
use glam::Vec3;

use crate::footprint::RayDifferential;

/// A camera ready to generate rays; `x` grows to the right, `y` downwards, in pixels.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    origin: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    /// Half the image's extent at unit distance (pinhole) or in world units (orthographic).
    half: (f32, f32),
    ortho: bool,
    /// Image size in pixels.
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// The camera of a validated scene.
    pub fn new(spec: &CameraSpec) -> Camera {
        let origin = Vec3::from(spec.position);
        let forward = (Vec3::from(spec.look_at) - origin).normalize();
        let right = forward.cross(Vec3::from(spec.up)).normalize();
        let up = right.cross(forward);
        let aspect = spec.width as f32 / spec.height as f32;
        let (half, ortho) = match spec.projection {
            Projection::Pinhole { fov_y_deg } => {
                let t = (fov_y_deg.to_radians() * 0.5).tan();
                ((t * aspect, t), false)
            }
            Projection::Orthographic { view_width } => {
                ((view_width * 0.5, view_width * 0.5 / aspect), true)
            }
        };
        Camera {
            origin,
            forward,
            right,
            up,
            half,
            ortho,
            width: spec.width,
            height: spec.height,
        }
    }

    /// Depth of the world point `p`: its distance from the camera along the view axis
    /// (the compositing convention: constant over a plane facing the camera).
    pub fn depth(&self, p: Vec3) -> f32 {
        (p - self.origin).dot(self.forward)
    }

    /// Origin and unit direction of the ray through image position `(x, y)` (pixels).
    pub fn ray(&self, x: f32, y: f32) -> (Vec3, Vec3) {
        let sx = (2.0 * x / self.width as f32 - 1.0) * self.half.0;
        let sy = (1.0 - 2.0 * y / self.height as f32) * self.half.1;
        if self.ortho {
            (self.origin + self.right * sx + self.up * sy, self.forward)
        } else {
            (
                self.origin,
                (self.forward + self.right * sx + self.up * sy).normalize(),
            )
        }
    }

    /// The rays through `(x + 1, y)` and `(x, y + 1)`: the differentials of the ray through
    /// `(x, y)`, which give its pixel's footprint on what it hits.
    pub fn differential(&self, x: f32, y: f32) -> RayDifferential {
        RayDifferential {
            x: self.ray(x + 1.0, y),
            y: self.ray(x, y + 1.0),
        }
    }

    /// Width in world units of one pixel's footprint at distance `t` along a ray.
    pub fn pixel_width_at(&self, t: f32) -> f32 {
        let w = 2.0 * self.half.0 / self.width as f32;
        if self.ortho { w } else { w * t }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_at_the_target_and_corners_span_the_field_of_view() {
        let spec = CameraSpec {
            projection: Projection::Pinhole { fov_y_deg: 90.0 },
            position: [0.0, -2.0, 0.0],
            look_at: [0.0, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
            width: 200,
            height: 100,
            samples: 1,
        };
        let c = Camera::new(&spec);
        let (_, d) = c.ray(100.0, 50.0);
        assert!((d - Vec3::Y).length() < 1e-6);
        // Top edge: 45 degrees up; right edge: atan(2) to the right (aspect 2).
        let (_, top) = c.ray(100.0, 0.0);
        assert!((top.z - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-5);
        let (_, right) = c.ray(200.0, 50.0);
        assert!((right.x / right.y - 2.0).abs() < 1e-5);
    }
}
