//! Sampling the yarn surface's Phong layer for the reference's paths.

use cloth_optics::Phong;
use glam::Vec3;
use rand::Rng;

/// A cosine-distributed unit vector about `n`.
pub(crate) fn cosine_dir(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (a, b) = n.any_orthonormal_pair();
    (a * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - u1).max(0.0).sqrt()).normalize()
}

/// Samples the direction `wi` of the other end of a Phong reflection about `n` seen from
/// `wo` (the layer is symmetric, so this serves camera and photon paths): a mixture of a
/// cosine lobe and the half-vector lobe, one-sample MIS. Returns `wi` and `f cos / pdf`,
/// `None` when the sample falls below the shading hemisphere.
pub(crate) fn sample_phong(
    phong: &Phong,
    n: Vec3,
    wo: Vec3,
    rng: &mut impl Rng,
) -> Option<(Vec3, f32)> {
    let total = phong.kd + phong.ks;
    let p_spec = if total > 0.0 { phong.ks / total } else { 0.0 };
    let e = phong.exponent.max(0.0);
    let (u0, u1, u2): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
    let wi = if u0 < p_spec {
        let ch = u1.powf(1.0 / (e + 1.0));
        let sh = (1.0 - ch * ch).max(0.0).sqrt();
        let phi = std::f32::consts::TAU * u2;
        let (a, b) = n.any_orthonormal_pair();
        let h = a * (sh * phi.cos()) + b * (sh * phi.sin()) + n * ch;
        (2.0 * wo.dot(h) * h - wo).normalize_or_zero()
    } else {
        cosine_dir(n, u1, u2)
    };
    let ci = n.dot(wi);
    if ci <= 0.0 || n.dot(wo) <= 0.0 {
        return None;
    }
    let h = (wi + wo).normalize_or_zero();
    let (nh, oh) = (n.dot(h), wo.dot(h));
    let pdf_spec = if nh > 0.0 && oh > 0.0 {
        (e + 1.0) / std::f32::consts::TAU * nh.powf(e) / (4.0 * oh)
    } else {
        0.0
    };
    let pdf = p_spec * pdf_spec + (1.0 - p_spec) * ci / std::f32::consts::PI;
    if pdf <= 0.0 {
        return None;
    }
    Some((wi, phong.eval(n, wi, wo) * ci / pdf))
}
