//! The table lookups (`TableLookup` over a validated `Ctab`): against brute force from the
//! decoded contents, between their variants, and finite on every table the reader accepts.

use std::path::Path;

use cloth_formats::{
    Ctab, CtabContents,
    ctab::{Transport, reseal_checksums, v_at_row},
};
use cloth_render::TableLookup;

/// The bytes of a golden table of testdata/golden.
fn golden(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../testdata/golden")
            .join(name),
    )
    .unwrap()
}

/// Every lookup of `t` at a few arguments (some far outside the grids) is finite.
fn all_lookups_finite(t: &Ctab, what: &str) {
    let finite =
        |v: [f32; 3], f: &str| assert!(v.iter().all(|x| x.is_finite()), "{what}, {f}: {v:?}");
    for table in Transport::ALL {
        let w = t.light_weights(table, 0.4, 2.0, [1.0, 0.5, 0.25]);
        w.iter().for_each(|&x| finite(x, "light weight"));
        let sky = t.project_radiance(table, |_| [1.0; 3]);
        let mut coef = vec![[0f32; 3]; t.rank(table)];
        for y in 0..t.n_yarns() {
            finite(t.eval(table, y, 0.3, 0.7, 0.2, 5.0, &w), "eval");
            finite(
                t.eval(table, y, 0.9, 0.1, 1.4, 1.0, &sky),
                "eval of the sky",
            );
            finite(
                t.eval(table, y, -2.5, 1e9, 3.0, -1.0, &sky),
                "eval far outside",
            );
            finite(
                t.eval_sampled(table, y, 0.6, 0.1, 1.2, 2.0, &w, 0.7),
                "eval_sampled",
            );
            t.add_coefficients(table, y, 0.9, 0.4, 0.3, 4.0, 1.0, &mut coef);
        }
        coef.iter().for_each(|&x| finite(x, "coefficient"));
    }
    finite(t.brdf(0.1, 0.2, 1.5, 6.0), "brdf");
}

/// `add_coefficients` dotted with the light weights is `eval`, on the golden table
/// (both tables, every yarn, between grid nodes).
#[test]
fn coefficients_dotted_with_weights_are_eval() {
    let bytes = golden("small.ctab");
    let t = Ctab::from_bytes(&bytes).unwrap();
    for table in Transport::ALL {
        let w = t.light_weights(table, 0.7, 2.0, [1.0, 0.5, 2.0]);
        for yarn in 0..t.n_yarns() {
            let (u, v, vt, vp) = (0.37, 0.11, 0.5, 4.1);
            let mut c = vec![[0f32; 3]; t.rank(table)];
            t.add_coefficients(table, yarn, u, v, vt, vp, 2.0, &mut c);
            let mut dot = [0f32; 3];
            for (c, w) in c.iter().zip(&w) {
                for i in 0..3 {
                    dot[i] += 0.5 * c[i] * w[i];
                }
            }
            let e = t.eval(table, yarn, u, v, vt, vp, &w);
            for i in 0..3 {
                assert!(
                    (dot[i] - e[i]).abs() <= 1e-5 * (1.0 + e[i].abs()),
                    "{dot:?} {e:?}"
                );
            }
            assert!(e.iter().any(|&x| x != 0.0));
            // The sampled view corner averages to eval over xi.
            let n = 4000;
            let mut mean = [0f64; 3];
            for i in 0..n {
                let xi = (i as f32 + 0.5) / n as f32;
                let s = t.eval_sampled(table, yarn, u, v, vt, vp, &w, xi);
                for c in 0..3 {
                    mean[c] += f64::from(s[c]) / f64::from(n);
                }
            }
            for i in 0..3 {
                assert!(
                    (mean[i] as f32 - e[i]).abs() <= 1e-3 * (1.0 + e[i].abs()),
                    "{mean:?} {e:?}"
                );
            }
        }
    }
}

