//! Decodes arbitrary bytes as a `.ctab` file, as they are and with their checksums resealed
//! (so that mutations reach the checks behind the checksums). Where decoding succeeds, every
//! code is read through the zero-copy views the renderer's lookups read (every encoding, the
//! bit-packed `mixed` one included) and the decoded contents survive an exact round trip
//! through the writer. (The lookups themselves are the renderer's: its tests/lookup.rs runs
//! them on damaged tables.)

#![no_main]

use cloth_formats::{
    Ctab,
    ctab::{Transport, reseal_checksums},
};
use libfuzzer_sys::fuzz_target;

#[path = "../common/round_trip.rs"]
mod round_trip;

fn check(bytes: &[u8]) {
    let Ok(table) = Ctab::from_bytes(bytes) else {
        return;
    };
    for t in Transport::ALL {
        for y in 0..table.n_yarns() + 1 {
            let stored = table.stored(t, y);
            let block = (3 * table.rank(t)).max(1);
            for i in 0..stored.codes.len() {
                let _ = stored.codes.at(i) * stored.scale(i / block);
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
