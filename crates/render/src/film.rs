//! The film: per-pixel layers, and their files: EXR (linear, with the layers) and PNG
//! (tone-mapped sRGB), both written atomically.

use std::path::Path;

use cloth_formats::Staged;

use glam::Vec3;

use crate::FilmError;
use crate::integrator::Layers as Px;

/// A rendered image: the mean radiance of every pixel, by layer, rows from the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Px>,
}

/// EXR layer names of [`Px`](crate::Layers), in order l1, l2, l3, other.
pub const LAYER_NAMES: [&str; 4] = ["L1", "L2", "L3", "other"];

impl Film {
    /// Colour of every pixel.
    pub fn rgb(&self) -> Vec<Vec3> {
        self.pixels.iter().map(Px::total).collect()
    }

    /// Mean colour over the image.
    pub fn mean(&self) -> Vec3 {
        let s: glam::DVec3 = self.pixels.iter().map(|p| p.total().as_dvec3()).sum();
        (s / self.pixels.len().max(1) as f64).as_vec3()
    }

    /// The OpenEXR file: `R, G, B` (linear, 32-bit float) and the layers `L1.*, L2.*, L3.*,
    /// other.*` (16-bit half float: relative precision 2^-11, plenty for a breakdown), RLE in
    /// 64 x 64 tiles. Measured on a figure-5 image: 0.05 s and 19 MB, against 0.31-0.37 s and
    /// 18 MB for ZIP with every channel f32 (the encoder's default). Tiles are stored in
    /// increasing order: the encoder's fastest order (`Unspecified`) writes them as its
    /// threads finish, so the same image gave different bytes from run to run.
    pub fn encode_exr(&self) -> Result<Vec<u8>, String> {
        use exr::prelude::*;
        let full = |name: &str, ci: usize| {
            AnyChannel::new(
                name,
                FlatSamples::F32(self.pixels.iter().map(|p| p.total()[ci]).collect()),
            )
        };
        let half = |name: String, li: usize, ci: usize| {
            AnyChannel::new(
                name.as_str(),
                FlatSamples::F16(
                    self.pixels
                        .iter()
                        .map(|p| f16::from_f32([p.l1, p.l2, p.l3, p.other][li][ci]))
                        .collect(),
                ),
            )
        };
        let mut list: Vec<AnyChannel<FlatSamples>> = Vec::new();
        for (ci, c) in ["R", "G", "B"].into_iter().enumerate() {
            list.push(full(c, ci));
            for (li, name) in LAYER_NAMES.iter().enumerate() {
                list.push(half(format!("{name}.{c}"), li, ci));
            }
        }
        let layer = Layer::new(
            (self.width as usize, self.height as usize),
            LayerAttributes::named("clothrender"),
            Encoding {
                line_order: LineOrder::Increasing,
                ..Encoding::FAST_LOSSLESS
            },
            AnyChannels::sort(SmallVec::from_vec(list)),
        );
        let mut buf = std::io::Cursor::new(Vec::new());
        Image::from_layer(layer)
            .write()
            .to_buffered(&mut buf)
            .map_err(|e| e.to_string())?;
        Ok(buf.into_inner())
    }

    /// 8-bit sRGB PNG: radiance times `exposure`, tone-mapped by `1 - exp(-x)`.
    pub fn encode_png(&self, exposure: f32) -> Result<Vec<u8>, String> {
        use image::ImageEncoder;
        use rayon::prelude::*;
        // In parallel: an exp and a pow per channel are most of the encoding's time.
        let mut bytes = vec![0u8; 3 * self.pixels.len()];
        bytes
            .par_chunks_mut(3)
            .zip(self.pixels.par_iter())
            .for_each(|(out, p)| {
                let c = p.total() * exposure;
                for (o, x) in out.iter_mut().zip([c.x, c.y, c.z]) {
                    *o = (srgb(1.0 - (-x.max(0.0)).exp()) * 255.0 + 0.5) as u8;
                }
            });
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(
                &bytes,
                self.width,
                self.height,
                image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| e.to_string())?;
        Ok(out)
    }

    /// Encodes the PNG and EXR asked for into staged outputs ([`cloth_formats::Staged`]):
    /// nothing appears until they are committed, so that every image of a render can be
    /// published together ([`cloth_formats::commit_all`]).
    pub fn stage(
        &self,
        png: Option<&Path>,
        exr: Option<&Path>,
        exposure: f32,
    ) -> Result<Vec<Staged>, FilmError> {
        let enc = |path: &Path, r: Result<Vec<u8>, String>| {
            r.map_err(|message| FilmError::Encode {
                path: path.to_path_buf(),
                message,
            })
        };
        // The two encoders run side by side (the PNG's alone is serial).
        let (png_bytes, exr_bytes) = rayon::join(
            || png.map(|p| enc(p, self.encode_png(exposure))).transpose(),
            || exr.map(|p| enc(p, self.encode_exr())).transpose(),
        );
        let files = png.zip(png_bytes?).into_iter().chain(exr.zip(exr_bytes?));
        let mut staged = Vec::new();
        for (p, bytes) in files {
            let mut s = Staged::create(p, &[])?;
            s.write_all(&bytes)?;
            staged.push(s);
        }
        Ok(staged)
    }

    /// Writes the PNG and EXR asked for, both or neither.
    pub fn write(
        &self,
        png: Option<&Path>,
        exr: Option<&Path>,
        exposure: f32,
    ) -> Result<(), FilmError> {
        Ok(cloth_formats::commit_all(self.stage(png, exr, exposure)?)?)
    }
}

/// The sRGB transfer function of a linear value in `[0, 1]`.
fn srgb(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Writes `bytes` to `path` atomically ([`cloth_formats::write_file`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FilmError> {
    Ok(cloth_formats::write_file(path, bytes, &[])?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_is_continuous_and_maps_the_ends() {
        assert_eq!(srgb(0.0), 0.0);
        assert!((srgb(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb(0.003_130_8) - srgb(0.003_130_9)).abs() < 1e-4);
    }
}