/// Only the view corner is drawn: for every `xi`, `eval_sampled` stays continuous in the
/// surface position (a drawn surface cell would jump from one cell's value to its
/// neighbour's for some `xi` as `(u, v)` moves; that made close-ups three times as noisy).
#[test]
fn sampled_lookups_interpolate_the_surface() {
    for path in ["small.ctab", "small-mixed.ctab"] {
        let bytes = golden(path);
        let t = Ctab::from_bytes(&bytes).unwrap();
        for table in Transport::ALL {
            let w = t.light_weights(table, 0.7, 2.0, [1.0, 0.5, 2.0]);
            for yarn in 0..t.n_yarns() {
                let (vt, vp, du) = (0.5, 4.1, 1e-4);
                let mut scale = 0f32;
                let mut worst = 0f32;
                for j in 0..50 {
                    let (u, v) = (j as f32 / 50.0, 0.37 * j as f32 / 50.0);
                    for i in 0..200 {
                        let xi = (i as f32 + 0.5) / 200.0;
                        let a = t.eval_sampled(table, yarn, u, v, vt, vp, &w, xi);
                        let b = t.eval_sampled(table, yarn, u + du, v, vt, vp, &w, xi);
                        for c in 0..3 {
                            scale = scale.max(a[c].abs());
                            worst = worst.max((a[c] - b[c]).abs());
                        }
                    }
                }
                // Linear interpolation over a few cells moves the value by about
                // `du * n_u` of its range; a drawn cell would move it by the range.
                assert!(
                    worst <= 0.01 * scale,
                    "{table:?} yarn {yarn}: {worst} of {scale}"
                );
            }
        }
    }
}

/// The value of `table` at `yarn`'s surface cell `(iu, iv)`, view bin `w` and light bin
/// `light`, by brute force from the decoded coefficients: those of stored piece
/// `map[iv / rows]`, row `iv % rows`.
fn value(
    c: &CtabContents,
    table: Transport,
    yarn: usize,
    (iu, iv, w): (usize, usize, usize),
    light: usize,
) -> [f32; 3] {
    let t = match table {
        Transport::L2 => &c.l2,
        Transport::L3 => &c.l3,
    };
    let rows = c.pieces.rows_per_piece as usize;
    let s = c.yarns[yarn].piece_map[iv / rows] as usize;
    let entry = (iu * rows + iv % rows) * c.view_grid.len() + w;
    let k = t.rank as usize;
    let n_light = c.light_grid.len();
    let mut out = [0f32; 3];
    for kk in 0..k {
        for (ch, o) in out.iter_mut().enumerate() {
            *o += t.coef[s][(entry * k + kk) * 3 + ch] * t.basis[kk * n_light + light];
        }
    }
    out
}

fn close(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
    a.iter()
        .zip(&b)
        .all(|(x, y)| (x - y).abs() <= tol * (1.0 + y.abs()))
}

#[test]
fn eval_agrees_with_brute_force_at_centres_and_midpoints() {
    for name in ["small.ctab", "small-mixed.ctab"] {
        eval_agrees_with_brute_force_on(&golden(name));
    }
}

