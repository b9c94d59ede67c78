//! The check both targets end with: a table's decoded contents, written again in the `f32`
//! encoding, decode to the same contents.

use cloth_formats::{
    Ctab, CtabContents,
    ctab::{Encoding, to_bytes},
};

pub fn assert_round_trip(mut c: CtabContents) {
    c.l2.encoding = Encoding::F32;
    c.l3.encoding = Encoding::F32;
    let again = to_bytes(&c).expect("decoded contents must be writable");
    let back = Ctab::from_bytes(&again)
        .expect("written bytes must decode")
        .contents();
    assert_eq!(back, c, "round trip changed the contents");
}
