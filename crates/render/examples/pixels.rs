//! Validation per pixel (docs/VALIDATION.md, "Per pixel"): scenes rendered from the tables
//! against the same scenes with every cloth hit path traced through the micro-geometry
//! (`clothrender --reference`), as error maps.
//!
//! ```text
//! cargo run --release -p cloth-render --example pixels -- [--size WxH] [--samples N] \
//!     [--ref-samples M] [--sun THETA,PHI]... [--views close,far] [--crossing PX] \
//!     [--out DIR] [--png-dir DIR] WEAVE.toml...
//! ```
//!
//! Per weave (its table baked on first use into the renderer's cache) and sun (world polar
//! angles in degrees, z up; default (60, -20), a side light, and (80, -20), a low sun):
//!
//! - **close**: a flat cloth over a table seen at 35 degrees from its normal, orthographic,
//!   a crossing `--crossing` pixels wide (default 20); errors per pixel and per crossing
//!   (the pixels grouped by the crossing in which their centre's ray meets the cloth's
//!   mid-plane, the crossings whole in the image);
//! - **far**: a sphere of the cloth at a real thread count, six or more cells per pixel, so
//!   that every pixel takes the table's cell average: errors per pixel, binned by the light's
//!   and the view's angle from the sphere's normal.
//!
//! Each side is rendered twice with independent seeds (`N / 2` and `M / 2` samples): the
//! mean is compared, the halves' difference gives the noise. Errors are of the luminance,
//! relative to the reference, where the reference is at least a tenth of its mean over the
//! cloth. Writes one picture per weave and view (rows: suns; columns: baked, reference,
//! error per pixel and, close, per crossing; the colour scale +-20%) and prints a Markdown
//! table.

use std::path::{Path, PathBuf};
use std::time::Instant;

use cloth_formats::SceneSpec;
use cloth_render::{Film, Lighting, Material, Scene, render, render_reference};
use glam::Vec3;
use image::{Rgb, RgbImage};

#[path = "support/font.rs"]
mod font;
#[path = "support/pixels.rs"]
mod pixels;

use pixels::{
    Halves, compare, crossing_on_plane, error_colour, group_errors, luminance, median, median_abs,
};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// The colour scale's full red and blue.
const RANGE: f64 = 0.2;
/// The close-up's orthographic view width (world units; the cloth quad is 1 x 1).
const CLOSE_WIDTH: f32 = 0.2;
/// The sphere's radius and the far view's width.
const SPHERE: f32 = 0.5;
const FAR_WIDTH: f32 = 1.15;
/// Cells per pixel at the far view's centre.
const FAR_CELLS_PER_PIXEL: f32 = 6.0;

struct Args {
    size: (u32, u32),
    samples: u32,
    ref_samples: u32,
    suns: Vec<(f32, f32)>,
    views: Vec<View>,
    crossing_px: f32,
    out: PathBuf,
    png_dir: PathBuf,
    weaves: Vec<PathBuf>,
}