fn eval_agrees_with_brute_force_on(bytes: &[u8]) {
    let t = Ctab::from_bytes(bytes).unwrap();
    let c = t.contents();
    let (lg, vg) = (c.light_grid, c.view_grid);
    let rows = c.pieces.rows_per_piece;
    for table in Transport::ALL {
        for (yi, y) in c.yarns.iter().enumerate() {
            let (n_u, n_v) = (y.surface.n_u as usize, y.surface.n_v as usize);
            // The centre of row `t - 0.5` along the yarn (rows of equal length per piece).
            let at_row = |t: f32| v_at_row(&y.piece_bounds, rows, t);
            for l in 0..lg.len() {
                let (tl, pl) = lg.centre(l);
                let w = t.light_weights(table, tl, pl, [1.0, 2.0, 0.5]);
                for iu in 0..n_u {
                    for iv in 0..n_v {
                        for vi in 0..vg.len() {
                            let (tv, pv) = vg.centre(vi);
                            let u = (iu as f32 + 0.5) / n_u as f32;
                            let v = at_row(iv as f32 + 0.5);
                            let got = t.eval(table, yi, u, v, tv, pv, &w);
                            let want = value(&c, table, yi, (iu, iv, vi), l);
                            let want = [want[0], want[1] * 2.0, want[2] * 0.5];
                            assert!(close(got, want, 1e-5), "{table:?} y{yi} {got:?} {want:?}");
                        }
                    }
                }
            }
            // Halfway between u cells 0 and 1 (wrapping for the last), the mean of both.
            let w = t.light_weights(table, lg.centre(0).0, lg.centre(0).1, [1.0; 3]);
            let (tv, pv) = vg.centre(0);
            let v = at_row(0.5);
            let got = t.eval(table, yi, 1.0 / n_u as f32, v, tv, pv, &w);
            let a = value(&c, table, yi, (0, 0, 0), 0);
            let b = value(&c, table, yi, (1 % n_u, 0, 0), 0);
            let mean = [0, 1, 2].map(|i| 0.5 * (a[i] + b[i]));
            assert!(close(got, mean, 1e-5));
            // At every piece's start (pieces of unequal length, mapped to different stored
            // pieces), halfway between the last row of the piece before and the first of
            // this one; a quarter row further, three quarters and one quarter.
            let u = 0.5 / n_u as f32;
            for p in 0..y.piece_map.len() {
                let first = p * rows as usize;
                let last = (first + n_v - 1) % n_v;
                let a = value(&c, table, yi, (0, last, 0), 0);
                let b = value(&c, table, yi, (0, first, 0), 0);
                for (dt, fb) in [(0.0, 0.5), (0.25, 0.75)] {
                    let v = at_row(first as f32 + dt);
                    let got = t.eval(table, yi, u, v, tv, pv, &w);
                    let want = [0, 1, 2].map(|i| (1.0 - fb) * a[i] + fb * b[i]);
                    assert!(
                        close(got, want, 1e-5),
                        "{table:?} y{yi} piece {p} +{dt}: {got:?} {want:?}"
                    );
                }
            }
            // u wraps: u and u + 1 agree; v wraps: v and v + y_length agree.
            let (a, b) = (
                t.eval(table, yi, 1.3, v, 0.2, 0.1, &w),
                t.eval(table, yi, 0.3, v, 0.2, 0.1, &w),
            );
            assert!(close(a, b, 1e-5), "{a:?} {b:?}");
            let (a, b) = (
                t.eval(table, yi, 0.3, v + y.y_length(), 0.2, 0.1, &w),
                t.eval(table, yi, 0.3, v, 0.2, 0.1, &w),
            );
            assert!(close(a, b, 1e-5), "{a:?} {b:?}");
        }
    }
    assert_eq!(t.eval(Transport::L2, 99, 0.0, 0.0, 0.0, 0.0, &[]), [0.0; 3]);
}

