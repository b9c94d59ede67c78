//! Decodes arbitrary bytes as a `.ctab` file, as they are and with their checksums resealed
//! (so that mutations reach the checks behind the checksums). Where decoding succeeds, the
//! lookups run (every encoding, the bit-packed `mixed` one included) and the decoded contents
//! survive an exact round trip through the writer.

#![no_main]

use cloth_formats::{
    Ctab,
    ctab::{Encoding, Transport, reseal_checksums, to_bytes},
};
use libfuzzer_sys::fuzz_target;

fn check(bytes: &[u8]) {
    let Ok(table) = Ctab::from_bytes(bytes) else {
        return;
    };
    for t in Transport::ALL {
        let w = table.light_weights(t, 0.4, 2.0, [1.0, 0.5, 0.25]);
        let sky = table.project_radiance(t, |_| [1.0; 3]);
        let mut coef = vec![[0f32; 3]; table.rank(t)];
        for y in 0..table.n_yarns() {
            let _ = table.eval(t, y, 0.3, 0.7, 0.2, 5.0, &w);
            let _ = table.eval(t, y, -2.5, 1e9, 3.0, -1.0, &sky);
            let _ = table.eval_sampled(t, y, 0.6, 0.1, 1.2, 2.0, &w, 0.7);
            table.add_coefficients(t, y, 0.9, 0.4, 0.3, 4.0, 1.0, &mut coef);
        }
        let _ = table.bit_widths(t);
    }
    let _ = table.brdf(0.1, 0.2, 1.5, 6.0);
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
    let mut buf = data.to_vec();
    check(&buf);
    if reseal_checksums(&mut buf) {
        check(&buf);
    }
});
