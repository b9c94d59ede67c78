//! The validation plot: baked against reference values on log-log axes, one point per
//! (weave, albedo, light-view pair, model), with the line y = x, the band of +-5% around
//! it and the reference's standard error as horizontal bars. Drawn into an RGB buffer
//! with the built-in pixel font (`font.rs`) and written as PNG.

use std::path::Path;

use image::{Rgb, RgbImage};

use crate::font::{put, text, text_width};

/// One line of the validation CSV.
pub struct Row {
    pub weave: String,
    pub albedo: f64,
    /// Light theta, phi and view theta, phi, degrees.
    pub pair: [f64; 4],
    pub reference: f64,
    pub std_err: f64,
    /// The baked models, in [`MODELS`] order.
    pub baked: [f64; 4],
}

impl Row {
    /// Baked model `m`'s signed error against the reference, in percent.
    pub fn error(&self, m: usize) -> f64 {
        100.0 * (self.baked[m] / self.reference - 1.0)
    }
}

/// Model names (CSV columns after the reference's) and their colours.
pub const MODELS: [(&str, [u8; 3]); 4] = [
    ("paper", [214, 39, 40]),
    ("refl", [255, 127, 14]),
    ("b2", [44, 160, 44]),
    ("b3", [31, 119, 180]),
];

/// Reads the CSV that `validate` writes
/// (`weave,albedo,theta_l,phi_l,theta_v,phi_v,reference,ref_std_err,paper,refl,b2,b3`).
pub fn read_csv(path: &Path) -> Result<Vec<Row>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines().enumerate();
    let want = "weave,albedo,theta_l,phi_l,theta_v,phi_v,reference,ref_std_err,paper,refl,b2,b3";
    match lines.next() {
        Some((_, h)) if h.trim() == want => {}
        _ => return Err(format!("{}:1: expected the header {want}", path.display())),
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let num = |k: usize| -> Result<f64, String> {
            f.get(k).and_then(|s| s.trim().parse().ok()).ok_or(format!(
                "{}:{}: field {} is not a number",
                path.display(),
                i + 1,
                k + 1
            ))
        };
        if f.len() != 12 {
            return Err(format!(
                "{}:{}: expected 12 fields, got {}",
                path.display(),
                i + 1,
                f.len()
            ));
        }
        rows.push(Row {
            weave: f[0].trim().to_string(),
            albedo: num(1)?,
            pair: [num(2)?, num(3)?, num(4)?, num(5)?],
            reference: num(6)?,
            std_err: num(7)?,
            baked: [num(8)?, num(9)?, num(10)?, num(11)?],
        });
    }
    Ok(rows)
}

const W: u32 = 960;
const H: u32 = 860;
/// The plot area: left, top, right, bottom.
const AREA: (i32, i32, i32, i32) = (100, 40, 720, 760);

