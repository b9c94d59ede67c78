//! OBJ export: parses back to the tubes' vertices, coordinates, normals and faces.

use crate::support::preset_cells;

#[test]
fn obj_round_trips_the_tiling() {
    let (_, _, cell) = &preset_cells()[1];
    for tiles in [1u32, 2] {
        let text = cell.to_obj(tiles);
        let (mut v, mut vt, mut vn, mut faces, mut objects) =
            (vec![], vec![], vec![], vec![], vec![]);
        for line in text.lines() {
            let mut words = line.split_whitespace();
            let tag = words.next().unwrap_or("");
            let rest: Vec<&str> = words.collect();
            let nums = || {
                rest.iter()
                    .map(|w| w.parse::<f32>().unwrap())
                    .collect::<Vec<_>>()
            };
            match tag {
                "v" => v.push(nums()),
                "vt" => vt.push(nums()),
                "vn" => vn.push(nums()),
                "o" => objects.push(rest[0].to_string()),
                "f" => faces.push(
                    rest.iter()
                        .map(|w| {
                            let idx: Vec<usize> =
                                w.split('/').map(|i| i.parse().unwrap()).collect();
                            assert!(idx[0] == idx[1] && idx[1] == idx[2]);
                            idx[0]
                        })
                        .collect::<Vec<_>>(),
                ),
                _ => assert!(tag.is_empty() || tag.starts_with('#'), "{line}"),
            }
        }
        let copies = (tiles * tiles) as usize;
        let vertices: usize = cell.yarns.iter().map(|y| y.tube.vertex_count()).sum();
        assert_eq!(v.len(), vertices * copies);
        assert_eq!(vt.len(), v.len());
        assert_eq!(vn.len(), v.len());
        assert_eq!(faces.len(), cell.triangle_count() * copies);
        assert_eq!(objects.len(), cell.yarns.len() * copies);
        assert!(faces.iter().flatten().all(|&i| i >= 1 && i <= v.len()));
        if tiles == 1 {
            assert_eq!(objects[0], "yarn_warp_0");
            assert_eq!(objects[cell.yarns.len() - 1], "yarn_weft_2");
        } else {
            assert_eq!(objects.last().unwrap(), "yarn_weft_2_1_1");
        }
        // The first yarn of the last tile, shifted back, is the first yarn.
        let tube = &cell.yarns[0].tube;
        let base = vertices * (copies - 1);
        let shift = glam::Vec3::new(
            (tiles - 1) as f32 * cell.period.x,
            (tiles - 1) as f32 * cell.period.y,
            0.0,
        );
        for (i, p) in tube.positions.iter().enumerate() {
            let q = glam::Vec3::from_slice(&v[base + i]) - shift;
            assert!((q - *p).length() < 1e-5);
            let uv = tube.vertex_uv(i);
            assert_eq!((vt[base + i][0], vt[base + i][1]), (uv.x, uv.y));
            assert_eq!(glam::Vec3::from_slice(&vn[base + i]), tube.normals[i]);
        }
        let t0: Vec<usize> = tube
            .triangle_vertices(0)
            .iter()
            .map(|i| i + 1 + base)
            .collect();
        let tile_start = cell.triangle_count() * (copies - 1);
        assert_eq!(faces[tile_start], t0);
    }
    assert!(!cell.to_obj(0).contains("\nv "));
}
