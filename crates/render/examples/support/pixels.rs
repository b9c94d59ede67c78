//! A baked render against `clothrender --reference`'s image of the same scene, pixel by
//! pixel and crossing by crossing (docs/VALIDATION.md, "Per pixel"). Each side is rendered
//! twice with independent seeds: their mean is the image, their difference its noise.

use std::collections::BTreeMap;

use cloth_render::Film;
use glam::Vec3;

/// Rec. 709 luminance of every pixel of `film`.
pub fn luminance(film: &Film) -> Vec<f64> {
    film.rgb()
        .iter()
        .map(|p| 0.2126 * p.x as f64 + 0.7152 * p.y as f64 + 0.0722 * p.z as f64)
        .collect()
}

/// One side (baked or reference) as two independent halves of its samples.
pub struct Halves {
    pub a: Vec<f64>,
    pub b: Vec<f64>,
}

impl Halves {
    /// The image: the halves' mean.
    pub fn mean(&self) -> Vec<f64> {
        self.a
            .iter()
            .zip(&self.b)
            .map(|(a, b)| 0.5 * (a + b))
            .collect()
    }

    /// The standard error of pixel `i`'s mean, estimated from the halves' difference.
    fn std_err(&self, i: usize) -> f64 {
        0.5 * (self.a[i] - self.b[i]).abs()
    }
}

/// The signed relative error of each pixel, `(baked - reference) / reference`, and the
/// standard error of that difference relative to the reference; `None` where not compared.
pub struct PixelErrors {
    pub error: Vec<Option<f64>>,
    pub noise: Vec<Option<f64>>,
}

/// Compares the pixels where `mask` holds and the reference is at least `floor` times its
/// mean over the mask (a gap or a shadow's few photons would give relative errors of noise).
pub fn compare(baked: &Halves, reference: &Halves, mask: &[bool], floor: f64) -> PixelErrors {
    let (b, r) = (baked.mean(), reference.mean());
    let masked: Vec<f64> = (0..r.len()).filter(|&i| mask[i]).map(|i| r[i]).collect();
    let level = floor * masked.iter().sum::<f64>() / masked.len().max(1) as f64;
    let (mut error, mut noise) = (vec![None; r.len()], vec![None; r.len()]);
    for i in 0..r.len() {
        if mask[i] && r[i] > level && r[i] > 0.0 {
            error[i] = Some(b[i] / r[i] - 1.0);
            noise[i] = Some(baked.std_err(i).hypot(reference.std_err(i)) / r[i]);
        }
    }
    PixelErrors { error, noise }
}

/// The crossing that the ray `o + t d` meets the plane `z = 0` in, on a `quad x quad` quad
/// centred at the origin (UV `x / quad + 1/2, y / quad + 1/2`) with `tiles` cells per UV unit
/// of `threads` crossings each: `(column, row)` counted over the whole quad.
pub fn crossing_on_plane(
    o: Vec3,
    d: Vec3,
    quad: f32,
    tiles: [f32; 2],
    threads: [u32; 2],
) -> (i64, i64) {
    let q = o + d * (-o.z / d.z);
    let at = |x: f32, k: usize| ((x / quad + 0.5) * tiles[k] * threads[k] as f32).floor() as i64;
    (at(q.x, 0), at(q.y, 1))
}

/// Per group of pixels (`groups[i]`, e.g. the crossing pixel `i` sees): `sum baked / sum
/// reference - 1`, and its standard error from the halves; only the groups with at least
/// `min_share` of the largest group's pixels (the crossings whole in the image).
pub fn group_errors(
    baked: &Halves,
    reference: &Halves,
    groups: &[Option<(i64, i64)>],
    min_share: f64,
) -> BTreeMap<(i64, i64), (f64, f64)> {
    // Per group: pixels, and the sums of each half of each side.
    let mut sums: BTreeMap<(i64, i64), (usize, [f64; 4])> = BTreeMap::new();
    for (i, g) in groups.iter().enumerate() {
        if let Some(g) = g {
            let e = sums.entry(*g).or_default();
            e.0 += 1;
            for (s, v) in
                e.1.iter_mut()
                    .zip([baked.a[i], baked.b[i], reference.a[i], reference.b[i]])
            {
                *s += v;
            }
        }
    }
    let largest = sums.values().map(|s| s.0).max().unwrap_or(0);
    sums.into_iter()
        .filter(|(_, s)| s.0 as f64 >= min_share * largest as f64 && s.1[2] + s.1[3] > 0.0)
        .map(|(g, (_, [ba, bb, ra, rb]))| {
            let (b, r) = (ba + bb, ra + rb);
            // The halves' difference over their sum is the relative error of their mean.
            let se = (ba - bb).hypot(ra - rb) / r;
            (g, (b / r - 1.0, se))
        })
        .collect()
}

/// The median of `|v|`; NaN when empty.
pub fn median_abs(v: impl IntoIterator<Item = f64>) -> f64 {
    quantile_abs(v, 0.5)
}

/// The `q` quantile of `|v|`; NaN when empty.
pub fn quantile_abs(v: impl IntoIterator<Item = f64>, q: f64) -> f64 {
    let mut a: Vec<f64> = v.into_iter().map(f64::abs).collect();
    if a.is_empty() {
        return f64::NAN;
    }
    a.sort_by(f64::total_cmp);
    a[((a.len() - 1) as f64 * q).round() as usize]
}

/// The median of `v` (signed); NaN when empty.
pub fn median(v: impl IntoIterator<Item = f64>) -> f64 {
    let mut a: Vec<f64> = v.into_iter().collect();
    if a.is_empty() {
        return f64::NAN;
    }
    a.sort_by(f64::total_cmp);
    a[(a.len() - 1) / 2]
}

/// A diverging colour for the signed error `e`: blue below zero, white at zero, red above,
/// full at `+-range`; `None` (not compared) dark grey.
pub fn error_colour(e: Option<f64>, range: f64) -> [u8; 3] {
    let Some(e) = e else {
        return [64, 64, 64];
    };
    let t = (e / range).clamp(-1.0, 1.0);
    let fade = |t: f64| (255.0 * (1.0 - t.abs())).round() as u8;
    if t >= 0.0 {
        [255, fade(t), fade(t)]
    } else {
        [fade(t), fade(t), 255]
    }
}
