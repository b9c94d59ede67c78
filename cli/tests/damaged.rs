//! Damaged input never panics: the real WIF drafts, a small mesh, the example weaves and
//! scenes, cut
//! short, with lines dropped, repeated or swapped, bytes changed or numbers set to extremes,
//! are read (and what is read is consistent) or refused with an error naming the file.

use std::path::{Path, PathBuf};

use cloth_formats::{
    Draft, SceneSpec, WeaveSpec,
    scene::{ShapeSpec, TransformSpec},
};
use cloth_render::Mesh;

fn testdata(dir: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../testdata")
        .join(dir)
}

/// Files of `dir` with extension `ext`, with their names (what an error must quote).
fn files(dir: &str, ext: &str) -> Vec<(PathBuf, String)> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(testdata(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    out.sort();
    out.into_iter()
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (p, name)
        })
        .collect()
}

/// What the damaged inputs came to: read (and checked) or refused.
#[derive(Default)]
struct Tally {
    read: usize,
    refused: usize,
}

impl Tally {
    /// The value read, or `None` after counting a refusal, whose message must name `file`.
    fn read<T, E: std::fmt::Display>(&mut self, r: Result<T, E>, file: &str) -> Option<T> {
        match r {
            Ok(v) => Some(v),
            Err(e) => {
                assert!(e.to_string().contains(file), "{e}");
                self.refused += 1;
                None
            }
        }
    }

    /// Both ways came up more than `n` times: the damage reached the checks and the errors.
    fn both_over(&self, n: usize) {
        assert!(
            self.read > n && self.refused > n,
            "read {}, refused {}",
            self.read,
            self.refused
        );
    }
}

/// Seeded damage: a xorshift generator and the ways a file gets broken.
struct Damage(u64);

impl Damage {
    /// Uniform in `0..n` (0 when `n` is 0).
    fn below(&mut self, n: usize) -> usize {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 % n.max(1) as u64) as usize
    }

    /// `bytes` cut short (`round % 4 == 0`), with one to three lines dropped, repeated or
    /// swapped (`1`), or with one to eight bytes replaced by bytes of `subst` (`2`, `3`).
    fn bytes(&mut self, round: usize, bytes: &[u8], subst: &[u8]) -> Vec<u8> {
        let mut b = bytes.to_vec();
        match round % 4 {
            0 => b.truncate(self.below(b.len())),
            1 => {
                let mut lines: Vec<Vec<u8>> =
                    b.split(|&c| c == b'\n').map(<[u8]>::to_vec).collect();
                for _ in 0..1 + self.below(3) {
                    if lines.is_empty() {
                        break;
                    }
                    let (i, j) = (self.below(lines.len()), self.below(lines.len()));
                    match self.below(3) {
                        0 => {
                            lines.remove(i);
                        }
                        1 => {
                            let l = lines[i].clone();
                            lines.insert(j, l);
                        }
                        _ => lines.swap(i, j),
                    }
                }
                b = lines.join(&b'\n');
            }
            _ => {
                for _ in 0..1 + self.below(8) {
                    if !b.is_empty() {
                        let i = self.below(b.len());
                        b[i] = subst[self.below(subst.len())];
                    }
                }
            }
        }
        b
    }

    /// `text` with one of its numbers (after `=`, `[` or `,`, outside comments) replaced by
    /// an extreme: zero, negative, tiny, huge, not finite.
    fn number(&mut self, text: &str) -> String {
        const VALUES: [&str; 11] = [
            "0", "-1", "1e-30", "1e30", "nan", "inf", "-0.5", "0.5", "3", "1000", "65537",
        ];
        let mut spans = Vec::new();
        let mut start = 0;
        for line in text.split_inclusive('\n') {
            let code = line.split('#').next().unwrap().as_bytes();
            let mut i = 0;
            while i < code.len() {
                if code[i].is_ascii_digit() && (i == 0 || b" =[,".contains(&code[i - 1])) {
                    let j = (i..code.len())
                        .find(|&j| !(code[j].is_ascii_digit() || code[j] == b'.'))
                        .unwrap_or(code.len());
                    spans.push((start + i, start + j));
                    i = j;
                } else {
                    i += 1;
                }
            }
            start += line.len();
        }
        let (a, b) = spans[self.below(spans.len())];
        let v = VALUES[self.below(VALUES.len())];
        format!("{}{v}{}", &text[..a], &text[b..])
    }
}

