//! The film: per-pixel layers and compositing passes, and their files: a multilayer EXR
//! (linear, every layer and pass) and a PNG (sRGB through a view transform), both encoded in
//! memory and written atomically.

use std::path::Path;

use cloth_formats::{
    output::Staged,
    scene::{OutputSpec, ViewTransform},
};
use glam::Vec3;

use crate::FilmError;
use crate::integrator::RadianceSplit as Px;

/// A rendered image: the mean radiance of every pixel, by layer, and its compositing passes,
/// rows from the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Px>,
    /// One per pixel (as `pixels`).
    pub passes: Vec<Passes>,
}

/// A pixel's compositing passes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Passes {
    /// Coverage: the share of the pixel's samples that end on a surface rather than in the
    /// background (through the cloth's gaps, too).
    pub alpha: f32,
    /// Mean depth (distance along the camera's view axis) of the first surface the samples
    /// meet; [`BACKGROUND_DEPTH`] where none meets one.
    pub depth: f32,
    /// Mean world-space shading normal of those surfaces, turned towards the viewer and
    /// renormalised (zero where none).
    pub normal: Vec3,
    /// Mean albedo of those surfaces (zero where none).
    pub albedo: Vec3,
}

/// The depth pass of a pixel that sees no surface: Blender's value for the background.
pub const BACKGROUND_DEPTH: f32 = 1e10;

impl Default for Passes {
    fn default() -> Self {
        Passes {
            alpha: 0.0,
            depth: BACKGROUND_DEPTH,
            normal: Vec3::ZERO,
            albedo: Vec3::ZERO,
        }
    }
}

/// EXR layer names of [`Px`](crate::RadianceSplit), in order l1, l2, l3, other.
pub const LAYER_NAMES: [&str; 4] = ["L1", "L2", "L3", "other"];

/// How the film's files are encoded: the PNG's exposure, view transform and depth, and what
/// the EXR records of where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct FilmEncoding {
    /// Linear radiance is multiplied by this before the PNG's view transform.
    pub exposure: f32,
    /// The PNG's view transform.
    pub view: ViewTransform,
    /// Bits per PNG channel, 8 or 16.
    pub png_bits: u8,
    /// The scene file's hash, recorded in the EXR (`clothrender:sceneHash`).
    pub scene_hash: u64,
}

impl From<&OutputSpec> for FilmEncoding {
    fn from(o: &OutputSpec) -> Self {
        FilmEncoding {
            exposure: o.exposure,
            view: o.view,
            png_bits: o.png_bits,
            scene_hash: o.scene_hash,
        }
    }
}

impl Default for FilmEncoding {
    /// Exposure 1, the exponential view, 8 bits, scene hash 0.
    fn default() -> Self {
        FilmEncoding {
            exposure: 1.0,
            view: ViewTransform::Exponential,
            png_bits: 8,
            scene_hash: 0,
        }
    }
}

/// What the EXR names as the software that wrote it.
pub const SOFTWARE: &str = concat!("clothrender ", env!("CARGO_PKG_VERSION"));

