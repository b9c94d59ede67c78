//! The plan of a keyed bake (ALGORITHM.md section 23): every crossing's key (the 3 x 3 window
//! of the interlacing matrix around it and the yarns in it), the small periodic cells
//! ("contexts") whose bakes hold every key once, and which crossing of which context stands
//! for each key. What a draft costs then follows the number of keys, not its size.

use std::collections::HashMap;

use crate::ResolvedWeave;

/// Threads of a key's window each way.
const WINDOW: usize = 3;
/// Threads each side of a crossing that a window context must reproduce to be chosen.
const REPRODUCED: usize = 2;

/// What a keyed bake bakes and how the draft's crossings map to it.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyedPlan {
    /// Key of the crossing of pick `j` and end `i` at `key_of[j * n_ends + i]`, numbered in
    /// the order of first appearance (picks first, then ends).
    pub key_of: Vec<u32>,
    /// Distinct keys.
    pub n_keys: usize,
    /// The cells to bake, in order; every key is kept from exactly one of them.
    pub contexts: Vec<Context>,
}

/// One periodic cell of a keyed bake and the crossings kept from it.
#[derive(Clone, Debug, PartialEq)]
pub struct Context {
    /// The cell: a window of the draft tiled periodically, or the whole draft.
    pub weave: ResolvedWeave,
    /// `(key, end, pick)`: the crossing of the context's `end` and `pick` stands for `key`.
    pub keeps: Vec<Kept>,
    /// The key of each of its crossings (`pick * ends + end`) where the draft has it: the
    /// crossings alike to a kept one, whose pieces the bake averages with it.
    pub keys: Vec<Option<u32>>,
}

/// A key kept from a context: the crossing of the context's end `end` and pick `pick`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kept {
    pub key: u32,
    pub end: usize,
    pub pick: usize,
}

impl KeyedPlan {
    /// The plan for `weave`: keys by [`key_at`]; for the first crossing of each key not yet
    /// held, the context [`best_window`] finds, which holds every key its crossings have.
    /// The whole cell is one context instead when it has no more crossings than those
    /// contexts together and at most [`MAX_CONTEXT_CROSSINGS`].
    pub fn of(weave: &ResolvedWeave) -> KeyedPlan {
        let (ends, picks) = (weave.n_ends, weave.n_picks);
        let classes = Classes::of(weave);
        let mut ids: HashMap<Vec<u32>, u32> = HashMap::new();
        let mut first: Vec<(usize, usize)> = Vec::new();
        let mut key_of = Vec::with_capacity(ends * picks);
        for j in 0..picks {
            for i in 0..ends {
                let next = ids.len() as u32;
                let id = *ids.entry(key_at(weave, &classes, i, j)).or_insert_with(|| {
                    first.push((i, j));
                    next
                });
                key_of.push(id);
            }
        }
        let n_keys = ids.len();
        let mut held = vec![false; n_keys];
        let mut windows = Vec::new();
        for &(i, j) in &first {
            if held[ids[&key_at(weave, &classes, i, j)] as usize] {
                continue;
            }
            let context = best_window(weave, i, j, &ids, &held);
            for k in &context.keeps {
                held[k.key as usize] = true;
            }
            windows.push(context);
        }
        let window_cost: usize = windows
            .iter()
            .map(|c| c.weave.n_ends * c.weave.n_picks)
            .sum();
        let contexts = if ends * picks <= window_cost.min(MAX_CONTEXT_CROSSINGS) {
            let keeps = first
                .iter()
                .enumerate()
                .map(|(key, &(i, j))| Kept {
                    key: key as u32,
                    end: i,
                    pick: j,
                })
                .collect();
            vec![Context {
                weave: weave.clone(),
                keeps,
                keys: key_of.iter().map(|&k| Some(k)).collect(),
            }]
        } else {
            windows
        };
        KeyedPlan {
            key_of,
            n_keys,
            contexts,
        }
    }

    /// The per-cell bake: `weave` whole as one context, every crossing its own key. What the
    /// windows and the keys are measured against.
    pub fn whole(weave: &ResolvedWeave) -> KeyedPlan {
        let (ends, picks) = (weave.n_ends, weave.n_picks);
        let keeps = (0..picks)
            .flat_map(|pick| (0..ends).map(move |end| (end, pick)))
            .enumerate()
            .map(|(key, (end, pick))| Kept {
                key: key as u32,
                end,
                pick,
            })
            .collect();
        KeyedPlan {
            key_of: (0..(ends * picks) as u32).collect(),
            n_keys: ends * picks,
            contexts: vec![Context {
                weave: weave.clone(),
                keeps,
                keys: (0..(ends * picks) as u32).map(Some).collect(),
            }],
        }
    }