/// Every real draft, damaged 150 ways: read with a drawdown of its declared size, or refused.
#[test]
fn damaged_drafts_are_read_or_refused() {
    let mut damage = Damage(0x2545_f491_4f6c_dd1d);
    let mut tally = Tally::default();
    for (path, name) in files("wif", "wif") {
        let bytes = std::fs::read(&path).unwrap();
        for round in 0..150 {
            let b = damage.bytes(round, &bytes, b"0123456789-=,;[] \r\n\xff\xc3Aa");
            if let Some(d) = tally.read(Draft::parse_bytes(&b, &path), &name) {
                assert_eq!(d.matrix.len(), d.picks, "{name}");
                assert!(d.matrix.iter().all(|r| r.len() == d.ends));
                tally.read += 1;
            }
        }
    }
    tally.both_over(100);
}

/// A small mesh of every statement the loader reads (and some it drops), damaged 600 ways:
/// loaded with every index inside its vertices, or refused. The mesh itself, with a `w` on
/// one vertex and a colour on another, loads (tobj alone refuses it).
#[test]
fn damaged_objs_load_or_are_refused() {
    let text = "# a cube's three faces\r\nmtllib x.mtl\r\no cube\r\nv 0 0 0\r\nv 1 0 0\r\n\
                v 1 1 0\r\nv 0 1 0\r\nv 0 0 1 1.0\r\nv 1 0 1 0.5 0.5 0.5\r\nvt 0 0\r\nvt 1 0\r\n\
                vt 1 1\r\nvt 0 1 0\r\nvn 0 0 1\r\ng bottom\r\ns 1\r\nf 1/1/1 2/2/1 3/3/1 4/4/1\r\n\
                g side\r\nf -6/1 -5/2 6/3 5/4\r\nseam 1 2\r\nf 1//1 4//1 5//1\r\n";
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cube.obj");
    let identity = TransformSpec {
        scale: [1.0; 3],
        rotate_deg: [0.0; 3],
        translate: [0.0; 3],
    };
    let load = |bytes: &[u8]| {
        std::fs::write(&path, bytes).unwrap();
        Mesh::load(&ShapeSpec::Obj(path.clone()), &identity)
    };
    if let Err(e) = load(text.as_bytes()) {
        panic!("the undamaged mesh: {e}");
    }
    let mut damage = Damage(0x9e37_79b9_7f4a_7c15);
    let mut tally = Tally::default();
    for round in 0..600 {
        let damaged = damage.bytes(round, text.as_bytes(), b"0123456789-/. \r\nvtf#\xff");
        if let Some(m) = tally.read(load(&damaged), "cube.obj") {
            let n = m.positions.len() as u32;
            assert!(m.triangles.iter().flatten().all(|&k| k < n));
            tally.read += 1;
        }
    }
    tally.both_over(50);
}

/// The example weaves (not the drafts) with a number set to an extreme, 40 each: refused
/// naming the file, or a cell of finite geometry that the bake's size check takes or refuses.
#[test]
fn weaves_with_extreme_numbers_are_refused_or_build() {
    let mut damage = Damage(0xd1b5_4a32_d192_ed03);
    let mut tally = Tally::default();
    for (path, name) in files("weaves", "toml") {
        let text = std::fs::read_to_string(&path).unwrap();
        if text.contains("wif =") {
            continue;
        }
        for _ in 0..40 {
            let parsed = WeaveSpec::from_toml_str(&damage.number(&text), &path)
                .and_then(|spec| yarn_geometry::resolve(&spec));
            let Some(w) = tally.read(parsed, &name) else {
                continue;
            };
            match yarn_geometry::Cell::build(&w) {
                Ok(cell) => {
                    let mesh: bvh_tracing::CellMesh = (&cell).into();
                    assert!(mesh.triangles.iter().flatten().all(|v| v.is_finite()));
                    let _ = cloth_precompute::check(&w, &cloth_precompute::BakeOptions::default());
                    tally.read += 1;
                }
                Err(_) => tally.refused += 1,
            }
        }
    }
    tally.both_over(20);
}

/// The example scenes with a number set to an extreme, 40 each: refused naming the file, or
/// a camera of finite placement and of sizes the renderer takes.
#[test]
fn scenes_with_extreme_numbers_are_refused_or_valid() {
    let mut damage = Damage(0x8cb9_2ba7_2f3d_8dd7);
    let mut tally = Tally::default();
    for (path, name) in files("scenes", "toml") {
        let text = std::fs::read_to_string(&path).unwrap();
        for _ in 0..40 {
            let parsed = SceneSpec::from_toml_str(&damage.number(&text), &path);
            if let Some(s) = tally.read(parsed, &name) {
                let c = &s.camera;
                let placed = [c.position, c.look_at, c.up];
                assert!(
                    placed.iter().flatten().all(|x| x.is_finite()),
                    "{name}: {c:?}"
                );
                assert!((1..=16384).contains(&c.width) && (1..=16384).contains(&c.height));
                assert!(c.samples >= 1, "{name}: {c:?}");
                tally.read += 1;
            }
        }
    }
    tally.both_over(20);
}