/// Pieces that the maps send to one stored piece read the same blocks: at the centres of
/// their rows, every yarn gives the same value, and `locate_at` the same blocks.
#[test]
fn pieces_sharing_a_stored_piece_look_up_alike() {
    for name in ["small.ctab", "small-mixed.ctab"] {
        let bytes = golden(name);
        let t = Ctab::from_bytes(&bytes).unwrap();
        let rows = t.pieces().rows_per_piece;
        // (yarn, piece) of every piece, by stored piece.
        let mut by_stored = vec![Vec::new(); t.n_stored()];
        for (yi, y) in t.yarns().enumerate() {
            for (p, &s) in y.piece_map().iter().enumerate() {
                by_stored[s as usize].push((yi, p));
            }
        }
        assert!(
            by_stored
                .iter()
                .any(|v| { v.len() > 1 && v.iter().any(|x| x.0 != v[0].0) }),
            "{name}: no stored piece shared between yarns"
        );
        let (vt, vp) = (0.5, 4.1);
        for table in Transport::ALL {
            let w = t.light_weights(table, 0.7, 2.0, [1.0, 0.5, 2.0]);
            for pieces in &by_stored {
                for r in 0..rows {
                    let mut seen: Option<([f32; 3], Vec<usize>)> = None;
                    for &(yi, p) in pieces {
                        let y = t.yarn(yi).unwrap();
                        let u = 0.5 / y.surface.n_u as f32;
                        let row = (p as u32 * rows + r) as f32 + 0.5;
                        let v = v_at_row(y.piece_bounds(), rows, row);
                        let got = t.eval(table, yi, u, v, vt, vp, &w);
                        let at = t.locate_at(table, yi, u, v, vt, vp);
                        let mut blocks: Vec<usize> = at
                            .corners()
                            .iter()
                            .filter(|c| c.1 > 1e-3)
                            .map(|c| c.0)
                            .collect();
                        blocks.sort_unstable();
                        match &seen {
                            None => seen = Some((got, blocks)),
                            Some((first, b)) => {
                                assert!(close(got, *first, 1e-4), "{got:?} {first:?}");
                                assert_eq!(&blocks, b, "{name} y{yi} piece {p}");
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn sky_projection_matches_directional_lights() {
    let bytes = golden("small.ctab");
    let t = Ctab::from_bytes(&bytes).unwrap();
    let g = t.light_grid();
    // Radiance 1/solid_angle in bin 5 only is a unit directional light from its centre.
    let w = t.project_radiance(Transport::L2, |l| {
        if l == 5 {
            [1.0 / g.solid_angle(5); 3]
        } else {
            [0.0; 3]
        }
    });
    let (th, ph) = g.centre(5);
    let d = t.light_weights(Transport::L2, th, ph, [1.0; 3]);
    for (a, b) in w.iter().zip(&d) {
        assert!(close(*a, *b, 1e-5), "{a:?} {b:?}");
    }
}

#[test]
fn brdf_interpolates_stored_values() {
    let bytes = golden("small.ctab");
    let t = Ctab::from_bytes(&bytes).unwrap();
    let c = t.contents();
    let nv = c.view_grid.len();
    for l in 0..c.light_grid.len() {
        for v in 0..nv {
            let (a, b) = (c.light_grid.centre(l), c.view_grid.centre(v));
            let got = t.brdf(a.0, a.1, b.0, b.1);
            let at = (l * nv + v) * 3;
            assert!(close(
                got,
                [c.brdf[at], c.brdf[at + 1], c.brdf[at + 2]],
                1e-6
            ));
        }
    }
}

/// What the reader promises of a table it accepts, over a fixed sample: the golden table
/// with one f32 anywhere replaced by a hostile value and resealed is either refused or gives
/// finite values from every lookup (light weights, eval, eval of a sky, the sampled eval,
/// coefficients, the BRDF).
#[test]
fn accepted_mutations_of_a_table_give_finite_lookups() {
    let golden = golden("small.ctab");
    let values = [
        1e30f32,
        -1e30,
        1e-30,
        -50.0,
        7.0,
        65504.0,
        f32::MAX,
        -0.0,
        3.0e9,
    ];
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let (mut accepted, mut refused) = (0, 0);
    for i in 0..3000 {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let at = ((state >> 33) as usize % golden.len()) & !3;
        let mut bytes = golden.clone();
        bytes[at..at + 4].copy_from_slice(&values[i % values.len()].to_le_bytes());
        if !reseal_checksums(&mut bytes) {
            continue;
        }
        let Ok(t) = Ctab::from_bytes(&bytes) else {
            refused += 1;
            continue;
        };
        accepted += 1;
        all_lookups_finite(&t, &format!("at {at}"));
    }
    // Both outcomes occur: a mutation that lands on a value the writer could make (a code,
    // a basis value within bounds) is accepted, the others are refused.
    assert!(
        accepted > 100 && refused > 100,
        "{accepted} accepted, {refused} refused"
    );
}

/// Random byte mutations anywhere, checksums resealed half of the time: what the reader
/// accepts never panics in a lookup and gives finite values.
#[test]
fn random_mutations_give_finite_lookups() {
    for name in ["small.ctab", "small-mixed.ctab"] {
        let bytes = golden(name);
        let mut state = 42u64;
        let mut next = || {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        };
        for i in 0..3000 {
            let mut b = bytes.clone();
            for _ in 0..1 + next() % 4 {
                let at = (next() % b.len() as u64) as usize;
                b[at] = next() as u8;
            }
            if i % 2 == 0 {
                reseal_checksums(&mut b);
            }
            if let Ok(t) = Ctab::from_bytes(&b) {
                all_lookups_finite(&t, &format!("{name}, mutation {i}"));
            }
        }
    }
}
