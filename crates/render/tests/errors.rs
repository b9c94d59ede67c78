use cloth_formats::{SceneError, SceneSpec};
use cloth_render::{RenderError, Scene};

use crate::support::{flat_scene, polar, scene_text};

fn load(dir: &std::path::Path, text: &str) -> Result<Scene, Box<dyn std::error::Error>> {
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let spec = SceneSpec::load(&path)?;
    Ok(Scene::load(spec, &cloth_precompute::Silent)?)
}

fn good() -> String {
    flat_scene(polar(20.0, 0.0), polar(40.0, 90.0), 8, 1, 1.0, 10.0)
}

#[test]
fn a_missing_mesh_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let text = good().replace("quad = [8, 8]", "obj = \"nowhere.obj\"");
    let Err(e) = load(dir.path(), &text) else {
        panic!("accepted")
    };
    let r = e.downcast_ref::<RenderError>().unwrap();
    assert!(matches!(r, RenderError::MeshIo { .. }), "{r}");
    assert!(r.to_string().contains("nowhere.obj"), "{r}");
}

#[test]
fn an_obj_without_texture_coordinates_under_cloth_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("tri.obj"),
        "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nseam 1 2\r\nf 1 2 3\r\n",
    )
    .unwrap();
    let text = good().replace("quad = [8, 8]", "obj = \"tri.obj\"");
    let Err(e) = load(dir.path(), &text) else {
        panic!("accepted")
    };
    let r = e.downcast_ref::<RenderError>().unwrap();
    assert!(matches!(r, RenderError::NoTexcoords { .. }), "{r}");
    assert!(
        r.to_string().contains("tri.obj") && r.to_string().contains("`cloth`"),
        "{r}"
    );
    // The same mesh under a diffuse material is fine.
    let diffuse = text.replace("material = \"cloth\"", "material = \"grey\"")
        + "\n[materials.grey]\ntype = \"diffuse\"\n";
    assert!(load(dir.path(), &diffuse).is_ok());
}

#[test]
fn nan_in_a_transform_is_refused_with_its_place() {
    let dir = tempfile::tempdir().unwrap();
    let text = good().replace(
        "material = \"cloth\"",
        "material = \"cloth\"\ntranslate = [0, nan, 0]",
    );
    let Err(e) = load(dir.path(), &text) else {
        panic!("accepted")
    };
    let s = e.downcast_ref::<SceneError>().unwrap();
    assert!(matches!(s, SceneError::OutOfRange { .. }), "{s}");
    assert!(
        s.to_string().contains("scene.toml:") && s.to_string().contains("translate must be finite"),
        "{s}"
    );
}

#[test]
fn an_unreadable_table_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("junk.ctab");
    std::fs::write(&bad, b"not a table at all, just text").unwrap();
    let text = scene_text("", 1.0);
    let text = text.replace(
        &format!("{:?}", crate::support::table().display().to_string()),
        &format!("{:?}", bad.display().to_string()),
    );
    let text = text
        + &good()
            .split_once("[camera]")
            .map(|(_, b)| format!("[camera]{b}"))
            .unwrap();
    let Err(e) = load(dir.path(), &text) else {
        panic!("accepted")
    };
    let r = e.downcast_ref::<RenderError>().unwrap();
    assert!(matches!(r, RenderError::Table { .. }), "{r}");
    assert!(r.to_string().contains("junk.ctab"), "{r}");
}

/// A malformed OBJ is refused with its file and line and what was wrong there.
#[test]
fn a_malformed_obj_is_refused_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let head = "# a comment\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n";
    let cases = [
        (
            "f 1/1 2/2 4/3\n",
            "line 8: corner `4/3` refers to vertex 4, but 3 are declared",
        ),
        (
            "f 1/1 2/2 -4/3\n",
            "line 8: corner `-4/3` refers to vertex -4",
        ),
        ("f 0/1 2/2 3/3\n", "line 8: corner `0/1` refers to vertex 0"),
        (
            "f 1/1 2/2 3/9\n",
            "line 8: corner `3/9` refers to texture coordinate 9, but 3",
        ),
        ("f 1/1 2/2\n", "line 8: a face needs 3 corners, got 2"),
        (
            "f 1/1 2/2 x/3\n",
            "line 8: corner `x/3`: `x` is not an index",
        ),
        (
            "v 1 2\nf 1 2 3\n",
            "line 8: `v` needs 3 numbers (x y z), got 2",
        ),
        ("v 1 2 zz\n", "line 8: `v`: `zz` is not a number"),
        ("vt 0.5\n", "line 8: `vt` needs 2 numbers (u v), got 1"),
    ];
    for (i, (tail, want)) in cases.iter().enumerate() {
        let name = format!("bad{i}.obj");
        std::fs::write(dir.path().join(&name), format!("{head}{tail}")).unwrap();
        let text = good().replace("quad = [8, 8]", &format!("obj = \"{name}\""));
        let Err(e) = load(dir.path(), &text) else {
            panic!("{name} accepted")
        };
        let r = e.downcast_ref::<RenderError>().unwrap();
        assert!(matches!(r, RenderError::BadMesh { .. }), "{name}: {r}");
        let msg = r.to_string();
        assert!(msg.contains(&name) && msg.contains(want), "{name}: {msg}");
    }
    // The same head with a good face, relative indices included, loads.
    std::fs::write(
        dir.path().join("good.obj"),
        format!("{head}f 1/1 -2/-2 3/3\n"),
    )
    .unwrap();
    let text = good().replace("quad = [8, 8]", "obj = \"good.obj\"");
    assert!(load(dir.path(), &text).is_ok());
}
