//! Decodes arbitrary bytes as a part file of a sharded bake, as they are and with their
//! checksum resealed (so that mutations reach the header and length checks). Where decoding
//! succeeds, the part encodes to bytes that decode to the same header and payload, and its payload reads as arrays until
//! a read is refused (every length checked against what is left).

#![no_main]

use cloth_formats::part::{self, PayloadReader};
use libfuzzer_sys::fuzz_target;

fn check(bytes: &[u8]) {
    let Ok((header, payload)) = part::decode(bytes) else {
        return;
    };
    let again = part::encode(&header, payload);
    let (h, p) = part::decode(&again).expect("an encoded part decodes");
    assert!(h == header && p == payload);
    let mut r = PayloadReader::new(payload);
    while r.f32s("values").is_ok() {}
    let mut r = PayloadReader::new(payload);
    while r.f64s("values").is_ok() {}
}

fuzz_target!(|data: &[u8]| {
    check(data);
    let mut buf = data.to_vec();
    part::reseal_checksum(&mut buf);
    check(&buf);
});
