//! `scene.toml`'s mesh files, up axis, ground and environment map: defaults and the exact
//! messages of bad values.

use std::path::Path;

use cloth_formats::{
    SceneSpec,
    scene::{MaterialSpec, ShapeSpec, SkySpec, Tiling, UpAxis},
};

const BASE: &str = r#"[camera]
position = [0, -3, 2]
look_at = [0, 0, 0]
fov_y = 40
width = 64
height = 32

[output]
png = "out.png"

[materials.cloth]
type = "cloth"
table = "plain.ctab"

[materials.rod]
type = "diffuse"
"#;

fn parse(extra: &str) -> Result<SceneSpec, String> {
    SceneSpec::from_toml_str(&format!("{BASE}{extra}"), Path::new("dir/scene.toml"))
        .map_err(|e| e.to_string())
}

#[test]
fn gltf_meshes_are_y_up_and_obj_z_up_unless_told() {
    let s = parse(
        "[[mesh]]\ngltf = \"chair.glb\"\nmaterial = \"cloth\"\n\
         [[mesh]]\nobj = \"curtain.obj\"\nmaterial = \"rod\"\n\
         [[mesh]]\nobj = \"blender.obj\"\nmaterial = \"cloth\"\nup = \"y\"\n\
         [[mesh]]\ngltf = \"z.gltf\"\nmaterial = \"cloth\"\nup = \"z\"\n",
    )
    .unwrap();
    let got: Vec<_> = s.meshes.iter().map(|m| (m.shape.clone(), m.up)).collect();
    assert_eq!(
        got,
        [
            (ShapeSpec::Gltf("dir/chair.glb".into()), UpAxis::Y),
            (ShapeSpec::Obj("dir/curtain.obj".into()), UpAxis::Z),
            (ShapeSpec::Obj("dir/blender.obj".into()), UpAxis::Y),
            (ShapeSpec::Gltf("dir/z.gltf".into()), UpAxis::Z),
        ]
    );
    // Materials are in name order: cloth 0, rod 1.
    assert_eq!(s.meshes[1].material, 1);
}

#[test]
fn bad_mesh_keys_say_where_and_what() {
    let e =
        parse("[[mesh]]\nobj = \"a.obj\"\ngltf = \"a.glb\"\nmaterial = \"cloth\"\n").unwrap_err();
    assert_eq!(
        e,
        "dir/scene.toml:19:8: a mesh is one of `obj`, `gltf` or `quad`: `obj` and `gltf` exclude each other"
    );
    let e = parse("[[mesh]]\nobj = \"a.obj\"\nmaterial = \"cloth\"\nup = \"x\"\n").unwrap_err();
    assert_eq!(
        e,
        "dir/scene.toml:20:6: unknown mesh up axis `x`, expected \"z\" or \"y\""
    );
    let e = parse("[[mesh]]\nmaterial = \"cloth\"\n").unwrap_err();
    assert!(
        e.contains("a mesh needs `obj` or `gltf` (a file) or `quad"),
        "{e}"
    );
}

#[test]
fn the_ground_and_the_envmap_have_their_defaults() {
    let s = parse("[sky]\nmodel = \"uniform\"\nground = [0.2, 0.3, 0.1]\n").unwrap();
    assert_eq!(s.ground, Some([0.2, 0.3, 0.1]));
    assert_eq!(
        parse("[sky]\nmodel = \"none\"\nground = 0.25\n")
            .unwrap()
            .ground,
        Some([0.25; 3])
    );
    assert_eq!(parse("[sky]\nmodel = \"uniform\"\n").unwrap().ground, None);
    assert_eq!(parse("").unwrap().ground, None);
    let s = parse("[sky]\nmodel = \"envmap\"\nmap = \"studio.exr\"\n").unwrap();
    assert_eq!(
        s.sky,
        SkySpec::Envmap {
            path: "dir/studio.exr".into(),
            rotation_deg: 0.0,
            intensity: 1.0
        }
    );
    let s = parse("[sky]\nmodel = \"envmap\"\nmap = \"a.exr\"\nrotation = 90\nintensity = 0.5\n")
        .unwrap();
    assert!(matches!(
        s.sky,
        SkySpec::Envmap {
            rotation_deg: 90.0,
            intensity: 0.5,
            ..
        }
    ));
}

