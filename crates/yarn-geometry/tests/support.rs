//! Shared fixtures (the weave presets) and the property checks run on every cell.

use cloth_formats::weave::Segment;
use glam::{Vec2, Vec3};

use yarn_geometry::{Cell, ResolvedWeave, Tube, YarnDir, YarnShape};

/// The presets: plain, twills 2/1, 2/2, 3/1, 5-end satin (step 2), 2x2 basket.
pub fn presets() -> Vec<(&'static str, Vec<Vec<u8>>)> {
    let from = |n: usize, up: &dyn Fn(usize, usize) -> bool| -> Vec<Vec<u8>> {
        (0..n)
            .map(|j| (0..n).map(|i| u8::from(up(i, j))).collect())
            .collect()
    };
    vec![
        ("plain", vec![vec![1, 0], vec![0, 1]]),
        ("twill 2/1", from(3, &|i, j| (i + 3 - j) % 3 < 2)),
        ("twill 2/2", from(4, &|i, j| (i + 4 - j) % 4 < 2)),
        ("twill 3/1", from(4, &|i, j| (i + 4 - j) % 4 < 3)),
        ("satin 5", from(5, &|i, j| i == (2 * j) % 5)),
        ("basket 2x2", from(4, &|i, j| (i / 2 + j / 2) % 2 == 0)),
    ]
}

/// The default yarn of `weave.toml` at the default 1 mm spacing: `R_w + R_f = 0.5`.
pub fn shape() -> YarnShape {
    YarnShape {
        radius: 0.25,
        sides: 8,
        segment: Segment::PerCrossing(8),
    }
}

/// The preset cells as built.
pub fn preset_cells() -> Vec<(&'static str, ResolvedWeave, Cell)> {
    presets()
        .into_iter()
        .map(|(name, m)| {
            let p = ResolvedWeave::uniform(m, 1.0, shape());
            let cell = Cell::build(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
            (name, p, cell)
        })
        .collect()
}

/// A small deterministic generator for sample positions (PCG-style LCG).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next_f32(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }

    /// Barycentrics uniform over a triangle.
    pub fn barycentrics(&mut self) -> Vec3 {
        let (mut a, mut b) = (self.next_f32(), self.next_f32());
        if a + b > 1.0 {
            (a, b) = (1.0 - a, 1.0 - b);
        }
        Vec3::new(1.0 - a - b, a, b)
    }
}

/// Asserts every property of the tubes that holds for any cell; returns the worst
/// `(u, v)` round-trip error relative to (1, y_length).
pub fn check_cell(name: &str, cell: &Cell) -> f32 {
    let mut worst = 0.0f32;
    for yarn in &cell.yarns {
        let what = format!("{name}: {} {}", yarn.dir, yarn.index);
        let tube = &yarn.tube;
        check_closed_and_outward(&what, tube, yarn.radius);
        check_periodic(&what, tube, yarn.period_shift(cell.period));
        check_equal_segments(&what, tube);
        worst = worst.max(check_round_trip(&what, tube));
    }
    worst
}

/// Ring and column of vertex `i`.
fn grid(tube: &Tube, i: usize) -> (i64, i64) {
    let cols = tube.n_sides as usize + 1;
    ((i / cols) as i64, (i % cols) as i64)
}

/// The edge from vertex `p` to vertex `q` of one triangle as an edge of the joined grid
/// (kind `(dk, ds)`, start ring and column modulo the seams) and the sense it is walked in.
/// Identifying edges by kind and start keeps this right when a tube has only 1 or 2 rings.
fn grid_edge(tube: &Tube, p: usize, q: usize) -> ((i64, i64, i64, i64), i8) {
    let (mut a, mut b) = (grid(tube, p), grid(tube, q));
    let mut sense = 1;
    if (b.0 - a.0, b.1 - a.1) < (0, 0) {
        (a, b) = (b, a);
        sense = -1;
    }
    let kind = (b.0 - a.0, b.1 - a.1);
    assert!(
        matches!(kind, (1, 0) | (0, 1) | (1, 1)),
        "unexpected edge {kind:?}"
    );
    let (rings, sides) = (i64::from(tube.n_rings), i64::from(tube.n_sides));
    ((kind.0, kind.1, a.0 % rings, a.1 % sides), sense)
}

