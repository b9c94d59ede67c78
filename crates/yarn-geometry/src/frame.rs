//! Local frames on the yarn surface (ALGORITHM.md section 5).

use glam::Vec3;

/// An orthonormal, right-handed frame: `z` the shading normal, `y` along the yarn, `x = y x z`.
///
/// Tables store view directions in this frame, so every lookup goes through it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// `normalize(Y x Z)`: across the yarn (against the direction `u` grows in).
    pub x: Vec3,
    /// `Z x X`: the yarn tangent made orthogonal to `z`.
    pub y: Vec3,
    /// The shading normal.
    pub z: Vec3,
}

impl Frame {
    /// The world axes: a flat piece of cloth in the x-y plane, facing +z.
    pub const IDENTITY: Frame = Frame {
        x: Vec3::X,
        y: Vec3::Y,
        z: Vec3::Z,
    };

    /// The frame with normal `normal` and `y` as close to `tangent` as orthogonality allows.
    ///
    /// Neither needs to be unit length. If the tangent is parallel to the normal (never the
    /// case on a tube) any perpendicular `x` is taken.
    pub fn from_normal_tangent(normal: Vec3, tangent: Vec3) -> Frame {
        let z = normal.normalize_or(Vec3::Z);
        let cross = tangent.cross(z);
        let x = if cross.length_squared() > 1e-20 {
            cross.normalize()
        } else {
            z.any_orthonormal_vector()
        };
        Frame {
            x,
            y: z.cross(x),
            z,
        }
    }

    /// World direction `d` in local coordinates `(d.x, d.y, d.z)`.
    pub fn to_local(&self, d: Vec3) -> Vec3 {
        Vec3::new(d.dot(self.x), d.dot(self.y), d.dot(self.z))
    }

    /// Local direction `l` in world coordinates.
    pub fn to_world(&self, l: Vec3) -> Vec3 {
        self.x * l.x + self.y * l.y + self.z * l.z
    }

    /// Local polar angles of direction `d` (any length): `theta = acos(d.z)` in `[0, pi]`,
    /// `phi = atan2(d.y, d.x)` in `(-pi, pi]`.
    pub fn polar(&self, d: Vec3) -> (f32, f32) {
        let l = self.to_local(d.normalize_or(self.z));
        (l.z.clamp(-1.0, 1.0).acos(), l.y.atan2(l.x))
    }

    /// The unit world direction with local polar angles `(theta, phi)`.
    pub fn from_polar(&self, theta: f32, phi: f32) -> Vec3 {
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        self.to_world(Vec3::new(st * cp, st * sp, ct))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn skewed() -> Frame {
        Frame::from_normal_tangent(Vec3::new(0.3, -0.2, 0.9), Vec3::new(0.1, 1.0, 0.4))
    }

    #[test]
    fn orthonormal_and_right_handed() {
        let f = skewed();
        for v in [f.x, f.y, f.z] {
            assert!((v.length() - 1.0).abs() < 1e-6);
        }
        assert!(f.x.dot(f.y).abs() < 1e-6 && f.y.dot(f.z).abs() < 1e-6);
        assert!(f.z.dot(f.x).abs() < 1e-6);
        assert!((f.x.cross(f.y) - f.z).length() < 1e-6);
        // y is the tangent's part orthogonal to z, same sense.
        let t = Vec3::new(0.1, 1.0, 0.4);
        let t_perp = (t - f.z * t.dot(f.z)).normalize();
        assert!((f.y - t_perp).length() < 1e-6);
    }

    #[test]
    fn polar_angles_of_known_directions() {
        let f = Frame::from_normal_tangent(Vec3::Z, Vec3::Y);
        // Y x Z = X, so the frame is the world frame.
        assert!((f.x - Vec3::X).length() < 1e-7 && (f.y - Vec3::Y).length() < 1e-7);
        let (th, ph) = f.polar(Vec3::Z);
        assert!(th.abs() < 1e-6 && ph.abs() < 1e-6);
        let (th, ph) = f.polar(Vec3::new(0.0, 2.0, 0.0));
        assert!((th - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert!((ph - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        let (th, ph) = f.polar(Vec3::new(-1.0, 0.0, -1.0));
        assert!((th - 0.75 * std::f32::consts::PI).abs() < 1e-6);
        assert!((ph - std::f32::consts::PI).abs() < 1e-6);
    }

    #[test]
    fn polar_round_trip() {
        let f = skewed();
        for &(th, ph) in &[(0.1f32, -3.0f32), (1.2, 0.4), (2.5, 2.9), (1.55, -1.0)] {
            let d = f.from_polar(th, ph);
            assert!((d.length() - 1.0).abs() < 1e-6);
            let (th2, ph2) = f.polar(d);
            assert!((th - th2).abs() < 1e-5, "{th} {th2}");
            assert!((ph - ph2).abs() < 1e-5, "{ph} {ph2}");
            assert!((f.to_world(f.to_local(d)) - d).length() < 1e-6);
        }
    }
}
