//! The yarn type of every thread: the declared yarns the lists use, and one copy of the first
//! yarn per thread colour for a `"by-color"` list.

use cloth_formats::WeaveError;
use cloth_formats::weave::{ThreadColors, WeaveSpec, YarnList, YarnType, srgb_to_linear};

/// The yarn types of a cell and which one each end and pick uses.
pub(super) struct Threads {
    pub yarn_types: Vec<YarnType>,
    pub warp: Vec<usize>,
    pub weft: Vec<usize>,
}

/// A thread's yarn before numbering: a declared yarn, or the `k`-th distinct colour.
#[derive(Clone, Copy)]
enum Pick {
    Declared(usize),
    Colour(usize),
}

impl Threads {
    /// The threads of `n` ends and of `n` picks, with their sRGB colours (empty without a
    /// draft). Declared yarns that no list uses are left out, colour copies come last.
    pub(super) fn of(
        spec: &WeaveSpec,
        (n_ends, warp_colors): (usize, &[[f32; 3]]),
        (n_picks, weft_colors): (usize, &[[f32; 3]]),
    ) -> Threads {
        let declared = &spec.yarns;
        let mut used = vec![false; declared.len()];
        let mut colours: Vec<[f32; 3]> = Vec::new();
        let mut picks = |list: &YarnList, n: usize, cols: &[[f32; 3]]| -> Vec<Pick> {
            match list {
                YarnList::Default => {
                    used[0] = true;
                    vec![Pick::Declared(0); n]
                }
                YarnList::List(idx) => {
                    idx.iter().for_each(|&k| used[k] = true);
                    (0..n).map(|t| Pick::Declared(idx[t % idx.len()])).collect()
                }
                YarnList::ByColor => cols
                    .iter()
                    .map(|c| {
                        let key = c.map(f32::to_bits);
                        let k = match colours.iter().position(|b| b.map(f32::to_bits) == key) {
                            Some(k) => k,
                            None => {
                                colours.push(*c);
                                colours.len() - 1
                            }
                        };
                        Pick::Colour(k)
                    })
                    .collect(),
            }
        };
        let warp = picks(&spec.warp_yarns, n_ends, warp_colors);
        let weft = picks(&spec.weft_yarns, n_picks, weft_colors);
        let mut yarn_types = Vec::new();
        let mut remap = vec![usize::MAX; declared.len()];
        for (k, y) in declared.iter().enumerate() {
            if used[k] {
                remap[k] = yarn_types.len();
                yarn_types.push(y.clone());
            }
        }
        let clone_base = yarn_types.len();
        for c in &colours {
            yarn_types.push(coloured(&declared[0], *c, spec.cell.thread_colors));
        }
        let number = |p: Vec<Pick>| -> Vec<usize> {
            p.into_iter()
                .map(|p| match p {
                    Pick::Declared(k) => remap[k],
                    Pick::Colour(c) => clone_base + c,
                })
                .collect()
        };
        Threads {
            yarn_types,
            warp: number(warp),
            weft: number(weft),
        }
    }

    /// Every yarn fits its spacing, and so does every pair of neighbours of one direction.
    pub(super) fn check_spacing(&self, spec: &WeaveSpec) -> Result<(), WeaveError> {
        // A colour copy `<name>-rrggbb` is anchored at the yarn it copies.
        let anchor = |name: &str| -> String {
            spec.yarns
                .iter()
                .position(|d| d.name == name || name.starts_with(&format!("{}-", d.name)))
                .map_or(spec.places.file.clone(), |k| {
                    spec.places.yarn_radius[k].clone()
                })
        };
        for (threads, spacing, direction) in [
            (&self.warp, spec.cell.warp_spacing, "warp"),
            (&self.weft, spec.cell.weft_spacing, "weft"),
        ] {
            for (t, &k) in threads.iter().enumerate() {
                let y = &self.yarn_types[k];
                if 2.0 * y.radius > spacing {
                    return Err(WeaveError::YarnTooThick {
                        at: anchor(&y.name),
                        yarn: y.name.clone(),
                        direction,
                        diameter: 2.0 * y.radius,
                        spacing,
                    });
                }
                let next = &self.yarn_types[threads[(t + 1) % threads.len()]];
                if y.radius + next.radius > spacing {
                    return Err(WeaveError::NeighboursTooThick {
                        at: anchor(&next.name),
                        a: y.name.clone(),
                        b: next.name.clone(),
                        direction,
                        sum: y.radius + next.radius,
                        spacing,
                    });
                }
            }
        }
        Ok(())
    }
}

/// A copy of `template` named after the sRGB colour `c`, which sets its rendered colour (the
/// bake solves the albedo) or its albedo.
fn coloured(template: &YarnType, c: [f32; 3], meaning: ThreadColors) -> YarnType {
    let mut y = template.clone();
    let hex = c.map(|x| (x * 255.0).round() as u8);
    y.name = format!("{}-{:02x}{:02x}{:02x}", y.name, hex[0], hex[1], hex[2]);
    let linear = c.map(srgb_to_linear);
    match meaning {
        ThreadColors::Appearance => y.color = Some(linear),
        ThreadColors::Albedo => (y.albedo, y.color) = (linear, None),
    }
    y
}