    /// Crossings of the draft that each key stands for.
    pub fn counts(&self) -> Vec<u64> {
        let mut counts = vec![0u64; self.n_keys];
        for &k in &self.key_of {
            counts[k as usize] += 1;
        }
        counts
    }

    /// Crossings over all contexts: what the bake's transport costs, in crossings.
    pub fn cost(&self) -> usize {
        self.contexts
            .iter()
            .map(|c| c.weave.n_ends * c.weave.n_picks)
            .sum()
    }
}

/// For each yarn type, the first type that shadows and shapes alike (radius, sides,
/// sampling, extinction): what a neighbour contributes to a key, so that thread colours
/// multiply keys only at the crossing itself.
struct Classes(Vec<u32>);

impl Classes {
    fn of(weave: &ResolvedWeave) -> Classes {
        let types = &weave.yarn_types;
        Classes(
            types
                .iter()
                .map(|t| {
                    types
                        .iter()
                        .position(|o| {
                            (o.radius, o.sides, o.segment, o.tau)
                                == (t.radius, t.sides, t.segment, t.tau)
                        })
                        .unwrap_or(0) as u32
                })
                .collect(),
        )
    }
}

/// The key of the crossing of end `i` and pick `j`: the periodic 3 x 3 window of the matrix
/// around it, the yarn types of that end and pick, and the shadowing classes of the
/// neighbouring ends and picks.
fn key_at(weave: &ResolvedWeave, classes: &Classes, i: usize, j: usize) -> Vec<u32> {
    let (ends, picks) = (weave.n_ends, weave.n_picks);
    let r = WINDOW / 2;
    let (di0, dj0) = (ends - r % ends, picks - r % picks);
    let mut key = Vec::with_capacity(WINDOW * WINDOW + 2 + 2 * WINDOW);
    for dj in 0..WINDOW {
        let row = &weave.matrix[(j + dj0 + dj) % picks];
        key.extend((0..WINDOW).map(|di| u32::from(row[(i + di0 + di) % ends])));
    }
    key.push(weave.warp_yarn[i] as u32);
    key.push(weave.weft_yarn[j] as u32);
    for d in 0..WINDOW {
        key.push(classes.0[weave.warp_yarn[(i + di0 + d) % ends]]);
        key.push(classes.0[weave.weft_yarn[(j + dj0 + d) % picks]]);
    }
    key
}

/// Window sizes tried for a context, each way: small ones tile a regular weave exactly,
/// larger ones hold more keys of a draft at once.
const SIZES: [usize; 3] = [2, 3, 4];

/// Most crossings of a context. Its working memory grows with them (about 0.24 GB each at
/// the default grids), which bounds the bake's peak whatever the draft: a window up to 12,
/// a window that tiles the draft exactly around its crossing (a regular weave's repeat) or
/// the whole repeat up to 16.
pub const MAX_CONTEXT_CROSSINGS: usize = 16;
const MAX_WINDOW_CROSSINGS: usize = 12;

