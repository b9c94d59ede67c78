//! Mutates the values of a valid `.ctab` file (the golden table), reseals its checksums so
//! that the mutation reaches the checks of meaning, and asserts what the reader promises of
//! a table it accepts: every lookup is finite, and the contents round-trip exactly through
//! the writer. Each 8 bytes of input are one mutation: a little-endian u32 offset (taken
//! modulo the file's length, aligned to 4) and the u32 written there, so a mutation can put
//! any f32 (1e30, -50, NaN) or count into any field.

#![no_main]

use cloth_formats::{
    Ctab,
    ctab::{Encoding, Transport, reseal_checksums, to_bytes},
};
use libfuzzer_sys::fuzz_target;

const GOLDEN: &[u8] = include_bytes!("../../testdata/golden/small.ctab");

fn finite(v: [f32; 3], what: &str) {
    assert!(v.iter().all(|x| x.is_finite()), "{what}: {v:?}");
}

fn check(bytes: &[u8]) {
    let Ok(table) = Ctab::from_bytes(bytes) else {
        return;
    };
    for t in Transport::ALL {
        let w = table.light_weights(t, 0.4, 2.0, [1.0, 0.5, 0.25]);
        w.iter().for_each(|&x| finite(x, "light weight"));
        let sky = table.project_radiance(t, |_| [1.0; 3]);
        let mut coef = vec![[0f32; 3]; table.rank(t)];
        for y in 0..table.n_yarns() {
            finite(table.eval(t, y, 0.3, 0.7, 0.2, 5.0, &w), "eval");
            finite(table.eval(t, y, -2.5, 1e9, 3.0, -1.0, &sky), "eval of the sky");
            finite(table.eval_sampled(t, y, 0.6, 0.1, 1.2, 2.0, &w, 0.7), "eval_sampled");
            table.add_coefficients(t, y, 0.9, 0.4, 0.3, 4.0, 1.0, &mut coef);
        }
        coef.iter().for_each(|&x| finite(x, "coefficient"));
    }
    finite(table.brdf(0.1, 0.2, 1.5, 6.0), "brdf");
    let mut c = table.contents();
    c.l2.encoding = Encoding::F32;
    c.l3.encoding = Encoding::F32;
    let again = to_bytes(&c).expect("decoded contents must be writable");
    let back = Ctab::from_bytes(&again)
        .expect("written bytes must decode")
        .contents();
    assert_eq!(back, c, "round trip changed the contents");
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
