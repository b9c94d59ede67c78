//! Local frames: orthonormal, right-handed, normal outward, y along the yarn.

use crate::support::{Lcg, preset_cells};

#[test]
fn frames_are_orthonormal_right_handed_and_follow_the_yarn() {
    let mut worst = 0.0f32;
    for (name, _, cell) in preset_cells() {
        for yarn in &cell.yarns {
            let tube = &yarn.tube;
            let mut rng = Lcg(yarn.index as u64 + 99);
            for _ in 0..200 {
                let t = (rng.next_f32() * tube.triangle_count() as f32) as usize;
                let f = tube.surface_point(t, rng.barycentrics()).frame;
                let err = [
                    (f.x.length() - 1.0).abs(),
                    (f.y.length() - 1.0).abs(),
                    (f.z.length() - 1.0).abs(),
                    f.x.dot(f.y).abs(),
                    f.y.dot(f.z).abs(),
                    f.z.dot(f.x).abs(),
                    (f.x.cross(f.y) - f.z).length(),
                ]
                .into_iter()
                .fold(0.0f32, f32::max);
                assert!(err <= 1e-5, "{name}: frame error {err}");
                worst = worst.max(err);
                let [a, b, c] = tube.triangle(t);
                let geometric = (b - a).cross(c - a).normalize();
                assert!(
                    f.z.dot(geometric) > 0.8,
                    "{name}: normal far from the facet"
                );
                let k = tube.triangle_vertices(t)[0] / (tube.n_sides as usize + 1);
                assert!(
                    f.y.dot(tube.tangents[k]) > 0.8,
                    "{name}: y not along the yarn"
                );
            }
        }
    }
    eprintln!("frames: worst orthonormality error {worst:e}");
}