/// The context for the crossing of end `i` and pick `j`, whose key is not `held` yet: of the
/// windows of the draft holding that crossing with its key (every size of [`SIZES`] each way
/// at most the draft's, the crossing at every place, at most [`MAX_WINDOW_CROSSINGS`]
/// crossings or [`MAX_CONTEXT_CROSSINGS`] for an exact tiling), the one whose crossings hold
/// the most keys not yet held per crossing baked, counting half again a window whose tiling
/// reproduces the draft over the 5 x 5 threads around the crossing (a regular weave's own
/// repeat); among equals the smallest.
fn best_window(
    weave: &ResolvedWeave,
    i: usize,
    j: usize,
    ids: &HashMap<Vec<u32>, u32>,
    held: &[bool],
) -> Context {
    let (ends, picks) = (weave.n_ends, weave.n_picks);
    let fits = |s: usize, n: usize| s <= n || (s == SIZES[0] && n < s);
    let target = ids[&key_at(weave, &Classes::of(weave), i, j)];
    let mut best: Option<(f64, usize, Context)> = None;
    for &sy in SIZES.iter().filter(|&&s| fits(s, picks)) {
        for &sx in SIZES.iter().filter(|&&s| fits(s, ends)) {
            let (sx, sy) = (sx.min(ends), sy.min(picks));
            if sx * sy > MAX_CONTEXT_CROSSINGS {
                continue;
            }
            for oy in 0..sy {
                for ox in 0..sx {
                    let mut c = window(weave, i, j, (sx, sy), (ox, oy));
                    let own = Classes::of(&c.weave);
                    // Each key from its crossing deepest inside the window, whose wider
                    // neighbourhood the tiling keeps best.
                    let depth = |ci: usize, cj: usize| ci.min(sx - 1 - ci).min(cj).min(sy - 1 - cj);
                    let mut order: Vec<(usize, usize)> = (0..sy)
                        .flat_map(|cj| (0..sx).map(move |ci| (ci, cj)))
                        .collect();
                    order.sort_by_key(|&(ci, cj)| std::cmp::Reverse(depth(ci, cj)));
                    let mut new = vec![false; held.len()];
                    c.keys = (0..sy)
                        .flat_map(|cj| (0..sx).map(move |ci| (ci, cj)))
                        .map(|(ci, cj)| ids.get(&key_at(&c.weave, &own, ci, cj)).copied())
                        .collect();
                    for (ci, cj) in order {
                        let Some(k) = c.keys[cj * sx + ci] else {
                            continue;
                        };
                        if !held[k as usize] && !new[k as usize] {
                            new[k as usize] = true;
                            c.keeps.push(Kept {
                                key: k,
                                end: ci,
                                pick: cj,
                            });
                        }
                    }
                    // The window must hold the key it is made for.
                    if !c.keeps.iter().any(|k| k.key == target) {
                        continue;
                    }
                    let cost = sx * sy;
                    let exact = reproduces(weave, i, j, (sx, sy), (ox, oy));
                    if cost > MAX_WINDOW_CROSSINGS && !exact {
                        continue;
                    }
                    // Keys per crossing, an exact tiling's counted half again.
                    let score = c.keeps.len() as f64 / cost as f64 * if exact { 1.5 } else { 1.0 };
                    let better = match &best {
                        None => true,
                        Some((b, bc, _)) => score > *b || (score == *b && cost < *bc),
                    };
                    if better {
                        best = Some((score, cost, c));
                    }
                }
            }
        }
    }
    // A window of at least 3 x 3 around the crossing holds its key by construction.
    best.expect("the 3 x 3 window holds its crossing's key").2
}

/// Whether the tiling of the window of `(sx, sy)` threads with the crossing of end `i` and
/// pick `j` at `(ox, oy)` equals the draft, matrix and thread types, over the 5 x 5 threads
/// around that crossing. The tiling puts at offset `d` from the crossing the draft's thread
/// at offset `fold(d)`.
fn reproduces(
    weave: &ResolvedWeave,
    i: usize,
    j: usize,
    (sx, sy): (usize, usize),
    (ox, oy): (usize, usize),
) -> bool {
    let (ends, picks) = (weave.n_ends, weave.n_picks);
    let at = |n: usize, base: usize, d: i64| (base as i64 + d).rem_euclid(n as i64) as usize;
    let fold = |s: usize, o: usize, d: i64| (o as i64 + d).rem_euclid(s as i64) - o as i64;
    let span = -(REPRODUCED as i64)..=REPRODUCED as i64;
    span.clone().all(|d| {
        weave.warp_yarn[at(ends, i, d)] == weave.warp_yarn[at(ends, i, fold(sx, ox, d))]
            && weave.weft_yarn[at(picks, j, d)] == weave.weft_yarn[at(picks, j, fold(sy, oy, d))]
    }) && span.clone().all(|dj| {
        span.clone().all(|di| {
            weave.matrix[at(picks, j, dj)][at(ends, i, di)]
                == weave.matrix[at(picks, j, fold(sy, oy, dj))][at(ends, i, fold(sx, ox, di))]
        })
    })
}

