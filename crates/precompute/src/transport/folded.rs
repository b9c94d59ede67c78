//! F folded onto a yarn's own surface cells, with the area factors of a crimped yarn.

use std::sync::Arc;

use rayon::prelude::*;

use crate::scatter::ScatterTable;
use crate::surface::YarnSurface;

/// Which part of F a [`FoldedKernel`] holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// Every order of scattering.
    All,
    /// The first order alone ([`ScatterTable::exits_single`]): the part of L2 that is
    /// computed elsewhere where the renderer integrates it, or exactly.
    Single,
}

/// F (or its first order, [`Part`]) of one yarn type folded onto a yarn period of `n_v` rows
/// and one `u` winding: `[incident][du][dv][exit][colour]` with `du in 0..n_u`, `dv in 0..n_v`
/// cell offsets. It depends on the yarn only through its type, period and winding, so the
/// yarns alike in those share one (a window's warp ends do): it is as large as the yarn's L2.
pub struct FoldedKernel {
    n_u: usize,
    n_v: usize,
    n_dir: usize,
    data: Vec<f32>,
    /// Per incident bin and offset (`[inc * cells + off]`), the flux per colour F sends
    /// there (per unit area).
    flux: Vec<[f64; 3]>,
    /// Offsets `(du, dv)` that carry all but a negligible part of F's energy, for L3.
    significant: Vec<(usize, usize)>,
    /// Offsets `(du, dv)` that F sends any light to, for L2: F's photons reach only part of
    /// a long yarn (the overshot draft's: 498-700 of 960 cells, 572 of 1 920).
    reached: Vec<(usize, usize)>,
}

impl FoldedKernel {
    /// F's `part` folded onto `surface`'s period and winding.
    ///
    /// # Panics
    /// For [`Part::Single`] if F did not keep its first order apart.
    pub fn new(f: &ScatterTable, surface: &YarnSurface, part: Part) -> FoldedKernel {
        let (n_u, n_v, n_dir) = (surface.n_u, surface.n_v, f.grid.len());
        assert_eq!(f.n_u, n_u, "F and the surface grid must agree on u cells");
        assert!(
            part == Part::All || f.has_single(),
            "F's first order must be kept apart (ScatterSettings::single_apart)"
        );
        let m = n_dir * 3;
        let mut data = vec![0.0f32; n_dir * n_u * n_v * m];
        let half = (f.n_v / 2) as i64;
        let add = |dst: &mut [f32], src: &[f32]| dst.iter_mut().zip(src).for_each(|(d, s)| *d += s);
        for inc in 0..n_dir {
            for du in 0..n_u {
                let du_tube = if surface.u_along_x {
                    du
                } else {
                    (n_u - du) % n_u
                };
                for j in 0..f.n_v {
                    let dv = (j as i64 - half).rem_euclid(n_v as i64) as usize;
                    let at = ((inc * n_u + du_tube) * n_v + dv) * m;
                    let exits = match part {
                        Part::All => f.exits(inc, du, j),
                        Part::Single => f.exits_single(inc, du, j),
                    };
                    add(&mut data[at..at + m], &exits);
                }
            }
        }
        // Energy per offset, summed over incident and exit bins (projected solid angles).
        let grid = f.grid;
        let proj: Vec<f32> = (0..n_dir)
            .map(|d| cloth_optics::projected_solid_angle(&grid, d))
            .collect();
        let cells = n_u * n_v;
        let mut flux = vec![[0.0f64; 3]; n_dir * cells];
        for (at, e) in flux.iter_mut().enumerate() {
            for (rgb, p) in data[at * m..(at + 1) * m].chunks_exact(3).zip(&proj) {
                for c in 0..3 {
                    e[c] += f64::from(rgb[c] * p);
                }
            }
        }
        let mut energy = vec![0.0f64; cells];
        for inc in 0..n_dir {
            for off in 0..cells {
                let e = flux[inc * cells + off];
                energy[off] += (e[0] + e[1] + e[2]) * f64::from(proj[inc]);
            }
        }
        let total: f64 = energy.iter().sum();
        let significant = (0..cells)
            .filter(|&o| energy[o] > 1e-5 * total)
            .map(|o| (o / n_v, o % n_v))
            .collect();
        let reached = (0..cells)
            .filter(|&o| (0..n_dir).any(|inc| flux[inc * cells + o] != [0.0; 3]))
            .map(|o| (o / n_v, o % n_v))
            .collect();
        FoldedKernel {
            n_u,
            n_v,
            n_dir,
            data,
            flux,
            significant,
            reached,
        }
    }
}

