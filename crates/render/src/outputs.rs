//! A render's files known before it starts: what it reads (which it must not write over)
//! and what it writes (checked, then published together).

use std::path::{Path, PathBuf};

use cloth_formats::{
    SceneSpec,
    output::OutputError,
    scene::{MaterialSpec, ShapeSpec, SkySpec, SunPosition, TableSource},
};

/// Bytes a render holds per pixel: the film's four RGB layers in f32 (48), the PNG's bytes
/// and the EXR's channels while encoded (3 + 36), with room for the encoders' copies.
pub const BYTES_PER_PIXEL: u64 = 160;

/// Every file the scene reads: the scene itself, its OBJ and glTF meshes, its environment
/// map, its tables and its weaves.
pub fn input_paths(spec: &SceneSpec) -> Vec<PathBuf> {
    let mut inputs = vec![spec.path.clone()];
    for m in &spec.meshes {
        if let ShapeSpec::Obj(p) | ShapeSpec::Gltf(p) = &m.shape {
            inputs.push(p.clone());
        }
    }
    if let SkySpec::Envmap { path, .. } = &spec.sky {
        inputs.push(path.clone());
    }
    for (_, m) in &spec.materials {
        if let MaterialSpec::Cloth { source, .. } = m {
            match source {
                TableSource::Table(p) => inputs.push(p.clone()),
                TableSource::Weave(w) => inputs.push(w.clone()),
            }
        }
    }
    inputs
}

/// `path` with `{time}` replaced by the image's `HHMM` tag, if it has one.
pub fn output_path(path: &Path, tag: Option<&str>) -> PathBuf {
    match tag {
        Some(tag) => PathBuf::from(path.to_string_lossy().replace("{time}", tag)),
        None => path.to_path_buf(),
    }
}

/// Every PNG and EXR the scene writes, one pair per sun time.
pub fn output_paths(spec: &SceneSpec) -> Vec<PathBuf> {
    let tags: Vec<Option<String>> = match spec.sun.as_ref().map(|s| &s.position) {
        Some(SunPosition::Solar { times, .. }) => times.iter().map(|t| Some(t.tag())).collect(),
        _ => vec![None],
    };
    let mut outs = Vec::new();
    for tag in &tags {
        for p in [&spec.output.png, &spec.output.exr].into_iter().flatten() {
            outs.push(output_path(p, tag.as_deref()));
        }
    }
    outs
}

/// Refuses, before any work, an output that is an input, another output, a symlink or an
/// existing non-regular file, or whose directory cannot take a file.
pub fn check_outputs(spec: &SceneSpec) -> Result<(), OutputError> {
    let (inputs, outputs) = (input_paths(spec), output_paths(spec));
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    let outputs: Vec<&Path> = outputs.iter().map(PathBuf::as_path).collect();
    cloth_formats::output::check_outputs(&outputs, &inputs)
}

/// Bytes of memory the scene's images take while rendered and encoded.
pub fn image_bytes(spec: &SceneSpec) -> u64 {
    u64::from(spec.camera.width) * u64::from(spec.camera.height) * BYTES_PER_PIXEL
}
