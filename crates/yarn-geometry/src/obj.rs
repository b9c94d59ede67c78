//! Wavefront OBJ export of a cell or a tiling of it, for looking at the geometry.

use std::io::{self, Write};

use glam::Vec3;

use crate::{Cell, YarnDir};

impl Cell {
    /// Writes the `tiles x tiles` tiling of the cell as OBJ: one object per yarn and tile
    /// (`o yarn_warp_<i>`, `o yarn_weft_<j>`, with `_<tx>_<ty>` appended when `tiles > 1`),
    /// `v` positions, `vt` the surface coordinates `(u, v)`, `vn` the vertex normals and
    /// counter-clockwise faces `f a/a/a b/b/b c/c/c`. `tiles = 0` writes no yarns.
    pub fn write_obj(&self, out: &mut impl Write, tiles: u32) -> io::Result<()> {
        writeln!(
            out,
            "# clothbake weave cell {} x {} mm, {} yarns, {} x {} tiles",
            self.period.x,
            self.period.y,
            self.yarns.len(),
            tiles,
            tiles
        )?;
        let mut base = 1usize;
        for ty in 0..tiles {
            for tx in 0..tiles {
                let shift = Vec3::new(tx as f32 * self.period.x, ty as f32 * self.period.y, 0.0);
                for yarn in &self.yarns {
                    let dir = match yarn.dir {
                        YarnDir::Warp => "warp",
                        YarnDir::Weft => "weft",
                    };
                    if tiles > 1 {
                        writeln!(out, "o yarn_{dir}_{}_{tx}_{ty}", yarn.index)?;
                    } else {
                        writeln!(out, "o yarn_{dir}_{}", yarn.index)?;
                    }
                    let tube = &yarn.tube;
                    for p in &tube.positions {
                        let p = *p + shift;
                        writeln!(out, "v {} {} {}", p.x, p.y, p.z)?;
                    }
                    for i in 0..tube.vertex_count() {
                        let uv = tube.vertex_uv(i);
                        writeln!(out, "vt {} {}", uv.x, uv.y)?;
                    }
                    for n in &tube.normals {
                        writeln!(out, "vn {} {} {}", n.x, n.y, n.z)?;
                    }
                    for t in 0..tube.triangle_count() {
                        let [a, b, c] = tube.triangle_vertices(t).map(|i| i + base);
                        writeln!(out, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")?;
                    }
                    base += tube.vertex_count();
                }
            }
        }
        Ok(())
    }

    /// The OBJ text of [`write_obj`](Cell::write_obj).
    pub fn to_obj(&self, tiles: u32) -> String {
        let mut out = Vec::new();
        self.write_obj(&mut out, tiles)
            .expect("writing to a Vec cannot fail");
        String::from_utf8(out).expect("OBJ text is ASCII")
    }
}
