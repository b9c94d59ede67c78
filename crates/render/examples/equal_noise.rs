//! The time each renderer needs to reach equal noise: 1% relative standard error of the
//! image mean (docs/PERFORMANCE.md, "Equal noise").
//!
//! For each renderer, two renders of the same scene with `s` samples per pixel and seeds 1
//! and 2 (`[render] seed`), alternating with the other renderer's: two independent images
//! `A`, `B`. The variance of the `s`-sample image mean is `mean_p((A_p - B_p)^2 / 2) / P`
//! (pixels are independent); times `s`, it is the variance per sample pass at this sample
//! count (the samples of a pixel are stratified, so it falls faster than `1/s` and is quoted
//! at the `s` it was measured at). The passes for 1% relative error are
//! `N = s var_s / (0.01 * mean)^2`, and the time to reach it `N` times the time of one pass.
//!
//! Because the baked renderer's noise falls faster than `1/s` (its samples are stratified
//! over sub-pixel yarn texture), the ratio depends on the noise level it is taken at. With
//! `--pixel-noise P`, the baked renderer's sample count is raised along 4, 6, 8, 12, 16, 24,
//! ... until one pixel's relative noise (root mean pixel variance over root mean squared
//! pixel) is at most `P`% (two seeds at each count), then bisected down to the count that
//! reaches it with the count below missing; its time to the noise it reached is the time of
//! that render, measured, and the reference's the passes it needs for the same noise,
//! extrapolated from `--ref-samples` (its variance falls as `1/s`: its walks are not
//! stratified past their first steps).
//!
//! ```text
//! cargo run --release -p cloth-render --example equal_noise -- \
//!     [SCENE.toml] [--size WxH] [--image K] [--samples S] [--ref-samples S] [--pixel-noise P]
//! ```
//!
//! Default: testdata/scenes/figure5.toml at its own size (1280 x 720), its second image
//! (11:00), 16 samples for both renderers.

use std::time::Instant;

use cloth_formats::SceneSpec;
use cloth_render::{Film, LAYER_NAMES, Lighting, Scene, render, render_reference};

struct Args {
    scene: String,
    /// The image size; the scene's own without it.
    size: Option<(u32, u32)>,
    image: usize,
    samples: u32,
    ref_samples: u32,
    /// The per-pixel relative noise (percent) the baked renderer's sample count is raised
    /// to.
    pixel_noise: Option<f64>,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        scene: "testdata/scenes/figure5.toml".into(),
        size: None,
        image: 1,
        samples: 16,
        ref_samples: 16,
        pixel_noise: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(s) = it.next() {
        let mut val = || it.next().ok_or(format!("{s} needs a value"));
        let num = |v: String| v.parse::<u32>().map_err(|e| format!("{s}: {e}"));
        match s.as_str() {
            "--size" => {
                let v = val()?;
                let (w, h) = v
                    .split_once('x')
                    .ok_or(format!("--size {v}: expected WxH"))?;
                a.size = Some((
                    w.parse().map_err(|e| format!("--size: {e}"))?,
                    h.parse().map_err(|e| format!("--size: {e}"))?,
                ));
            }
            "--image" => a.image = num(val()?)? as usize,
            "--samples" => a.samples = num(val()?)?.max(1),
            "--ref-samples" => a.ref_samples = num(val()?)?.max(1),
            "--pixel-noise" => {
                let v = val()?;
                let p: f64 = v.parse().map_err(|e| format!("--pixel-noise {v}: {e}"))?;
                if p.is_nan() || p <= 0.0 {
                    return Err(format!("--pixel-noise {v}: expected a percentage above 0"));
                }
                a.pixel_noise = Some(p);
            }
            _ => a.scene = s,
        }
    }
    Ok(a)
}

/// What the two renders of one renderer give.
struct Noise {
    /// Image mean (grey: mean of the channels).
    mean: f64,
    /// `s` times the variance of the `s`-sample image mean: per sample pass, at `s`.
    var1: f64,
    /// Seconds per sample pass over the image.
    pass: f64,
    /// Mean over the pixels of a pixel's variance per pass (as `var1`), over the mean
    /// squared pixel: the squared relative noise of a single pixel per pass.
    pixel_rel_var1: f64,
}

