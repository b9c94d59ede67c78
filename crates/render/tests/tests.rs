//! Integration tests of this crate.

/// The per-pixel comparison of `examples/pixels.rs`.
#[allow(dead_code)]
#[path = "../examples/support/pixels.rs"]
mod pixels;
mod support;

/// The cell-averaged reflectance against the table's BRDF section.
mod average;
/// The cloth as a host renderer's BSDF (the Mitsuba plugin's shading) against clothbake brdf.
mod bsdf;
/// Yarn colours as rendered, and CIEDE2000.
mod colour;
/// Bad scenes: the right error, naming the file.
mod errors;
/// Layers in the EXR, the close-up's yarn structure, thread-count independence.
mod film;
/// A flat cloth under the sun: the image mean against direct averages and the baked BRDF.
mod flat;
/// Footprint blending into the cell average: far views keep the mean and lose the moire.
mod footprint;
/// Mesh files as artists hand them over: glTF, OBJ normals and materials, the up axis.
mod inputs;
/// Table lookups: against brute force, their variants, finite on damaged tables.
mod lookup;
/// The real meshes of testdata/meshes.
mod meshes;
/// The baked model measured against the brute-force reference (cloth-reference).
mod reference;
/// The path-traced image of a flat cloth against the reference's reflectance, and the baked
/// close-up against it crossing by crossing.
mod reference_render;
/// Shadows of cloth on what lies below: the sun through its gaps.
mod shadow;
/// The ground below the horizon and environment maps.
mod sky;
