//! Mutates the values of a valid `.ctab` file (the golden table), reseals its checksums so
//! that the mutation reaches the checks of meaning, and asserts what the reader promises of
//! a table it accepts: every value it decodes (basis, dequantised coefficients, BRDF) is
//! finite, every yarn's piece map names stored pieces of both tables and its row coordinates
//! lie in `[0, 1)`, and the contents round-trip exactly through the writer (that every lookup
//! over such a table is finite is the renderer's test: its tests/lookup.rs). Each 8 bytes of
//! input are one mutation: a little-endian u32 offset (taken modulo the file's length,
//! aligned to 4) and the u32 written there, so a mutation can put any f32 (1e30, -50, NaN) or
//! count into any field.

#![no_main]

use cloth_formats::{
    Ctab,
    ctab::{reseal_checksums, row_fraction},
};
use libfuzzer_sys::fuzz_target;

#[path = "../common/round_trip.rs"]
mod round_trip;

const GOLDEN: &[u8] = include_bytes!("../../testdata/golden/small.ctab");

fn finite(v: f32, what: &str) {
    assert!(v.is_finite(), "{what}: {v}");
}

fn check(bytes: &[u8]) {
    let Ok(table) = Ctab::from_bytes(bytes) else {
        return;
    };
    let c = table.contents();
    for low_rank in [&c.l2, &c.l3] {
        low_rank.basis.iter().for_each(|&x| finite(x, "basis"));
        low_rank
            .coef
            .iter()
            .flatten()
            .for_each(|&x| finite(x, "coefficient"));
    }
    c.brdf.iter().for_each(|&x| finite(x, "brdf"));
    // Every piece of every yarn maps to a stored piece whose coefficients are all there, and
    // every row coordinate along the yarn is in [0, 1).
    let rows = c.pieces.rows_per_piece;
    for (y, yarn) in c.yarns.iter().enumerate() {
        for (p, &s) in yarn.piece_map.iter().enumerate() {
            for low_rank in [&c.l2, &c.l3] {
                assert!(
                    (s as usize) < low_rank.coef.len(),
                    "yarn {y} piece {p}: {s}"
                );
            }
            let b = &yarn.piece_bounds;
            for v in [b[p], 0.5 * (b[p] + b[p + 1]), b[p + 1]] {
                let f = row_fraction(b, rows, v);
                assert!((0.0..1.0).contains(&f), "yarn {y} piece {p}: {f} at {v}");
            }
        }
    }
    round_trip::assert_round_trip(c);
}

fuzz_target!(|data: &[u8]| {
    let mut buf = GOLDEN.to_vec();
    for m in data.chunks_exact(8) {
        let at = u32::from_le_bytes([m[0], m[1], m[2], m[3]]) as usize % buf.len() & !3;
        if at + 4 <= buf.len() {
            buf[at..at + 4].copy_from_slice(&m[4..8]);
        }
    }
    if reseal_checksums(&mut buf) {
        check(&buf);
    }
});
