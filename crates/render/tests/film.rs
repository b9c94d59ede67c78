use cloth_render::{BACKGROUND_DEPTH, FilmEncoding, render};
use exr::prelude::*;

use crate::support::{flat_scene, load, polar, scene_text};

/// The EXR's L1, L2, L3 and other layers add up to its RGB, pixel by pixel (within the
/// layers' half-float rounding, 2^-11 of each non-negative part), and the PNG has the
/// image's size.
#[test]
fn exr_layers_sum_to_rgb() {
    let dir = tempfile::tempdir().unwrap();
    let scene = load(
        dir.path(),
        &flat_scene(polar(30.0, 10.0), polar(40.0, 100.0), 24, 2, 1.0, 100.0),
    );
    let light = &scene.lightings().unwrap()[0];
    let film = render(&scene, light, 2, &|_, _| {});
    let enc = FilmEncoding {
        exposure: 3.0,
        ..FilmEncoding::default()
    };
    film.write(light.png.as_deref(), light.exr.as_deref(), &enc)
        .unwrap();
    let img = read_all_flat_layers_from_file(light.exr.as_ref().unwrap()).unwrap();
    let chans = &img.layer_data[0].channel_data.list;
    let get = |name: &str| -> Vec<f32> {
        let c = chans
            .iter()
            .find(|c| c.name.to_string() == name)
            .unwrap_or_else(|| panic!("no channel {name}"));
        c.sample_data.values_as_f32().collect()
    };
    let mut nonzero = [0usize; 3];
    for c in ["R", "G", "B"] {
        let total = get(c);
        let parts: Vec<Vec<f32>> = ["L1", "L2", "L3", "other"]
            .iter()
            .map(|l| get(&format!("{l}.{c}")))
            .collect();
        assert_eq!(total.len(), 24 * 24);
        for (i, t) in total.iter().enumerate() {
            let s: f32 = parts.iter().map(|p| p[i]).sum();
            assert!(
                (s - t).abs() <= 1e-3 * t.abs().max(1e-3),
                "{c} pixel {i}: {s} vs {t}"
            );
        }
        for (k, p) in parts.iter().take(3).enumerate() {
            nonzero[k] += p.iter().filter(|&&v| v > 0.0).count();
        }
    }
    // L1, L2 and L3 all contribute somewhere.
    assert!(nonzero.iter().all(|&n| n > 0), "{nonzero:?}");
    let png = image::open(light.png.as_ref().unwrap()).unwrap();
    assert_eq!((png.width(), png.height()), (24, 24));
}

/// A close-up (about two cells across the image) shows the yarns, and a far view (50 cells
/// across) does not. Two renders with independent seeds split each image's variance in two:
/// the part they share is the picture, `cov(a, b)`, and the part they do not is the noise,
/// `var(a - b) / 2`. The close-up's picture has a coefficient of variation (its standard
/// deviation over the mean) above 0.3 and above twice its noise's; the far view, whose
/// pixels blend many cells, keeps under a third of the close-up's.
#[test]
fn close_up_shows_yarn_structure() {
    let dir = tempfile::tempdir().unwrap();
    let split = |view_width: f32, tiles: f32, sub: &str| {
        let d = dir.path().join(sub);
        std::fs::create_dir_all(&d).unwrap();
        let text = flat_scene(
            polar(20.0, 30.0),
            polar(35.0, 120.0),
            48,
            4,
            view_width,
            tiles,
        );
        let lum = |seed: u64| -> Vec<f64> {
            let mut scene = load(&d, &text);
            scene.spec.render.seed = seed;
            let film = render(&scene, &scene.lightings().unwrap()[0], 4, &|_, _| {});
            film.rgb()
                .iter()
                .map(|c| (0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z) as f64)
                .collect()
        };
        let (a, b) = (lum(1), lum(2));
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - ma) * (y - mb))
            .sum::<f64>()
            / n;
        let noise = a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / (2.0 * n);
        let mean = 0.5 * (ma + mb);
        (cov.max(0.0).sqrt() / mean, noise.sqrt() / mean)
    };
    // The 8-unit quad holds `tiles` cells across: tiles = 8 puts two cells in the view
    // 2 units wide, tiles = 200 fifty.
    let (close, close_noise) = split(2.0, 8.0, "close");
    let (far, far_noise) = split(2.0, 200.0, "far");
    eprintln!(
        "picture / noise CV: close-up {close:.3} / {close_noise:.3}, far {far:.3} / {far_noise:.3}"
    );
    assert!(close > 0.3, "close-up too uniform: {close}");
    assert!(close > 2.0 * close_noise, "{close} vs noise {close_noise}");
    assert!(
        far < close / 3.0,
        "far view {far} against the close-up's {close}"
    );
}