/// Once ring `n_rings` is identified with ring 0 and column `n_sides` with column 0, every
/// edge is shared by exactly two triangles that traverse it in opposite directions (a closed,
/// consistently oriented surface: a torus, V - E + F = 0); every geometric normal points away
/// from the centre line, and the periodic divergence-theorem volume is positive, at most
/// polygon area x length and not much less.
pub fn check_closed_and_outward(what: &str, tube: &Tube, radius: f32) {
    use std::collections::HashMap;
    let mut edges: HashMap<(i64, i64, i64, i64), Vec<i8>> = HashMap::new();
    let mut volume = 0.0f64;
    for t in 0..tube.triangle_count() {
        let v = tube.triangle_vertices(t);
        for e in 0..3 {
            let (edge, sense) = grid_edge(tube, v[e], v[(e + 1) % 3]);
            edges.entry(edge).or_default().push(sense);
        }
        let [a, b, c] = tube.triangle(t);
        let area = 0.5 * (b - a).cross(c - a);
        let outward: Vec3 = v.iter().map(|&i| tube.normals[i]).sum();
        assert!(area.dot(outward) > 0.0, "{what}: triangle {t} faces inward");
        // Flux of F = (0, 0, z), periodic in x and y: the two cut ends cancel.
        volume += f64::from((a.z + b.z + c.z) / 3.0) * f64::from(area.z);
    }
    let faces = tube.triangle_count();
    for (edge, senses) in &edges {
        assert!(
            senses.len() == 2 && senses[0] == -senses[1],
            "{what}: edge {edge:?} walked {senses:?}"
        );
    }
    let vertices = (tube.n_rings * tube.n_sides) as usize;
    assert_eq!(
        vertices + faces,
        edges.len(),
        "{what}: euler characteristic of a torus"
    );
    let n = f64::from(tube.n_sides);
    let r = f64::from(radius);
    let polygon = 0.5 * n * r * r * (std::f64::consts::TAU / n).sin();
    let expected = polygon * f64::from(tube.y_length());
    // Rings in the bisector planes pinch the tube at bends by cos(half the bend angle).
    let ratio = volume / expected;
    assert!(
        ratio > 0.8 && ratio < 1.0 + 1e-4,
        "{what}: volume {volume} vs polygon x length {expected}"
    );
}

/// End ring = start ring + period; seam column = column 0; tangents repeat.
pub fn check_periodic(what: &str, tube: &Tube, shift: Vec3) {
    let n = tube.n_rings;
    assert!(
        (tube.centers[n as usize] - tube.centers[0] - shift).length() <= 1e-5,
        "{what}: end centre"
    );
    assert_eq!(tube.tangents[n as usize], tube.tangents[0], "{what}");
    for s in 0..=tube.n_sides {
        let (first, last) = (tube.vertex_index(0, s), tube.vertex_index(n, s));
        let gap = (tube.positions[last] - tube.positions[first] - shift).length();
        assert!(gap <= 1e-5, "{what}: end ring vertex {s} off by {gap}");
        assert_eq!(tube.normals[last], tube.normals[first], "{what}");
    }
    for k in 0..=n {
        let (a, b) = (tube.vertex_index(k, 0), tube.vertex_index(k, tube.n_sides));
        assert_eq!(tube.positions[a], tube.positions[b], "{what}: u seam");
        assert_eq!(tube.normals[a], tube.normals[b], "{what}: u seam");
    }
}

/// Every centre-line segment is `s_length` long, within 1e-4 relative.
pub fn check_equal_segments(what: &str, tube: &Tube) {
    for (k, w) in tube.centers.windows(2).enumerate() {
        let len = (w[1] - w[0]).length();
        let rel = (len / tube.s_length - 1.0).abs();
        assert!(
            rel <= 1e-4,
            "{what}: segment {k} is {len}, s_length {}",
            tube.s_length
        );
    }
    assert!((tube.y_length() - tube.n_rings as f32 * tube.s_length).abs() < 1e-6);
}

/// Circular distance of two `u` values.
pub fn du(a: f32, b: f32) -> f32 {
    let d = (a - b).abs();
    d.min(1.0 - d)
}

/// Distance of two `v` values on a circle of length `len`.
pub fn dv(a: f32, b: f32, len: f32) -> f32 {
    let d = (a - b).abs();
    d.min(len - d)
}

