//! Per-pixel noise where a bright floor shows through a cloth's gaps, against the noise of
//! the same cloth over a black floor (nothing showing through), in `testdata/scenes/
//! tablecloth.toml` at a chosen thread count.
//!
//! `cargo run --release -p cloth-benches --example see_through [tiles] [spp] [reference spp]`
//!
//! Each case is rendered twice with different seeds; a pixel's noise is the standard
//! deviation of `(a - b) / sqrt 2` over the cloth's pixels (where the black-floor image is
//! lit, one pixel in from the cloth's edge), relative to their mean luminance. With a
//! reference sample count, the 16-spp image's mean over the cloth is compared with that
//! render's (defaults: 500 cells per metre, 16 spp, no reference).

use std::path::Path;

use cloth_formats::scene::SceneSpec;
use cloth_render::{Scene, render};
use glam::Vec3;

fn luminance(path: &Path, tiles: f32, floor: f32, seed: u64, spp: u32) -> Vec<f32> {
    let text = std::fs::read_to_string(path).expect("the tablecloth scene");
    let text = text
        .replace(
            "tiles = [500.0, 500.0]",
            &format!("tiles = [{tiles}, {tiles}]"),
        )
        .replace(
            "albedo = [0.8, 0.8, 0.8]",
            &format!("albedo = [{floor}, {floor}, {floor}]"),
        );
    let text = format!("{text}\n[render]\nseed = {seed}\n");
    let spec = SceneSpec::from_toml_str(&text, path).expect("a valid scene");
    let scene = Scene::load(spec, &cloth_precompute::Silent).expect("the scene loads");
    let light = &scene.lightings().expect("its lighting")[0];
    let film = render(&scene, light, spp, &|_, _| {});
    film.rgb()
        .iter()
        .map(|c| c.dot(Vec3::new(0.2126, 0.7152, 0.0722)))
        .collect()
}

fn main() {
    let arg = |i: usize| std::env::args().nth(i);
    let tiles: f32 = arg(1).and_then(|a| a.parse().ok()).unwrap_or(500.0);
    let spp: u32 = arg(2).and_then(|a| a.parse().ok()).unwrap_or(16);
    let reference: Option<u32> = arg(3).and_then(|a| a.parse().ok());
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../testdata/scenes/tablecloth.toml");
    let (w, h) = (320usize, 240usize);
    let black = [1, 2].map(|s| luminance(&path, tiles, 0.0, s, spp));
    let white = [1, 2].map(|s| luminance(&path, tiles, 0.8, s, spp));
    let lit = |i: usize| black[0][i] > 1e-4 && black[1][i] > 1e-4;
    let cloth: Vec<usize> = (0..w * h)
        .filter(|&i| {
            let (x, y) = (i % w, i / w);
            x > 0
                && y > 0
                && x + 1 < w
                && y + 1 < h
                && [i, i - 1, i + 1, i - w, i + w].iter().all(|&j| lit(j))
        })
        .collect();
    let mean =
        |img: &[f32]| cloth.iter().map(|&i| f64::from(img[i])).sum::<f64>() / cloth.len() as f64;
    let noise = |pair: &[Vec<f32>; 2]| {
        let d: Vec<f64> = cloth
            .iter()
            .map(|&i| f64::from(pair[0][i] - pair[1][i]) / 2f64.sqrt())
            .collect();
        let m = d.iter().sum::<f64>() / d.len() as f64;
        let var = d.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / d.len() as f64;
        var.sqrt() / mean(&pair[0])
    };
    let (nb, nw) = (noise(&black), noise(&white));
    println!(
        "tiles {tiles}, {spp} spp, {} cloth pixels: noise over a black floor {:.2}%, over the \
         bright floor {:.2}% (ratio {:.2}); mean over the cloth {:.5} and {:.5}",
        cloth.len(),
        100.0 * nb,
        100.0 * nw,
        nw / nb,
        mean(&black[0]),
        mean(&white[0]),
    );
    if let Some(r) = reference {
        let reference = luminance(&path, tiles, 0.8, 9, r);
        let (m, m_ref) = (mean(&white[0]), mean(&reference));
        println!(
            "mean over the cloth at {spp} spp {m:.6}, at {r} spp {m_ref:.6}: {:+.2}%",
            100.0 * (m / m_ref - 1.0)
        );
    }
}