/// What a [`FoldedKernel`] depends on: yarn type, `n_u`, `n_v` and winding.
type KernelKey = (usize, usize, usize, bool);

/// F folded onto one yarn's surface cells: the kernel its type, period and winding share,
/// and the area factors of its own cells.
pub struct FoldedScatter {
    kernel: Arc<FoldedKernel>,
    /// Per entry cell and incident bin (`[cell * n_dir + inc]`), per colour: the factor on
    /// F's radiance of the light entering there (see `exit_scale`).
    entry_scale: Vec<[f32; 3]>,
    /// Per exit cell, the other factor on F's radiance. F is traced in a straight cylinder
    /// whose cells all have one area `A_F`; a crimped yarn's cells are larger on the outside
    /// of a bend and smaller inside (the default plain weave's from 0.58 to 1.38 `A_F`). Light that
    /// leaves near where it entered has the radiance F gives for the irradiance there, which
    /// is F's radiance times `A_F / A_cell`; light that spread far (high albedo) reaches the
    /// larger outer cells over their larger area. Either alone is right in one limit only
    /// (docs/VALIDATION.md, "Tried and not kept"). The kernel used is symmetric in entry and exit, as light transport is: `sqrt(A_F / A_exit)`
    /// here and, in `entry_scale`, the factor that makes the flux leaving through the
    /// cells' own areas equal to the flux F lets out (`sum over offsets of E A_F / sum of E
    /// sqrt(A_F A_exit)`, `E` the flux F sends to each offset), about `sqrt(A_F / A_entry)`.
    /// Both limits hold: light leaving its entry cell gets `A_F / A_cell`, and a straight
    /// yarn gets 1.
    pub(crate) exit_scale: Vec<f32>,
}

impl FoldedScatter {
    /// F folded onto `surface` alone, on a kernel of its own.
    #[cfg(any(test, feature = "internals"))]
    pub fn new(f: &ScatterTable, surface: &YarnSurface) -> FoldedScatter {
        FoldedScatter::on_kernel(
            Arc::new(FoldedKernel::new(f, surface, Part::All)),
            f,
            surface,
        )
    }

    /// F of `tables[yarn type]` folded onto every one of `surfaces`, one kernel per type,
    /// period and winding.
    pub fn onto(tables: &[ScatterTable], surfaces: &[YarnSurface]) -> Vec<FoldedScatter> {
        (kernels(tables, surfaces, Part::All)
            .into_iter()
            .zip(surfaces))
        .map(|(kernel, s)| FoldedScatter::on_kernel(kernel, &tables[s.yarn_type], s))
        .collect()
    }

    /// `scatters` (folded by [`onto`](FoldedScatter::onto)) on kernels of F's `part`, their
    /// area factors kept (they are F's whole, as the light it lets out is). The old kernels
    /// are dropped before the new are made, so that one set is held at a time.
    pub fn refold(
        scatters: Vec<FoldedScatter>,
        tables: &[ScatterTable],
        surfaces: &[YarnSurface],
        part: Part,
    ) -> Vec<FoldedScatter> {
        let scales: Vec<_> = (scatters.into_iter())
            .map(|s| (s.entry_scale, s.exit_scale))
            .collect();
        (kernels(tables, surfaces, part).into_iter().zip(scales))
            .map(|(kernel, (entry_scale, exit_scale))| FoldedScatter {
                kernel,
                entry_scale,
                exit_scale,
            })
            .collect()
    }