#[test]
fn bad_sky_keys_say_where_and_what() {
    let cases = [
        (
            "[sky]\nmodel = \"envmap\"\nmap = \"a.exr\"\nground = 0.2\n",
            "dir/scene.toml:20:10: sky: `ground` does not apply to an envmap, whose lower half is its own ground",
        ),
        (
            "[sky]\nmodel = \"envmap\"\n",
            "dir/scene.toml:18:9: sky: model \"envmap\" needs `map` (an equirectangular .exr)",
        ),
        (
            "[sky]\nmodel = \"uniform\"\nrotation = 10\n",
            "dir/scene.toml:19:12: sky: `rotation` belongs to model \"envmap\", not \"uniform\"",
        ),
        (
            "[sky]\nmodel = \"uniform\"\nground = 1.5\n",
            "dir/scene.toml:19:10: ground albedo must be a number or [r, g, b], each in 0..=1, got 1.5",
        ),
        (
            "[sky]\nmodel = \"uniform\"\nground = [0.1, -1, 0]\n",
            "dir/scene.toml:19:10: ground albedo must be a number or [r, g, b], each >= 0 and finite, got [0.1, -1, 0]",
        ),
        (
            "[sky]\nmodel = \"envmap\"\nmap = \"a.exr\"\nintensity = -1\n",
            "dir/scene.toml:20:13: sky intensity must be >= 0 and finite, got -1.0",
        ),
        (
            "[sky]\nmodel = \"hdri\"\n",
            "dir/scene.toml:18:9: unknown sky model `hdri`, expected none, uniform, preetham or envmap",
        ),
    ];
    for (extra, want) in cases {
        assert_eq!(parse(extra).unwrap_err(), want, "{extra}");
    }
}

/// `uv_metres` lays the cells at the table's real size, `tiles` by count; the two exclude
/// each other and a length must be positive.
#[test]
fn a_cloth_is_tiled_by_count_or_at_real_size() {
    let cloth = |keys: &str| {
        let text = BASE.replace(
            "table = \"plain.ctab\"\n",
            &format!("table = \"plain.ctab\"\n{keys}"),
        );
        SceneSpec::from_toml_str(&text, Path::new("dir/scene.toml")).map_err(|e| e.to_string())
    };
    let tiling = |keys: &str| match &cloth(keys).unwrap().materials[0].1 {
        MaterialSpec::Cloth { tiling, .. } => *tiling,
        other => panic!("{other:?}"),
    };
    assert_eq!(tiling(""), Tiling::Tiles([1.0, 1.0]));
    assert_eq!(tiling("tiles = [40, 20]\n"), Tiling::Tiles([40.0, 20.0]));
    assert_eq!(tiling("uv_metres = 0.5\n"), Tiling::Metres(0.5));
    // A 2 x 4 mm cell on UVs of half a metre: 250 cells across u, 125 along v.
    assert_eq!(Tiling::Metres(0.5).tiles([2.0, 4.0]), [250.0, 125.0]);
    assert_eq!(Tiling::Tiles([3.0, 5.0]).tiles([2.0, 4.0]), [3.0, 5.0]);
    assert_eq!(
        cloth("tiles = [4, 4]\nuv_metres = 1\n").unwrap_err(),
        "dir/scene.toml:15:13: material `cloth`: `tiles` and `uv_metres` exclude each other: give one"
    );
    let e = cloth("uv_metres = 0\n").unwrap_err();
    assert!(
        e.starts_with("dir/scene.toml:14:13:") && e.contains("uv_metres") && e.contains("> 0"),
        "{e}"
    );
    let e = SceneSpec::from_toml_str(
        &BASE.replace(
            "[materials.rod]\ntype = \"diffuse\"\n",
            "[materials.rod]\ntype = \"diffuse\"\nuv_metres = 1\n",
        ),
        Path::new("dir/scene.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("uv_metres"), "{e}");
}