/// The primaries and white point of linear Rec.709 / sRGB (D65), for the EXR's
/// `chromaticities` attribute.
const REC709: [[f32; 2]; 4] = [[0.64, 0.33], [0.30, 0.60], [0.15, 0.06], [0.3127, 0.3290]];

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

    /// The OpenEXR file, one part whose channels are named `layer.channel` as Blender and
    /// Nuke read layers: `R, G, B, A` (beauty and coverage, 32-bit float), the light paths
    /// `L1.*, L2.*, L3.*, other.*` (R, G, B; 16-bit half float: relative precision 2^-11,
    /// plenty for a breakdown), `depth.Z` (f32), `normal.X, .Y, .Z` and `albedo.R, .G, .B`
    /// (f16). Attributes: the Rec.709 `chromaticities` (the values are linear sRGB),
    /// `software` (tool and version) and `clothrender:sceneHash` (hex). RLE in 64 x 64 tiles:
    /// on a figure-5 image much faster than ZIP for a similar size. Tiles are stored in
    /// increasing order: the encoder's fastest order (`Unspecified`) writes them as its
    /// threads finish, so the same image gave different bytes from run to run.
    pub fn encode_exr(&self, enc: &FilmEncoding) -> Result<Vec<u8>, String> {
        use exr::prelude::*;
        let f32s = |name: &str, v: Vec<f32>| AnyChannel::new(name, FlatSamples::F32(v));
        let f16s = |name: &str, v: Vec<f32>| {
            AnyChannel::new(
                name,
                FlatSamples::F16(v.into_iter().map(f16::from_f32).collect()),
            )
        };
        let mut list: Vec<AnyChannel<FlatSamples>> = Vec::new();
        for (ci, c) in ["R", "G", "B"].into_iter().enumerate() {
            list.push(f32s(c, self.pixels.iter().map(|p| p.total()[ci]).collect()));
            for (li, name) in LAYER_NAMES.iter().enumerate() {
                let values = self
                    .pixels
                    .iter()
                    .map(|p| [p.l1, p.l2, p.l3, p.other][li][ci]);
                list.push(f16s(&format!("{name}.{c}"), values.collect()));
            }
            let albedo = self.passes.iter().map(|p| p.albedo[ci]).collect();
            list.push(f16s(&format!("albedo.{c}"), albedo));
        }
        for (ci, c) in ["X", "Y", "Z"].into_iter().enumerate() {
            let normal = self.passes.iter().map(|p| p.normal[ci]).collect();
            list.push(f16s(&format!("normal.{c}"), normal));
        }
        list.push(f32s("A", self.passes.iter().map(|p| p.alpha).collect()));
        list.push(f32s(
            "depth.Z",
            self.passes.iter().map(|p| p.depth).collect(),
        ));
        let xy = |[x, y]: [f32; 2]| Vec2(x, y);
        let mut other = std::collections::HashMap::new();
        other.insert(
            Text::from("clothrender:sceneHash"),
            AttributeValue::Text(Text::from(format!("{:016x}", enc.scene_hash).as_str())),
        );
        let attributes = ImageAttributes {
            chromaticities: Some(exr::meta::attribute::Chromaticities {
                red: xy(REC709[0]),
                green: xy(REC709[1]),
                blue: xy(REC709[2]),
                white: xy(REC709[3]),
            }),
            ..ImageAttributes::new(IntegerBounds::from_dimensions((
                self.width as usize,
                self.height as usize,
            )))
        };
        let layer = Layer::new(
            (self.width as usize, self.height as usize),
            LayerAttributes {
                software_name: Some(Text::from(SOFTWARE)),
                // A single-part file has one header: readers see these beside the image's.
                other,
                ..LayerAttributes::default()
            },
            Encoding {
                line_order: LineOrder::Increasing,
                ..Encoding::FAST_LOSSLESS
            },
            AnyChannels::sort(SmallVec::from_vec(list)),
        );
        let mut buf = std::io::Cursor::new(Vec::new());
        Image::new(attributes, layer)
            .write()
            .to_buffered(&mut buf)
            .map_err(|e| e.to_string())?;
        Ok(buf.into_inner())
    }

    /// The PNG: radiance times the exposure through the view transform, sRGB-encoded in 8 or
    /// 16 bits per channel, tagged with an `sRGB` chunk (and the `gAMA` and `cHRM` that the
    /// PNG specification asks to go with it, for readers that know only those).
    pub fn encode_png(&self, enc: &FilmEncoding) -> Result<Vec<u8>, String> {
        use image::ImageEncoder;
        use rayon::prelude::*;
        let (exposure, view) = (enc.exposure, enc.view);
        let display = move |x: f32| {
            srgb(match view {
                ViewTransform::Exponential => 1.0 - (-x.max(0.0)).exp(),
                ViewTransform::Clip => x,
            })
        };
        let (bytes, colour) = if enc.png_bits == 16 {
            // Native-endian u16s: the encoder turns them big-endian.
            let mut v = vec![0u16; 3 * self.pixels.len()];
            v.par_chunks_mut(3)
                .zip(self.pixels.par_iter())
                .for_each(|(out, p)| {
                    let c = p.total() * exposure;
                    for (o, x) in out.iter_mut().zip([c.x, c.y, c.z]) {
                        *o = (display(x) * 65535.0 + 0.5) as u16;
                    }
                });
            let bytes = v.iter().flat_map(|x| x.to_ne_bytes()).collect();
            (bytes, image::ExtendedColorType::Rgb16)
        } else {
            // In parallel: an exp and a pow per channel are most of the encoding's time.
            let mut v = vec![0u8; 3 * self.pixels.len()];
            v.par_chunks_mut(3)
                .zip(self.pixels.par_iter())
                .for_each(|(out, p)| {
                    let c = p.total() * exposure;
                    for (o, x) in out.iter_mut().zip([c.x, c.y, c.z]) {
                        *o = (display(x) * 255.0 + 0.5) as u8;
                    }
                });
            (v, image::ExtendedColorType::Rgb8)
        };
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(&bytes, self.width, self.height, colour)
            .map_err(|e| e.to_string())?;
        tag_srgb(&mut out)?;
        Ok(out)
    }

    /// Encodes the PNG and EXR asked for into staged outputs ([`cloth_formats::output::Staged`]):
    /// nothing appears until they are committed, so that every image of a render can be
    /// published together ([`cloth_formats::output::commit_all`]).
    pub fn stage(
        &self,
        png: Option<&Path>,
        exr: Option<&Path>,
        enc: &FilmEncoding,
    ) -> Result<Vec<Staged>, FilmError> {
        let encode = |path: &Path, r: Result<Vec<u8>, String>| {
            r.map_err(|message| FilmError::Encode {
                path: path.to_path_buf(),
                message,
            })
        };
        // The two encoders run side by side (the PNG's alone is serial).
        let (png_bytes, exr_bytes) = rayon::join(
            || png.map(|p| encode(p, self.encode_png(enc))).transpose(),
            || exr.map(|p| encode(p, self.encode_exr(enc))).transpose(),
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
        enc: &FilmEncoding,
    ) -> Result<(), FilmError> {
        Ok(cloth_formats::output::commit_all(
            self.stage(png, exr, enc)?,
        )?)
    }
}