fn args() -> Result<Args> {
    let mut a = Args {
        size: (320, 240),
        samples: 256,
        ref_samples: 1024,
        suns: Vec::new(),
        views: vec![View::Close, View::Far],
        crossing_px: 20.0,
        out: "target/pixels".into(),
        png_dir: "target/pixels".into(),
        weaves: Vec::new(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(s) = it.next() {
        let mut val = || it.next().ok_or_else(|| format!("{s} needs a value"));
        match s.as_str() {
            "--size" => {
                let v = val()?;
                let (w, h) = v.split_once('x').ok_or("--size WxH")?;
                a.size = (w.parse()?, h.parse()?);
            }
            "--samples" => a.samples = val()?.parse()?,
            "--ref-samples" => a.ref_samples = val()?.parse()?,
            "--crossing" => a.crossing_px = val()?.parse()?,
            "--sun" => {
                let v = val()?;
                let (t, p) = v.split_once(',').ok_or("--sun THETA,PHI")?;
                a.suns.push((t.parse()?, p.parse()?));
            }
            "--views" => {
                a.views = val()?
                    .split(',')
                    .map(|v| match v {
                        "close" => Ok(View::Close),
                        "far" => Ok(View::Far),
                        _ => Err(format!("--views takes close, far or both, not {v}")),
                    })
                    .collect::<std::result::Result<_, _>>()?;
            }
            "--out" => a.out = val()?.into(),
            "--png-dir" => a.png_dir = val()?.into(),
            _ if s.starts_with("--") => return Err(format!("unknown option {s}").into()),
            _ => a.weaves.push(s.into()),
        }
    }
    if a.weaves.is_empty() {
        return Err("give one or more weave files".into());
    }
    if a.suns.is_empty() {
        a.suns = vec![(60.0, -20.0), (80.0, -20.0)];
    }
    Ok(a)
}

fn polar(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

#[derive(Clone, Copy, PartialEq)]
enum View {
    Close,
    Far,
}

impl View {
    fn name(self) -> &'static str {
        match self {
            View::Close => "close",
            View::Far => "far",
        }
    }
}

/// The scene text of `view` for `weave`, with `tiles` and the sun, rendered with `seed`.
fn scene_text(
    view: View,
    weave: &Path,
    tiles: [f32; 2],
    sun: Vec3,
    size: (u32, u32),
    seed: u64,
    sphere_obj: &Path,
) -> String {
    let (camera, meshes) = match view {
        View::Close => (
            format!(
                "position = {:?}\nview_width = {CLOSE_WIDTH}",
                (Vec3::new(0.0, -0.6, 0.85).normalize() * 2.0).to_array()
            ),
            "[[mesh]]\nquad = [1.0, 1.0]\nmaterial = \"cloth\"\n\n\
             [[mesh]]\nquad = [6.0, 6.0]\nmaterial = \"table\"\ntranslate = [0.0, 0.0, -0.01]\n"
                .to_string(),
        ),
        View::Far => (
            format!(
                "position = {:?}\nview_width = {FAR_WIDTH}",
                (Vec3::new(0.0, -1.0, 0.35).normalize() * 3.0).to_array()
            ),
            format!(
                "[[mesh]]\nobj = {:?}\nmaterial = \"cloth\"\n",
                sphere_obj.display().to_string()
            ),
        ),
    };
    format!(
        "[camera]\nprojection = \"orthographic\"\n{camera}\nlook_at = [0.0, 0.0, 0.0]\n\
         width = {}\nheight = {}\nsamples = 1\n\n\
         [output]\nexr = \"image.exr\"\n\n         [render]\nseed = {seed}\n\n\
         [materials.cloth]\ntype = \"cloth\"\nweave = {:?}\ntiles = {:?}\n\n\
         [materials.table]\ntype = \"diffuse\"\nalbedo = [0.35, 0.3, 0.25]\n\n\
         {meshes}\n\
         [sun]\ndirection = {:?}\nirradiance = 1.0\n\n\
         [sky]\nmodel = \"uniform\"\nradiance = [0.02, 0.025, 0.035]\n",
        size.0,
        size.1,
        weave.display().to_string(),
        tiles,
        sun.to_array()
    )
}

fn load(dir: &Path, text: &str) -> Result<Scene> {
    let path = dir.join("scene.toml");
    std::fs::write(&path, text)?;
    let spec = SceneSpec::load(&path)?;
    Ok(Scene::load(spec, &cloth_precompute::Silent)?)
}

/// A UV sphere of radius [`SPHERE`] with texture coordinates (u round the z axis, v from
/// the south pole) and normals, as an OBJ.
fn write_sphere(path: &Path, rings: u32, segments: u32) -> Result<()> {
    use std::fmt::Write;
    let mut s = String::new();
    for i in 0..=rings {
        for j in 0..=segments {
            let (v, u) = (i as f32 / rings as f32, j as f32 / segments as f32);
            let (th, ph) = (std::f32::consts::PI * (1.0 - v), std::f32::consts::TAU * u);
            let n = Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
            let p = n * SPHERE;
            writeln!(
                s,
                "v {} {} {}\nvt {u} {v}\nvn {} {} {}",
                p.x, p.y, p.z, n.x, n.y, n.z
            )?;
        }
    }
    let idx = |i: u32, j: u32| i * (segments + 1) + j + 1;
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j));
            if i > 0 {
                writeln!(s, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")?;
            }
            if i + 1 < rings {
                writeln!(s, "f {a}/{a}/{a} {c}/{c}/{c} {d}/{d}/{d}")?;
            }
        }
    }
    std::fs::write(path, s)?;
    Ok(())
}