impl Noise {
    fn samples_for(&self, rse: f64) -> f64 {
        self.var1 / (rse * self.mean).powi(2)
    }

    /// One pixel's relative noise at the `s` samples the renders had.
    fn pixel_noise(&self, s: u32) -> f64 {
        (self.pixel_rel_var1 / s as f64).sqrt()
    }
}

/// The baked renderer's sample counts tried for `--pixel-noise`.
const LADDER: [u32; 14] = [4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384];

fn grey(f: &Film) -> Vec<f64> {
    f.rgb()
        .iter()
        .map(|c| (c.x as f64 + c.y as f64 + c.z as f64) / 3.0)
        .collect()
}

/// Renders `scene` with seed `seed` through `go`, and the seconds it took.
fn timed(scene: &mut Scene, seed: u64, go: impl Fn(&Scene) -> Film) -> (Film, f64) {
    scene.spec.render.seed = seed;
    let t = Instant::now();
    let film = go(scene);
    (film, t.elapsed().as_secs_f64())
}

/// The noise of renders `f1` and `f2` (seeds 1 and 2, `s` spp each), which took `secs`
/// together.
fn noise(s: u32, f1: &Film, f2: &Film, secs: f64) -> Noise {
    let (a, b) = (grey(f1), grey(f2));
    let p = a.len() as f64;
    let mut d2 = 0.0;
    let mut sum = 0.0;
    let mut sq = 0.0;
    for (&a, &b) in a.iter().zip(&b) {
        d2 += (a - b).powi(2) / 2.0;
        sum += (a + b) / 2.0;
        sq += (a * a + b * b) / 2.0;
    }
    Noise {
        mean: sum / p,
        var1: s as f64 * d2 / p / p,
        pass: secs / (2 * s) as f64,
        pixel_rel_var1: s as f64 * d2 / sq,
    }
}