/// Inserts the `sRGB` (perceptual intent), `gAMA` (1/2.2) and `cHRM` (Rec.709, D65) chunks
/// right after the `IHDR` of an encoded PNG: they must come before the image data.
fn tag_srgb(png: &mut Vec<u8>) -> Result<(), String> {
    // The 8-byte signature, then IHDR: length 13, type, data, CRC.
    const AFTER_IHDR: usize = 8 + 4 + 4 + 13 + 4;
    if png.get(12..16) != Some(b"IHDR".as_slice()) || png.len() < AFTER_IHDR {
        return Err("the PNG encoder's output does not start with IHDR".into());
    }
    let chunk = |kind: &[u8; 4], data: &[u8]| {
        let mut c = Vec::with_capacity(12 + data.len());
        c.extend_from_slice(&(data.len() as u32).to_be_bytes());
        c.extend_from_slice(kind);
        c.extend_from_slice(data);
        let mut h = crc32fast::Hasher::new();
        h.update(kind);
        h.update(data);
        c.extend_from_slice(&h.finalize().to_be_bytes());
        c
    };
    // cHRM holds white, red, green, blue, each x then y, times 100 000.
    let chrm: Vec<u8> = [REC709[3], REC709[0], REC709[1], REC709[2]]
        .iter()
        .flat_map(|xy| xy.iter().map(|&v| (v * 100_000.0).round() as u32))
        .flat_map(u32::to_be_bytes)
        .collect();
    let mut tags = chunk(b"sRGB", &[0]);
    tags.extend(chunk(b"gAMA", &45_455u32.to_be_bytes()));
    tags.extend(chunk(b"cHRM", &chrm));
    png.splice(AFTER_IHDR..AFTER_IHDR, tags);
    Ok(())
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