/// One thread and two give the same image, bit for bit.
#[test]
fn same_image_for_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let scene = load(
        dir.path(),
        &flat_scene(polar(30.0, 10.0), polar(40.0, 100.0), 40, 2, 1.0, 50.0),
    );
    let light = &scene.lightings().unwrap()[0];
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| render(&scene, light, 2, &|_, _| {}))
    };
    let (a, b) = (run(1), run(2));
    assert!(a.mean().x > 0.0);
    assert_eq!(a, b);
}

/// The image's seed (`[render] seed`) changes every pixel's noise but not the image:
/// another seed gives another image with the same mean (within 3%; measured 1.2%, the noise
/// of 1 600 pixels at 2 samples), the same seed the same image again.
#[test]
fn another_seed_gives_independent_noise() {
    let dir = tempfile::tempdir().unwrap();
    let text = flat_scene(polar(30.0, 10.0), polar(40.0, 100.0), 40, 2, 1.0, 50.0);
    let render_seed = |seed: u64| {
        let mut scene = load(dir.path(), &text);
        scene.spec.render.seed = seed;
        let light = &scene.lightings().unwrap()[0];
        render(&scene, light, 2, &|_, _| {})
    };
    let (a, b, again) = (render_seed(0), render_seed(1), render_seed(1));
    assert_eq!(b, again);
    let differ = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .filter(|(p, q)| p.total() != q.total())
        .count();
    assert!(differ * 10 > a.pixels.len() * 9, "{differ} pixels differ");
    let (ma, mb) = (a.mean(), b.mean());
    assert!(((ma - mb).abs() / ma).max_element() < 0.03, "{ma} {mb}");
}

/// The same film encodes to the same EXR bytes every time (the encoder compresses tiles on
/// several threads; their order in the file must not depend on which finishes first).
#[test]
fn exr_bytes_do_not_depend_on_the_encoders_threads() {
    use cloth_render::{Film, Passes, RadianceSplit};
    use glam::Vec3;
    let (width, height) = (640, 640);
    let pixels: Vec<RadianceSplit> = (0..width * height)
        .map(|i| {
            let x = Vec3::new((i % 97) as f32, (i % 13) as f32, (i / width) as f32) * 0.01;
            RadianceSplit {
                l1: x,
                l2: x * 0.5,
                l3: x * 0.25,
                other: Vec3::splat((i % 7) as f32),
            }
        })
        .collect();
    let film = Film {
        width,
        height,
        passes: vec![Passes::default(); pixels.len()],
        pixels,
    };
    let enc = FilmEncoding::default();
    let first = film.encode_exr(&enc).unwrap();
    for _ in 0..6 {
        assert!(film.encode_exr(&enc).unwrap() == first);
    }
}

/// `{time}` in an output path becomes the sun time's `HHMM` for one time as for several (a
/// scene with one time wrote `out_{time}.png` literally); a sun given by direction leaves the
/// path as written.
#[test]
fn output_paths_take_the_sun_time_also_for_one_time() {
    let dir = tempfile::tempdir().unwrap();
    let by_direction = flat_scene(polar(0.0, 0.0), polar(30.0, 0.0), 8, 1, 1.0, 10.0)
        .replace("out.png", "out_{time}.png");
    let (head, _) = by_direction.split_once("[sun]").unwrap();
    let sun = "[sun]\ndate = \"2005-06-21\"\ntime = \"07:30\"\ntimezone = 4.0\n\
               latitude = 55.75\nlongitude = 37.62\nirradiance = 1.0\n";
    let scene = load(dir.path(), &format!("{head}{sun}"));
    let lights = scene.lightings().unwrap();
    assert_eq!(lights.len(), 1);
    assert_eq!(
        lights[0].png.as_deref(),
        Some(dir.path().join("out_0730.png").as_path())
    );
    assert_eq!(lights[0].tag.as_deref(), Some("0730"));
    let scene = load(dir.path(), &by_direction);
    let lights = scene.lightings().unwrap();
    assert_eq!(
        lights[0].png.as_deref(),
        Some(dir.path().join("out_{time}.png").as_path())
    );
}