/// Draws `rows` and writes the PNG to `out`; returns how many values were left out (not
/// positive, so not on log axes).
pub fn plot(rows: &[Row], out: &Path) -> Result<usize, String> {
    let mut skipped = 0;
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for r in rows {
        for v in std::iter::once(r.reference).chain(r.baked) {
            if v > 0.0 && v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !lo.is_finite() {
        return Err("no positive values to plot".into());
    }
    // Whole decades around the data.
    let (d0, d1) = (
        lo.log10().floor() as i32,
        hi.log10().ceil().max(lo.log10().floor() + 1.0) as i32,
    );
    let (l, t, rgt, b) = AREA;
    let to_x = |v: f64| l as f64 + (v.log10() - d0 as f64) / (d1 - d0) as f64 * (rgt - l) as f64;
    let to_y = |v: f64| b as f64 - (v.log10() - d0 as f64) / (d1 - d0) as f64 * (b - t) as f64;
    let from_px =
        |x: f64| 10f64.powf(d0 as f64 + (x - l as f64) / (rgt - l) as f64 * (d1 - d0) as f64);
    let from_py =
        |y: f64| 10f64.powf(d0 as f64 + (b as f64 - y) / (b - t) as f64 * (d1 - d0) as f64);

    let mut img = RgbImage::from_pixel(W, H, Rgb([255, 255, 255]));
    // The +-5% band, then the grid, then y = x.
    for py in t..=b {
        for px in l..=rgt {
            let (x, y) = (from_px(px as f64), from_py(py as f64));
            if y >= 0.95 * x && y <= 1.05 * x {
                put(&mut img, px, py, [190, 215, 240]);
            }
        }
    }
    for d in d0..=d1 {
        for m in 1..10 {
            let v = 10f64.powi(d) * m as f64;
            if v > 10f64.powi(d1) * 1.0001 {
                break;
            }
            let (x, y) = (to_x(v).round() as i32, to_y(v).round() as i32);
            let (grid, tick) = if m == 1 {
                ([200, 200, 200], 10)
            } else {
                ([238, 238, 238], 5)
            };
            line(&mut img, (x, t), (x, b), grid);
            line(&mut img, (l, y), (rgt, y), grid);
            line(&mut img, (x, b), (x, b + tick), [0, 0, 0]);
            line(&mut img, (l - tick, y), (l, y), [0, 0, 0]);
            if m == 1 {
                let s = decade_label(d);
                let w = text_width(&s);
                text(&mut img, x - w / 2, b + 16, &s, [0, 0, 0]);
                text(&mut img, l - 16 - w, y - 7, &s, [0, 0, 0]);
            }
        }
    }
    line(&mut img, (l, b), (rgt, t), [90, 90, 90]);
    line(&mut img, (l, t), (l, b), [0, 0, 0]);
    line(&mut img, (l, b), (rgt, b), [0, 0, 0]);
    line(&mut img, (rgt, t), (rgt, b), [0, 0, 0]);
    line(&mut img, (l, t), (rgt, t), [0, 0, 0]);
    let title = "reference";
    text(
        &mut img,
        (l + rgt) / 2 - text_width(title) / 2,
        b + 44,
        title,
        [0, 0, 0],
    );
    text(&mut img, 10, t - 30, "baked", [0, 0, 0]);

    // The points: colour by model, marker by albedo, the reference's s.e. as a bar.
    let albedos = {
        let mut a: Vec<f64> = rows.iter().map(|r| r.albedo).collect();
        a.sort_by(f64::total_cmp);
        a.dedup();
        a
    };
    let marker_of = |albedo: f64| albedos.iter().position(|&a| a == albedo).unwrap_or(0) % 3;
    for r in rows {
        for (k, &v) in r.baked.iter().enumerate() {
            if !(v > 0.0 && r.reference > 0.0) {
                skipped += 1;
                continue;
            }
            let colour = MODELS[k].1;
            let (x, y) = (to_x(r.reference).round() as i32, to_y(v).round() as i32);
            if r.std_err > 0.0 {
                let x0 = to_x((r.reference - r.std_err).max(r.reference * 1e-3)).round() as i32;
                let x1 = to_x(r.reference + r.std_err).round() as i32;
                line(&mut img, (x0, y), (x1, y), colour);
            }
            marker(&mut img, x, y, marker_of(r.albedo), colour);
        }
    }
    // Legend to the right of the plot.
    let lx = rgt + 30;
    let mut ly = t + 10;
    text(&mut img, lx, ly, "model", [0, 0, 0]);
    ly += 26;
    for (name, colour) in MODELS {
        marker(&mut img, lx + 6, ly + 7, 0, colour);
        let label = if name == "refl" { "+refl" } else { name };
        text(&mut img, lx + 22, ly, label, [0, 0, 0]);
        ly += 24;
    }
    ly += 16;
    text(&mut img, lx, ly, "albedo", [0, 0, 0]);
    ly += 26;
    for (i, a) in albedos.iter().enumerate() {
        marker(&mut img, lx + 6, ly + 7, i % 3, [60, 60, 60]);
        text(&mut img, lx + 22, ly, &format!("{a}"), [0, 0, 0]);
        ly += 24;
    }
    ly += 16;
    for (y, s) in [(0, "band: +-5%"), (22, "line: y = x")] {
        text(&mut img, lx, ly + y, s, [0, 0, 0]);
    }

    let mut bytes = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut bytes),
        img.as_raw(),
        W,
        H,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| e.to_string())?;
    cloth_formats::output::write_file(out, &bytes, &[]).map_err(|e| e.to_string())?;
    Ok(skipped)
}

/// `10^d` written out: 0.001, 0.01, 0.1, 1, 10.
fn decade_label(d: i32) -> String {
    if d >= 0 {
        format!("{}", 10u64.pow(d as u32))
    } else {
        format!("{:.*}", (-d) as usize, 10f64.powi(d))
    }
}

/// A one-pixel line (Bresenham).
fn line(img: &mut RgbImage, (mut x0, mut y0): (i32, i32), (x1, y1): (i32, i32), c: [u8; 3]) {
    let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
    let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
    let mut err = dx + dy;
    loop {
        put(img, x0, y0, c);
        if x0 == x1 && y0 == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x0 += sx;
        }
        if e2 <= dx {
            err += dx;
            y0 += sy;
        }
    }
}

/// Marker `kind` centred at `(x, y)`: 0 a disc, 1 a square outline, 2 a triangle outline.
fn marker(img: &mut RgbImage, x: i32, y: i32, kind: usize, c: [u8; 3]) {
    let r = 5;
    match kind {
        0 => {
            for dy in -r..=r {
                for dx in -r..=r {
                    if dx * dx + dy * dy <= r * r {
                        put(img, x + dx, y + dy, c);
                    }
                }
            }
        }
        1 => {
            for k in -r..=r {
                for w in 0..2 {
                    put(img, x + k, y - r + w, c);
                    put(img, x + k, y + r - w, c);
                    put(img, x - r + w, y + k, c);
                    put(img, x + r - w, y + k, c);
                }
            }
        }
        _ => {
            for w in 0..2 {
                let (top, bl, br) = (
                    (x, y - r - 1 + w),
                    (x - r - 1 + w, y + r - w),
                    (x + r + 1 - w, y + r - w),
                );
                line(img, top, bl, c);
                line(img, top, br, c);
                line(img, bl, br, c);
            }
        }
    }
}
