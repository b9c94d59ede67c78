//! The weaves under `testdata/weaves/` build into valid cells through `cloth_formats`.

use crate::support::{check_cell, clearance, wraps_fit};
use cloth_formats::WeaveSpec;
use cloth_formats::weave::Layers;
use std::path::Path;

use yarn_geometry::Cell;

#[test]
fn testdata_weaves_build_valid_cells() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/weaves");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 6, "{names:?}");
    for path in names {
        let spec = WeaveSpec::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let params = yarn_geometry::resolve(&spec).unwrap_or_else(|e| panic!("{e}"));
        let cell = Cell::build(&params).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(cell.yarns.len(), params.n_ends + params.n_picks, "{name}");
        // The lengths without the tubes are the tubes' own, bit for bit.
        let lengths = Cell::yarn_lengths(&params).unwrap();
        let of_tubes: Vec<_> = cell
            .yarns
            .iter()
            .map(|y| (y.dir, y.yarn_type, y.tube.y_length().to_bits()))
            .collect();
        let without: Vec<_> = lengths
            .iter()
            .map(|l| (l.dir, l.yarn_type, l.y_length.to_bits()))
            .collect();
        assert_eq!(without, of_tubes, "{name}");
        // The large WIF repeats only get the cheap checks (the all-pairs clearance is
        // quadratic in their length).
        if cell.triangle_count() < 100_000 {
            check_cell(&name, &cell);
            let c = clearance(&cell);
            let fit = params.layers == Layers::TwoFlat || wraps_fit(&params);
            eprintln!(
                "{name}: clearance ratio {:.6} (wrapping arcs fit: {fit})",
                c.points
            );
            // Every example weave is loose enough for its crimp: the centre lines keep
            // `R_w + R_f` at every crossing, whether or not the sufficient arc test holds.
            assert!(
                c.points >= 1.0 - 1e-3,
                "{name}: clearance ratio {}",
                c.points
            );
        }
    }
}