    /// The area factors of `surface`'s cells on F's `kernel`.
    fn on_kernel(
        kernel: Arc<FoldedKernel>,
        f: &ScatterTable,
        surface: &YarnSurface,
    ) -> FoldedScatter {
        let FoldedKernel {
            n_u, n_v, n_dir, ..
        } = *kernel;
        let cells = n_u * n_v;
        let a_f = f64::from(f.cell_area());
        let exit_scale: Vec<f32> = surface
            .areas
            .iter()
            .map(|&a| {
                if a > 0.0 {
                    (f.cell_area() / a).sqrt()
                } else {
                    0.0
                }
            })
            .collect();
        // Per incident bin, the offsets F sends any light to (F's window along the yarn
        // leaves most of a long yarn's offsets empty) and the flux F lets out.
        let flux = &kernel.flux;
        let reached: Vec<Vec<(usize, [f64; 3])>> = (0..n_dir)
            .map(|inc| {
                (0..cells)
                    .map(|off| (off, flux[inc * cells + off]))
                    .filter(|(_, e)| e.iter().any(|&x| x != 0.0))
                    .collect()
            })
            .collect();
        let kept: Vec<f64> = surface
            .areas
            .iter()
            .zip(&exit_scale)
            .map(|(&a, &s)| f64::from(a) * f64::from(s))
            .collect();
        let mut entry_scale = vec![[1.0f32; 3]; cells * n_dir];
        entry_scale
            .par_chunks_mut(n_dir)
            .enumerate()
            .for_each(|(cell, row)| {
                let (iu, iv) = (cell / n_v, cell % n_v);
                for (inc, scale) in row.iter_mut().enumerate() {
                    let (mut num, mut den) = ([0.0f64; 3], [0.0f64; 3]);
                    for &(off, e) in &reached[inc] {
                        let exit = ((iu + off / n_v) % n_u) * n_v + (iv + off % n_v) % n_v;
                        for c in 0..3 {
                            num[c] += e[c] * a_f;
                            den[c] += e[c] * kept[exit];
                        }
                    }
                    *scale = std::array::from_fn(|c| {
                        if den[c] > 0.0 {
                            (num[c] / den[c]) as f32
                        } else {
                            1.0
                        }
                    });
                }
            });
        FoldedScatter {
            kernel,
            entry_scale,
            exit_scale,
        }
    }

    /// Offsets `(du, dv)` that carry all but a negligible part of F's energy, for L3.
    pub(crate) fn significant(&self) -> &[(usize, usize)] {
        &self.kernel.significant
    }

    /// Offsets `(du, dv)` that F sends any light to, for L2.
    pub(crate) fn reached(&self) -> &[(usize, usize)] {
        &self.kernel.reached
    }

    /// The factor per colour on F's radiance for light entering `cell` over bin `inc`.
    pub(crate) fn entry_scale(&self, cell: usize, inc: usize) -> [f32; 3] {
        self.entry_scale[cell * self.kernel.n_dir + inc]
    }

    pub(crate) fn slice(&self, inc: usize, du: usize, dv: usize) -> &[f32] {
        &self.kernel.data[self.span(inc, du, dv)]
    }

    /// Where [`slice`](FoldedScatter::slice) lies in `data`.
    fn span(&self, inc: usize, du: usize, dv: usize) -> std::ops::Range<usize> {
        let k = &self.kernel;
        let m = k.n_dir * 3;
        let at = ((inc * k.n_u + du) * k.n_v + dv) * m;
        at..at + m
    }
}

/// F's `part` of `tables[yarn type]` folded onto `surfaces`: each one's kernel, one per
/// type, period and winding.
fn kernels(
    tables: &[ScatterTable],
    surfaces: &[YarnSurface],
    part: Part,
) -> Vec<Arc<FoldedKernel>> {
    let mut made: Vec<(KernelKey, Arc<FoldedKernel>)> = Vec::new();
    surfaces
        .iter()
        .map(|s| {
            let key = (s.yarn_type, s.n_u, s.n_v, s.u_along_x);
            match made.iter().find(|(k, _)| *k == key) {
                Some((_, kernel)) => kernel.clone(),
                None => {
                    let kernel = Arc::new(FoldedKernel::new(&tables[s.yarn_type], s, part));
                    made.push((key, kernel.clone()));
                    kernel
                }
            }
        })
        .collect()
}