/// What the comparison needs to know of each pixel: whether it is compared, the crossing
/// it sees (close) and the light's and view's angles from the normal (far, degrees).
struct PixelPlaces {
    mask: Vec<bool>,
    crossing: Vec<Option<(i64, i64)>>,
    angles: Vec<Option<(f32, f32)>>,
}

/// Where `scene`'s pixels meet the cloth: the close view's quad (z = 0, UV `x + 1/2, y +
/// 1/2`) with `tiles` cells of `threads` crossings, or the far view's sphere, whose rim
/// pixels (a corner off the sphere) are left out.
fn places(scene: &Scene, view: View, tiles: [f32; 2], threads: [u32; 2], sun: Vec3) -> PixelPlaces {
    let cam = &scene.camera;
    let n = (cam.width * cam.height) as usize;
    let mut p = PixelPlaces {
        mask: vec![false; n],
        crossing: vec![None; n],
        angles: vec![None; n],
    };
    let r = SPHERE * 0.99;
    let sphere_hit = |o: Vec3, d: Vec3| {
        let b = o.dot(d);
        let disc = b * b - (o.length_squared() - r * r);
        (disc >= 0.0).then(|| o + d * (-b - disc.sqrt()))
    };
    for y in 0..cam.height {
        for x in 0..cam.width {
            let i = (y * cam.width + x) as usize;
            let (o, d) = cam.ray(x as f32 + 0.5, y as f32 + 0.5);
            match view {
                View::Close => {
                    p.mask[i] = true;
                    p.crossing[i] = Some(crossing_on_plane(o, d, 1.0, tiles, threads));
                }
                View::Far => {
                    let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)];
                    let whole = corners.iter().all(|&(dx, dy)| {
                        let (o, d) = cam.ray(x as f32 + dx, y as f32 + dy);
                        sphere_hit(o, d).is_some()
                    });
                    if let (true, Some(h)) = (whole, sphere_hit(o, d)) {
                        let nrm = h.normalize();
                        let deg = |c: f32| c.clamp(-1.0, 1.0).acos().to_degrees();
                        p.mask[i] = true;
                        p.angles[i] = Some((deg(nrm.dot(sun)), deg(nrm.dot(-d))));
                    }
                }
            }
        }
    }
    p
}

/// Renders `scene` with `samples` per pixel, baked or by the reference.
fn film(scene: &Scene, reference: bool, samples: u32) -> Result<Film> {
    let lights: Vec<Lighting> = scene.lightings()?;
    let light = &lights[0];
    Ok(if reference {
        render_reference(scene, light, samples, &|_, _| {})
    } else {
        render(scene, light, samples, &|_, _| {})
    })
}

/// The cloth of a loaded scene: its cell's ends and picks.
fn threads(scene: &Scene) -> [u32; 2] {
    let Material::Cloth(c) = &scene.materials[0] else {
        unreachable!("the scene's first material is the cloth")
    };
    let cell = c.cell();
    let warp = cell
        .yarns
        .iter()
        .filter(|y| y.dir == yarn_geometry::YarnDir::Warp)
        .count() as u32;
    [warp.max(1), (cell.yarns.len() as u32 - warp).max(1)]
}