/// `(u, v) -> (triangle, barycentrics) -> (u, v)` and `(triangle, b) -> (u, v) -> point`;
/// exact on vertices. Returns the worst relative `(u, v)` error.
pub fn check_round_trip(what: &str, tube: &Tube) -> f32 {
    let len = tube.y_length();
    let mut rng = Lcg(tube.triangle_count() as u64 * 7 + 1);
    let mut worst = 0.0f32;
    for _ in 0..300 {
        let uv = Vec2::new(rng.next_f32(), rng.next_f32() * len);
        let (t, b) = tube.uv_to_triangle(uv);
        assert!(t < tube.triangle_count());
        assert!(
            b.min_element() >= 0.0 && (b.element_sum() - 1.0).abs() < 1e-5,
            "{what}: {b}"
        );
        let back = tube.surface_point(t, b).uv;
        let err = du(back.x, uv.x).max(dv(back.y, uv.y, len) / len);
        assert!(err <= 1e-5, "{what}: {uv} -> {back}");
        worst = worst.max(err);

        let t = (rng.next_f32() * tube.triangle_count() as f32) as usize;
        let sp = tube.surface_point(t, rng.barycentrics());
        assert!((0.0..1.0).contains(&sp.uv.x) && (0.0..len).contains(&sp.uv.y));
        let again = tube.uv_to_point(sp.uv);
        let gap = (again.p - sp.p).length();
        // The point may come back on the other seam: one period away.
        let gap = gap.min((again.p - sp.p - tube.period_shift()).length());
        let gap = gap.min((again.p - sp.p + tube.period_shift()).length());
        assert!(gap <= 1e-5 * len, "{what}: point moved by {gap}");
    }
    for k in 0..tube.n_rings {
        for s in 0..tube.n_sides {
            let i = tube.vertex_index(k, s);
            let sp = tube.uv_to_point(tube.vertex_uv(i));
            assert_eq!(sp.p, tube.positions[i], "{what}: vertex ({k}, {s})");
            assert_eq!(sp.uv, tube.vertex_uv(i), "{what}: vertex ({k}, {s})");
        }
    }
    worst
}

/// How close crossing centre lines come, relative to `R_w + R_f`, over every warp/weft pair
/// (periodic copies included).
pub struct Clearance {
    /// Smallest distance between control points (they lie on the smooth centre lines).
    pub points: f64,
    /// Smallest distance between polyline segments.
    pub segments: f64,
    /// Smallest `segments - allowed`, where `allowed` deducts from `D = R_w + R_f` the
    /// sagittas by which chords of length `S_w`, `S_f` cut inside the wrapping arcs (radius D).
    pub segment_margin: f64,
}

pub fn clearance(cell: &Cell) -> Clearance {
    let copies = |yarn: &yarn_geometry::Yarn| -> Vec<glam::DVec3> {
        let shift = yarn.period_shift(cell.period).as_dvec3();
        let c = &yarn.tube.centers;
        (-1..=1)
            .flat_map(|m: i32| c.iter().map(move |p| p.as_dvec3() + shift * f64::from(m)))
            .collect()
    };
    let mut worst = Clearance {
        points: f64::INFINITY,
        segments: f64::INFINITY,
        segment_margin: f64::INFINITY,
    };
    for warp in cell.yarns.iter().filter(|y| y.dir == YarnDir::Warp) {
        let a = copies(warp);
        for weft in cell.yarns.iter().filter(|y| y.dir == YarnDir::Weft) {
            let b = copies(weft);
            let contact = f64::from(warp.radius) + f64::from(weft.radius);
            let mut pt = f64::INFINITY;
            let mut seg = f64::INFINITY;
            for p in a.windows(2) {
                for q in b.windows(2) {
                    pt = pt.min(p[0].distance(q[0]));
                    seg = seg.min(segment_distance(p[0], p[1], q[0], q[1]));
                }
            }
            let d = contact;
            let (sw, sf) = (f64::from(warp.tube.s_length), f64::from(weft.tube.s_length));
            // A chord of length s inside an arc of radius d lies up to its sagitta inside.
            let sagitta = |s: f64| d - (d * d - 0.25 * s * s).max(0.0).sqrt();
            let allowed = (d - sagitta(sw) - sagitta(sf)) / contact;
            worst.points = worst.points.min(pt / contact);
            worst.segments = worst.segments.min(seg / contact);
            worst.segment_margin = worst.segment_margin.min(seg / contact - allowed);
        }
    }
    worst
}

/// Distance between segments `[p0, p1]` and `[q0, q1]` (Ericson, Real-Time Collision
/// Detection 5.1.9, non-degenerate segments).
fn segment_distance(p0: glam::DVec3, p1: glam::DVec3, q0: glam::DVec3, q1: glam::DVec3) -> f64 {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    let (b, c) = (d1.dot(d2), d1.dot(r));
    let denom = a * e - b * b;
    let mut s = if denom > 1e-18 {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (p0 + d1 * s).distance(q0 + d2 * t)
}

/// Whether the wrapping arcs fit between all neighbouring crossings of `p` (a sufficient
/// test from the thickest yarn): there the centre lines are guaranteed to keep `R_w + R_f`.
pub fn wraps_fit(p: &ResolvedWeave) -> bool {
    let r_max = p
        .yarn_types
        .iter()
        .map(|y| f64::from(y.radius))
        .fold(0.0, f64::max);
    let contact = 2.0 * r_max;
    let share = f64::from(p.crimp_balance.max(1.0 - p.crimp_balance));
    let rise = 2.0 * share * f64::from(p.crimp) * contact;
    let pitch = f64::from(p.warp_spacing.min(p.weft_spacing));
    rise < pitch && (pitch * pitch + rise * rise) / (2.0 * rise) >= 2.0 * contact
}