/// Looking straight down (orthographic, from height 3) at a diffuse quad on the left and a
/// cloth quad with gaps on the right, both in z = 0, over nothing: the EXR read back has
/// every pass under its layer name; alpha is 0 in the background, 1 on the diffuse quad and
/// between on the cloth (the background shows through its gaps); depth is the camera
/// distance 3 on both quads and the background's value elsewhere; normals are unit and +z
/// on the quads; albedo is the diffuse quad's own; no channel is negative; the attributes
/// name the primaries, the tool and the scene.
#[test]
fn exr_passes_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let body = "[camera]\nprojection = \"orthographic\"\nposition = [0, 0, 3]\n\
                look_at = [0, 0, 0]\nup = [0, 1, 0]\nview_width = 4\nwidth = 32\n\
                height = 32\nsamples = 4\n\n[output]\nexr = \"out.exr\"\n\n\
                [materials.wall]\ntype = \"diffuse\"\nalbedo = [0.2, 0.4, 0.6]\n\n\
                [[mesh]]\nquad = [1, 1]\nmaterial = \"wall\"\ntranslate = [-1, 0, 0]\n\n\
                [[mesh]]\nquad = [1, 1]\nmaterial = \"cloth\"\ntranslate = [1, 0, 0]\n\n\
                [sun]\ndirection = [0.2, 0.1, 1.0]\nirradiance = 1.0\n";
    let scene = load(dir.path(), &scene_text(body, 3.0));
    let light = &scene.lightings().unwrap()[0];
    let film = render(&scene, light, 4, &|_, _| {});
    film.write(None, light.exr.as_deref(), &(&scene.spec.output).into())
        .unwrap();
    let img = read_all_flat_layers_from_file(light.exr.as_ref().unwrap()).unwrap();
    let layer = &img.layer_data[0];
    let chans = &layer.channel_data.list;
    let mut names: Vec<String> = chans.iter().map(|c| c.name.to_string()).collect();
    names.sort();
    let mut expected: Vec<String> = ["A", "R", "G", "B", "depth.Z"]
        .into_iter()
        .map(String::from)
        .chain(
            ["L1", "L2", "L3", "other", "albedo"]
                .iter()
                .flat_map(|l| ["R", "G", "B"].map(|c| format!("{l}.{c}"))),
        )
        .chain(["X", "Y", "Z"].map(|c| format!("normal.{c}")))
        .collect();
    expected.sort();
    assert_eq!(names, expected);
    let get = |name: &str| -> Vec<f32> {
        let c = chans.iter().find(|c| c.name.to_string() == name).unwrap();
        c.sample_data.values_as_f32().collect()
    };
    for name in &names {
        assert!(
            get(name)
                .iter()
                .all(|&v| v >= 0.0 || name.starts_with("normal")),
            "{name}"
        );
    }
    let (alpha, depth) = (get("A"), get("depth.Z"));
    let normal = [get("normal.X"), get("normal.Y"), get("normal.Z")];
    let albedo = [get("albedo.R"), get("albedo.G"), get("albedo.B")];
    // Pixel centres at world x, y = (i + 0.5) / 8 - 2: the quads span |x -+ 1| < 0.5, |y| < 0.5.
    let world = |i: usize| (i as f32 + 0.5) / 8.0 - 2.0;
    let (mut cloth_alpha, mut cloth_n) = (0.0, 0);
    for i in 0..32 * 32 {
        let (x, y) = (world(i % 32), -world(i / 32));
        let inside = |cx: f32| (x - cx).abs() < 0.45 && y.abs() < 0.45;
        let outside = (x.abs() - 1.0).abs() > 0.55 || y.abs() > 0.55;
        let n = glam::Vec3::new(normal[0][i], normal[1][i], normal[2][i]);
        if outside {
            assert_eq!((alpha[i], depth[i]), (0.0, BACKGROUND_DEPTH), "pixel {i}");
            assert_eq!(n, glam::Vec3::ZERO);
        } else if inside(-1.0) || inside(1.0) {
            assert!(
                (depth[i] - 3.0).abs() < 1e-5,
                "pixel {i}: depth {}",
                depth[i]
            );
            // Half floats: 2^-11 relative.
            assert!((n.length() - 1.0).abs() < 2e-3, "pixel {i}: normal {n}");
            assert!(n.z > 0.999, "pixel {i}: normal {n}");
            if inside(-1.0) {
                assert_eq!(alpha[i], 1.0);
                let a = [albedo[0][i], albedo[1][i], albedo[2][i]];
                for (got, want) in a.iter().zip([0.2, 0.4, 0.6]) {
                    assert!((got - want).abs() < 1e-3, "pixel {i}: albedo {a:?}");
                }
            } else {
                cloth_alpha += alpha[i];
                cloth_n += 1;
                assert!(albedo[0][i] > 0.0);
            }
        }
    }
    let cloth_alpha = cloth_alpha / cloth_n as f32;
    assert!(
        cloth_alpha > 0.3 && cloth_alpha < 0.99,
        "mean alpha on the cloth {cloth_alpha}"
    );
    let attrs = &img.attributes;
    let c = attrs.chromaticities.expect("chromaticities");
    assert_eq!((c.red.0, c.red.1, c.white.0), (0.64, 0.33, 0.3127));
    let software = layer.attributes.software_name.as_ref().unwrap().to_string();
    assert_eq!(
        software,
        format!("clothrender {}", env!("CARGO_PKG_VERSION"))
    );
    let hash = layer
        .attributes
        .other
        .get(&Text::from("clothrender:sceneHash"))
        .expect("scene hash");
    let want = format!("{:016x}", scene.spec.output.scene_hash);
    assert!(
        matches!(hash, AttributeValue::Text(t) if t.to_string() == want),
        "{hash:?}"
    );
}