/// One sun's row of the picture: the two images through one exposure (the reference's 99th
/// percentile at 0.8), the error per pixel and, if given, per crossing.
fn row(
    size: (u32, u32),
    baked: &[f64],
    reference: &[f64],
    errors: &[Option<f64>],
    crossing: Option<&[Option<f64>]>,
) -> Vec<RgbImage> {
    let mut sorted: Vec<f64> = reference.to_vec();
    sorted.sort_by(f64::total_cmp);
    let exposure = 0.8 / sorted[(sorted.len() - 1) * 99 / 100].max(1e-9);
    let srgb = |v: f64| {
        let v = (v * exposure).clamp(0.0, 1.0);
        let s = if v <= 0.003_130_8 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    };
    let grey = |img: &[f64]| {
        RgbImage::from_fn(size.0, size.1, |x, y| {
            let g = srgb(img[(y * size.0 + x) as usize]);
            Rgb([g, g, g])
        })
    };
    let map = |e: &[Option<f64>]| {
        RgbImage::from_fn(size.0, size.1, |x, y| {
            Rgb(error_colour(e[(y * size.0 + x) as usize], RANGE))
        })
    };
    let mut out = vec![grey(baked), grey(reference), map(errors)];
    out.extend(crossing.map(map));
    out
}

/// Panels side by side, rows one below the other, a label under each column.
fn picture(rows: &[Vec<RgbImage>], labels: &[&str], size: (u32, u32)) -> RgbImage {
    let (gap, label_h) = (6u32, 22u32);
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0) as u32;
    let (w, h) = (
        cols * size.0 + (cols + 1) * gap,
        rows.len() as u32 * (size.1 + gap) + gap + label_h,
    );
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    for (r, panels) in rows.iter().enumerate() {
        for (c, p) in panels.iter().enumerate() {
            let (x0, y0) = (
                gap + c as u32 * (size.0 + gap),
                gap + r as u32 * (size.1 + gap),
            );
            for (x, y, px) in p.enumerate_pixels() {
                img.put_pixel(x0 + x, y0 + y, *px);
            }
        }
    }
    for (c, l) in labels.iter().enumerate() {
        let x = (gap + c as u32 * (size.0 + gap) + size.0 / 2) as i32 - font::text_width(l) / 2;
        let y = (h - label_h + 4) as i32;
        font::text(&mut img, x, y, l, [0, 0, 0]);
    }
    img
}