/// The window of `size = (sx, sy)` threads whose place `at = (ox, oy)` is the crossing of
/// end `i` and pick `j`, as a periodic cell.
fn window(
    weave: &ResolvedWeave,
    i: usize,
    j: usize,
    (sx, sy): (usize, usize),
    (ox, oy): (usize, usize),
) -> Context {
    let (ends, picks) = (weave.n_ends, weave.n_picks);
    let cols: Vec<usize> = (0..sx).map(|d| (i + ends * 4 - ox + d) % ends).collect();
    let rows: Vec<usize> = (0..sy).map(|d| (j + picks * 4 - oy + d) % picks).collect();
    let matrix = rows
        .iter()
        .map(|&r| cols.iter().map(|&c| weave.matrix[r][c]).collect())
        .collect();
    Context {
        weave: ResolvedWeave {
            matrix,
            n_ends: sx,
            n_picks: sy,
            warp_yarn: cols.iter().map(|&c| weave.warp_yarn[c]).collect(),
            weft_yarn: rows.iter().map(|&r| weave.weft_yarn[r]).collect(),
            ..weave.clone()
        },
        keeps: Vec::new(),
        keys: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::YarnShape;
    use cloth_formats::weave::Segment;

    fn weave(matrix: Vec<Vec<u8>>) -> ResolvedWeave {
        let shape = YarnShape {
            radius: 0.2,
            sides: 8,
            segment: Segment::PerCrossing(8),
        };
        ResolvedWeave::uniform(matrix, 1.0, shape)
    }

    fn twill(n: usize) -> Vec<Vec<u8>> {
        (0..n)
            .map(|j| (0..n).map(|i| u8::from((i + n - j) % n < n / 2)).collect())
            .collect()
    }

    /// Every key is kept exactly once, by a crossing whose key in its context is that key.
    fn check_cover(w: &ResolvedWeave) -> KeyedPlan {
        let plan = KeyedPlan::of(w);
        let mut kept = vec![0; plan.n_keys];
        for c in &plan.contexts {
            let own = Classes::of(&c.weave);
            let draft = Classes::of(w);
            for k in &c.keeps {
                kept[k.key as usize] += 1;
                let (fi, fj) = (0..w.n_picks)
                    .flat_map(|j| (0..w.n_ends).map(move |i| (i, j)))
                    .find(|&(i, j)| plan.key_of[j * w.n_ends + i] == k.key)
                    .unwrap();
                assert_eq!(
                    key_at(&c.weave, &own, k.end, k.pick),
                    key_at(w, &draft, fi, fj)
                );
            }
        }
        assert!(kept.iter().all(|&n| n == 1), "{kept:?}");
        plan
    }

    /// Small regular weaves are baked whole: the plain weave's two keys (over, under), a
    /// 2/2 twill's four, from the cell itself (a 4 x 3 window would hold the twill's keys at
    /// fewer crossings, but not its neighbourhoods).
    #[test]
    fn small_weaves_bake_whole() {
        let plain = check_cover(&weave(vec![vec![1, 0], vec![0, 1]]));
        assert_eq!((plain.n_keys, plain.contexts.len()), (2, 1));
        assert_eq!(plain.key_of, vec![0, 1, 1, 0]);
        let t = check_cover(&weave(twill(4)));
        assert_eq!((t.n_keys, t.contexts.len(), t.cost()), (4, 1, 16));
    }

    /// A large repeat of few keys costs its keys: the plain weave tiled 20 x 20 times is
    /// baked as one 2 x 2 window, a 12-end twill's 144 crossings as 56 in windows, a
    /// 5-end satin's 25 as two windows of 16.
    #[test]
    fn cost_follows_keys_not_size() {
        let big: Vec<Vec<u8>> = (0..40)
            .map(|j| (0..40).map(|i| u8::from((i + j) % 2 == 0)).collect())
            .collect();
        let plan = check_cover(&weave(big));
        assert_eq!((plan.n_keys, plan.cost()), (2, 4));
        assert_eq!(plan.counts(), vec![800, 800]);
        // A 6/6 twill: windows inside a float are alike, 10 keys of 144 crossings.
        let t = check_cover(&weave(twill(12)));
        assert_eq!(t.n_keys, 10);
        assert!(t.cost() < 144, "{}", t.cost());
        let satin: Vec<Vec<u8>> = (0..5)
            .map(|j| (0..5).map(|i| u8::from(i == (2 * j) % 5)).collect())
            .collect();
        let s = check_cover(&weave(satin));
        assert_eq!((t.cost(), t.contexts.len()), (56, 6));
        assert_eq!((s.n_keys, s.cost(), s.contexts.len()), (5, 16, 2));
    }

    /// Colours multiply keys at the crossing only: stripes of two colours in a type of the
    /// same shape give at most four times the keys of the weave, not a key per window of
    /// colours.
    #[test]
    fn colours_enter_at_the_crossing() {
        let mut w = weave(twill(8));
        let mut red = w.yarn_types[0].clone();
        red.albedo = [0.8, 0.1, 0.1];
        w.yarn_types.push(red);
        w.warp_yarn = vec![0, 1, 0, 0, 1, 1, 0, 1];
        let plan = check_cover(&w);
        assert!(plan.n_keys <= 2 * 8, "{}", plan.n_keys);
    }
}