/// [`noise`], printed with each layer's share of the variance of the image mean.
fn measure(name: &str, s: u32, f1: &Film, f2: &Film, secs: f64) -> Noise {
    let n = noise(s, f1, f2, secs);
    let (mean, var1, pass) = (n.mean, n.var1, n.pass);
    let p = f1.pixels.len() as f64;
    eprintln!(
        "{name}: mean {mean:.5}, 2 x {s} spp in {secs:.2} s ({pass:.3} s per pass), relative \
         s.e. of the mean per pass {:.5}%, {:.3} passes for 1%",
        100.0 * var1.sqrt() / mean,
        n.samples_for(0.01)
    );
    eprintln!(
        "{name}: relative noise of one pixel per pass {:.1}%, {:.0} passes for 1% per pixel \
         ({:.2}% at these {s} spp)",
        100.0 * n.pixel_rel_var1.sqrt(),
        n.pixel_rel_var1 / 1e-4,
        100.0 * n.pixel_noise(s)
    );
    // Where the noise is: each layer's own variance of the image mean, as a share of the
    // total's (the shares need not add to 100%: layers of one sample covary).
    let layer = |f: &Film, k: usize| -> Vec<f64> {
        f.pixels
            .iter()
            .map(|px| {
                let c = [px.l1, px.l2, px.l3, px.other][k];
                (c.x as f64 + c.y as f64 + c.z as f64) / 3.0
            })
            .collect()
    };
    let shares: Vec<String> = LAYER_NAMES
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let (a, b) = (layer(f1, k), layer(f2, k));
            let d2: f64 = a.iter().zip(&b).map(|(&a, &b)| (a - b).powi(2) / 2.0).sum();
            format!("{name} {:.0}%", 100.0 * s as f64 * d2 / p / p / var1)
        })
        .collect();
    eprintln!(
        "{name}: variance of the mean by layer: {}",
        shares.join(", ")
    );
    n
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse()?;
    let mut spec = SceneSpec::load(args.scene.as_ref())?;
    if let Some(size) = args.size {
        (spec.camera.width, spec.camera.height) = size;
    }
    let size = (spec.camera.width, spec.camera.height);
    let mut scene = Scene::load(spec, &cloth_precompute::Silent)?;
    let lights = scene.lightings()?;
    let light: &Lighting = lights
        .get(args.image)
        .ok_or(format!("the scene has {} images", lights.len()))?;
    eprintln!(
        "{} at {} x {}, image {} ({}), {} threads",
        args.scene,
        size.0,
        size.1,
        args.image,
        light.tag.as_deref().unwrap_or("-"),
        rayon::current_num_threads()
    );
    let rs = args.ref_samples;
    let s = match args.pixel_noise {
        None => args.samples,
        Some(target) => {
            // One pixel's relative noise (percent) of the baked renderer at `s` samples.
            let at = |scene: &mut Scene, s: u32| {
                let go = |scene: &Scene| render(scene, light, s, &|_, _| {});
                let (f1, t1) = timed(scene, 1, go);
                let (f2, t2) = timed(scene, 2, go);
                let at = 100.0 * noise(s, &f1, &f2, t1 + t2).pixel_noise(s);
                eprintln!("baked at {s} spp: one pixel's relative noise {at:.3}%");
                at
            };
            // The ladder brackets the count; bisection then narrows the bracket to the
            // count that reaches the target with the one below it missing.
            let mut missed = 0;
            let mut reached = None;
            for &s in &LADDER {
                if at(&mut scene, s) <= target {
                    reached = Some(s);
                    break;
                }
                missed = s;
            }
            let mut reached = reached.ok_or(format!(
                "the baked renderer did not reach {target}% per pixel by {} spp",
                LADDER[LADDER.len() - 1]
            ))?;
            while reached - missed > 1 {
                let mid = (missed + reached) / 2;
                if at(&mut scene, mid) <= target {
                    reached = mid;
                } else {
                    missed = mid;
                }
            }
            reached
        }
    };
    // The renders alternate, so that the machine's speed, which drifts over a minute,
    // weighs on both renderers alike.
    let baked_go = |scene: &Scene| render(scene, light, s, &|_, _| {});
    let ref_go = |scene: &Scene| render_reference(scene, light, rs, &|_, _| {});
    let (b1, tb1) = timed(&mut scene, 1, baked_go);
    let (r1, tr1) = timed(&mut scene, 1, ref_go);
    let (b2, tb2) = timed(&mut scene, 2, baked_go);
    let (r2, tr2) = timed(&mut scene, 2, ref_go);
    let baked = measure("baked", s, &b1, &b2, tb1 + tb2);
    let reference = measure("reference", rs, &r1, &r2, tr1 + tr2);
    let (tb, tr) = (
        baked.samples_for(0.01) * baked.pass,
        reference.samples_for(0.01) * reference.pass,
    );
    println!(
        "| renderer | image mean | s per pass | rel. s.e. per pass | passes for 1% | time for 1% |"
    );
    println!("|---|---|---|---|---|---|");
    for (name, n, t) in [("baked", &baked, tb), ("reference", &reference, tr)] {
        println!(
            "| {name} | {:.5} | {:.3} | {:.3}% | {:.3} | {:.3} s |",
            n.mean,
            n.pass,
            100.0 * n.var1.sqrt() / n.mean,
            n.samples_for(0.01),
            t
        );
    }
    println!(
        "\nratio (reference / baked time to 1% relative standard error): {:.1}x",
        tr / tb
    );
    let per_pixel = |n: &Noise| n.pixel_rel_var1 / 1e-4 * n.pass;
    println!(
        "per-pixel noise: time for 1% relative noise per pixel, baked {:.1} s, reference {:.1} \
         s, ratio {:.1}x",
        per_pixel(&baked),
        per_pixel(&reference),
        per_pixel(&reference) / per_pixel(&baked)
    );
    if let Some(target) = args.pixel_noise {
        // Equal noise: the noise the baked image reached at `s` samples (at most the
        // target), in the time of that render, measured; the reference's time to the same
        // noise, extrapolated.
        let reached = baked.pixel_noise(s);
        let ref_passes = reference.pixel_rel_var1 / reached.powi(2);
        let (tb, tr) = (s as f64 * baked.pass, ref_passes * reference.pass);
        println!(
            "at equal noise, {:.3}% per pixel (the least baked count to reach {target}%): \
             baked {s} spp in {tb:.1} s, reference {ref_passes:.0} spp in {tr:.0} s, ratio \
             {:.1}x",
            100.0 * reached,
            tr / tb
        );
    }
    println!(
        "image means differ by {:+.1}% (reference - baked)",
        100.0 * (reference.mean - baked.mean) / baked.mean
    );
    Ok(())
}