/// The PNG carries `sRGB`, `gAMA` and `cHRM` before its image data; its 16-bit form with
/// the clip view holds `round(65535 srgb(min(exposure x, 1)))` of every pixel, and the 8-bit
/// exponential view `round(255 srgb(1 - exp(-exposure x)))`.
#[test]
fn png_is_tagged_srgb_in_8_and_16_bits() {
    let dir = tempfile::tempdir().unwrap();
    let scene = load(
        dir.path(),
        &flat_scene(polar(30.0, 10.0), polar(40.0, 100.0), 16, 1, 1.0, 20.0),
    );
    let film = render(&scene, &scene.lightings().unwrap()[0], 1, &|_, _| {});
    let srgb = |x: f32| {
        let x = x.clamp(0.0, 1.0);
        if x <= 0.003_130_8 {
            12.92 * x
        } else {
            1.055 * x.powf(1.0 / 2.4) - 0.055
        }
    };
    for (bits, view) in [
        (16, cloth_formats::scene::ViewTransform::Clip),
        (8, cloth_formats::scene::ViewTransform::Exponential),
    ] {
        let enc = FilmEncoding {
            exposure: 4.0,
            view,
            png_bits: bits,
            scene_hash: 0,
        };
        let bytes = film.encode_png(&enc).unwrap();
        let chunk_at = |kind: &[u8]| bytes.windows(4).position(|w| w == kind);
        let idat = chunk_at(b"IDAT").unwrap();
        for kind in [b"sRGB", b"gAMA", b"cHRM"] {
            assert!(chunk_at(kind).unwrap() < idat, "{kind:?}");
        }
        let img = image::load_from_memory(&bytes).unwrap();
        let rgb = film.rgb();
        let check = |got: Vec<u32>, max: f32| {
            for (i, c) in rgb.iter().enumerate() {
                for k in 0..3 {
                    let x = c[k] * 4.0;
                    let want = match view {
                        cloth_formats::scene::ViewTransform::Clip => srgb(x.min(1.0)),
                        cloth_formats::scene::ViewTransform::Exponential => srgb(1.0 - (-x).exp()),
                    };
                    let want = (want * max + 0.5) as u32;
                    assert_eq!(got[3 * i + k], want, "pixel {i} channel {k}, {bits} bits");
                }
            }
        };
        if bits == 16 {
            check(
                img.to_rgb16()
                    .into_raw()
                    .into_iter()
                    .map(u32::from)
                    .collect(),
                65535.0,
            );
        } else {
            check(
                img.to_rgb8()
                    .into_raw()
                    .into_iter()
                    .map(u32::from)
                    .collect(),
                255.0,
            );
        }
    }
}