fn main() -> Result<()> {
    let a = args()?;
    std::fs::create_dir_all(&a.out)?;
    std::fs::create_dir_all(&a.png_dir)?;
    let sphere = a.out.join("sphere.obj");
    write_sphere(&sphere, 96, 192)?;
    println!(
        "| weave | view | sun (θ, φ) | pixels | per pixel: median \\|err\\| (signed) | noise | per crossing: median \\|err\\| (signed), range | by angle, median \\|err\\| |"
    );
    println!("|---|---|---|---:|---|---|---|---|");
    for weave in &a.weaves {
        let weave = std::fs::canonicalize(weave)?;
        let stem = weave
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        for &view in &a.views {
            let mut rows = Vec::new();
            for &(theta, phi) in &a.suns {
                let sun = polar(theta, phi);
                let dir = a.out.join(format!("{stem}_{}_{theta}", view.name()));
                std::fs::create_dir_all(&dir)?;
                // Load once at any tiling to learn the cell's threads and period.
                let probe = load(
                    &dir,
                    &scene_text(view, &weave, [1.0, 1.0], sun, a.size, 1, &sphere),
                )?;
                let th = threads(&probe);
                let Material::Cloth(c) = &probe.materials[0] else {
                    unreachable!()
                };
                let period = c.period();
                let tiles = match view {
                    View::Close => {
                        let t = a.size.0 as f32 / (a.crossing_px * th[0] as f32 * CLOSE_WIDTH);
                        [t, t * period.x / period.y]
                    }
                    View::Far => {
                        // Cells along v: half the circumference over the cells per pixel.
                        let pixel = FAR_WIDTH / a.size.0 as f32;
                        let tv =
                            (std::f32::consts::PI * SPHERE / (pixel / FAR_CELLS_PER_PIXEL)).ceil();
                        [2.0 * tv * period.y / period.x, tv]
                    }
                };
                let t0 = Instant::now();
                let side = |reference: bool, samples: u32| -> Result<Halves> {
                    let mut halves = Vec::new();
                    for seed in [1, 2] {
                        let scene = load(
                            &dir,
                            &scene_text(view, &weave, tiles, sun, a.size, seed, &sphere),
                        )?;
                        let f = film(&scene, reference, (samples / 2).max(1))?;
                        let tag = if reference { "reference" } else { "baked" };
                        f.write(
                            None,
                            Some(&dir.join(format!("{tag}_{seed}.exr"))),
                            &(&scene.spec.output).into(),
                        )?;
                        halves.push(luminance(&f));
                    }
                    let b = halves.pop().unwrap_or_default();
                    let a = halves.pop().unwrap_or_default();
                    Ok(Halves { a, b })
                };
                let baked = side(false, a.samples)?;
                let t_baked = t0.elapsed().as_secs_f64();
                let reference = side(true, a.ref_samples)?;
                let t_ref = t0.elapsed().as_secs_f64() - t_baked;
                let pl = places(&probe, view, tiles, th, sun);
                let pe = compare(&baked, &reference, &pl.mask, 0.1);
                let compared: Vec<f64> = pe.error.iter().flatten().copied().collect();
                let noise = median(pe.noise.iter().flatten().copied());
                let mut crossing_map = None;
                let crossings = if view == View::Close {
                    let g = group_errors(&baked, &reference, &pl.crossing, 0.9);
                    // The per-crossing error painted over the crossing's pixels.
                    crossing_map = Some(
                        pl.crossing
                            .iter()
                            .map(|k| k.and_then(|k| g.get(&k).map(|e| e.0)))
                            .collect::<Vec<_>>(),
                    );
                    let g: Vec<(f64, f64)> = g.into_values().collect();
                    let lo = g.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
                    let hi = g.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
                    format!(
                        "{:.1}% ({:+.1}%), {:+.1}..{:+.1}% over {} (s.e. {:.1}%)",
                        100.0 * median_abs(g.iter().map(|e| e.0)),
                        100.0 * median(g.iter().map(|e| e.0)),
                        100.0 * lo,
                        100.0 * hi,
                        g.len(),
                        100.0 * median(g.iter().map(|e| e.1)),
                    )
                } else {
                    String::new()
                };
                let by_angle = if view == View::Far {
                    let bins = [(0.0, 60.0), (60.0, 75.0), (75.0, 85.0), (85.0, 90.0)];
                    bins.iter()
                        .map(|&(lo, hi)| {
                            let sel = pe.error.iter().zip(&pl.angles).filter_map(|(e, ang)| {
                                let (l, v) = (*ang)?;
                                let m = l.max(v);
                                (l < 90.0 && m >= lo && m < hi).then_some((*e)?)
                            });
                            let v: Vec<f64> = sel.collect();
                            format!(
                                "{lo}-{hi}°: {:.1}% ({})",
                                100.0 * median_abs(v.iter().copied()),
                                v.len()
                            )
                        })
                        .collect::<Vec<_>>()
                        .join("; ")
                } else {
                    String::new()
                };
                println!(
                    "| {stem} | {} | ({theta}, {phi}) | {} | {:.1}% ({:+.1}%) | {:.1}% | {crossings} | {by_angle} |",
                    view.name(),
                    compared.len(),
                    100.0 * median_abs(compared.iter().copied()),
                    100.0 * median(compared.iter().copied()),
                    100.0 * noise,
                );
                eprintln!(
                    "{stem} {} sun ({theta}, {phi}): tiles {tiles:?}, baked {t_baked:.1} s, reference {t_ref:.1} s",
                    view.name()
                );
                rows.push(row(
                    a.size,
                    &baked.mean(),
                    &reference.mean(),
                    &pe.error,
                    crossing_map.as_deref(),
                ));
            }
            let labels: &[&str] = match view {
                View::Close => &[
                    "baked",
                    "reference",
                    "error per pixel",
                    "error per crossing",
                ],
                View::Far => &["baked", "reference", "error per pixel"],
            };
            let png = a.png_dir.join(format!("pixels_{stem}_{}.png", view.name()));
            picture(&rows, labels, a.size).save(&png)?;
            eprintln!("wrote {}", png.display());
        }
    }
    Ok(())
}
