//! Re-encodes the L2 and L3 coefficients of a `.ctab` file, for side-by-side comparisons of
//! the encodings on one bake: `cargo run --release -p cloth-formats --example ctab_recode --
//! IN.ctab ENCODING OUT.ctab` (ENCODING: f32, block8, block16 or mixed). The codes are
//! decoded and quantised again, so a recoded table carries both quantisations' error.

use std::path::Path;

use cloth_formats::{MappedCtab, ctab::Encoding};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, encoding, output] = args.as_slice() else {
        return Err("usage: ctab_recode IN.ctab ENCODING OUT.ctab".into());
    };
    let encoding = Encoding::from_name(encoding)
        .ok_or_else(|| format!("unknown encoding {encoding:?}: f32, block8, block16 or mixed"))?;
    let mut contents = MappedCtab::open(Path::new(input))?.contents();
    contents.l2.encoding = encoding;
    contents.l3.encoding = encoding;
    let bytes = cloth_formats::ctab::write_atomic(Path::new(output), &contents)?;
    println!("wrote {output} ({bytes} bytes, {})", encoding.name());
    Ok(())
}
