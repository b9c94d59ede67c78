//! Decodes arbitrary bytes as a `.ctab` file, as they are and with their checksums resealed
//! (so that mutations reach the checks behind the checksums). Where decoding succeeds, every
//! code is read through the zero-copy views the renderer's lookups read (every encoding, the
//! bit-packed `mixed` one included), every cell of every yarn is addressed through its piece
//! map (each a stored block) and its row coordinate is in `[0, 1)`, and the decoded contents
//! survive an exact round trip
//! through the writer. (The lookups themselves are the renderer's: its tests/lookup.rs runs
//! them on damaged tables.)

#![no_main]

use cloth_formats::{
    Ctab,
    ctab::{Transport, reseal_checksums, row_fraction},
};
use libfuzzer_sys::fuzz_target;

#[path = "../common/round_trip.rs"]
mod round_trip;

fn check(bytes: &[u8]) {
    let Ok(table) = Ctab::from_bytes(bytes) else {
        return;
    };
    let n_view = table.view_grid().len();
    for t in Transport::ALL {
        let stored = table.stored(t);
        let block = (3 * table.rank(t)).max(1);
        for i in 0..stored.codes.len() {
            let _ = stored.codes.at(i) * stored.scale(i / block);
        }
        // Every yarn's pieces through its map: each cell's block is a stored one.
        for y in 0..table.n_yarns() + 1 {
            let Some(view) = table.yarn(y) else {
                assert!(table.block_index(y, 0, 0, 0).is_none());
                continue;
            };
            let (n_u, n_v) = (view.surface.n_u, view.surface.n_v);
            let rows = table.pieces().rows_per_piece;
            assert_eq!(n_v as usize, view.piece_map().len() * rows as usize);
            for iu in 0..n_u {
                for iv in 0..n_v {
                    for w in 0..n_view {
                        let b = table.block_index(y, iu, iv, w).expect("a cell of the yarn");
                        assert!(b < stored.codes.len() / block, "block {b} of yarn {y}");
                        let _ = stored.codes.at(b * block) * stored.scale(b);
                    }
                }
                assert!(table.block_index(y, iu, n_v, 0).is_none());
            }
            let bounds = view.piece_bounds();
            for i in 0..=4 * n_v {
                let v = view.y_length() * i as f32 / (4 * n_v) as f32;
                let f = row_fraction(bounds, rows, v);
                assert!((0.0..1.0).contains(&f), "row fraction {f} at {v}");
            }
        }
        let _ = table.bit_widths(t);
        let _ = table.basis(t);
    }
    let _ = table.brdf_values();
    round_trip::assert_round_trip(table.contents());
}

fuzz_target!(|data: &[u8]| {
    let mut buf = data.to_vec();
    check(&buf);
    if reseal_checksums(&mut buf) {
        check(&buf);
    }
});
