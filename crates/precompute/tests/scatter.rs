//! F by photon tracing: energy conservation, unscattered transmission, reciprocity,
//! determinism.

use cloth_formats::ctab::DirGrid;
use cloth_optics::{Medium, Phase, projected_solid_angle, sample_in_bin};
use cloth_precompute::{ScatterSettings, ScatterTable};

const GRID: DirGrid = DirGrid::new(6, 12);

fn settings(photons: u32) -> ScatterSettings {
    ScatterSettings {
        n_u: 8,
        dv: 0.05,
        half_v: 40,
        photons,
        splits: 4,
        seed: 7,
        single_apart: false,
    }
}

fn medium(albedo: f32, g: f32) -> Medium {
    Medium {
        radius: 0.25,
        tau: 8.0,
        albedo: [albedo, albedo * 0.5, 0.0],
        phase: Phase { g },
    }
}

/// With albedo 1 everything that enters leaves, scattered (in F) or uncollided (recorded
/// apart): together 1 within Monte Carlo noise (stated: 1%); what the table stores plus what
/// fell outside its window is the scattered flux.
#[test]
fn albedo_one_loses_nothing() {
    for g in [0.0, 0.6] {
        let f = ScatterTable::compute(&medium(1.0, g), GRID, &settings(4000));
        for inc in 0..GRID.len() {
            let exit = f.exit_fraction[inc][0] + f.transmitted_fraction[inc][0];
            assert!((exit - 1.0).abs() < 0.01, "g={g} inc {inc}: exit {exit}");
            let stored = f.stored_flux(inc)[0] + f.lost_fraction[inc][0];
            let scattered = f.exit_fraction[inc][0];
            assert!(
                (stored - scattered).abs() < 1e-3,
                "inc {inc}: stored {stored} vs scattered {scattered}"
            );
            // Channel 1 has albedo 0.5, channel 2 albedo 0: less comes out, and nothing
            // scattered at all.
            assert!(f.exit_fraction[inc][1] < scattered);
            assert_eq!(
                f.exit_fraction[inc][2], 0.0,
                "albedo 0 scatters nothing out"
            );
        }
    }
}

/// Mean over the entry cell and the incidence bin of exp(-tau * chord): the exact flux that
/// leaves unscattered, by quadrature.
fn unscattered(m: &Medium, s: &ScatterSettings, inc: usize) -> f64 {
    let n = 64;
    let mut sum = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let psi = std::f32::consts::TAU / s.n_u as f32 * ((i as f32 + 0.5) / n as f32 - 0.5);
            let local = sample_in_bin(
                &GRID,
                inc,
                (j as f32 + 0.5) / n as f32,
                ((i * 7 + j * 3) % n) as f32 / n as f32,
            );
            // Direction through the cylinder in its cross-section: only the angle to the
            // normal in the xz-plane and the axial component matter; the chord from a surface
            // point along -l has length 2 R cos(a) / sqrt(1 - l_y^2), a the in-plane angle.
            let _ = psi;
            let ly = local.y;
            let in_plane = (1.0 - ly * ly).max(1e-12).sqrt();
            let cos_a = local.z / in_plane;
            let len = 2.0 * m.radius * cos_a / in_plane;
            sum += (-(m.tau * len) as f64).exp();
        }
    }
    sum / (n * n) as f64
}

/// With albedo 0 only unscattered transmission leaves: exactly the quadrature of
/// exp(-tau chord), and F holds nothing.
#[test]
fn albedo_zero_keeps_only_unscattered_transmission() {
    let m = medium(0.0, 0.0);
    let s = settings(20000);
    let f = ScatterTable::compute(&m, GRID, &s);
    for inc in 0..GRID.len() {
        let want = unscattered(&m, &s, inc);
        let got = f.transmitted_fraction[inc][0] as f64;
        assert_eq!(f.exit_fraction[inc][0], 0.0);
        assert!(
            (got - want).abs() < 0.01 + 0.03 * want,
            "inc {inc}: {got} vs exact {want}"
        );
    }
}

/// F is a BSSRDF of a reciprocal medium: F(i, d, o) = F(o, -d, i). Single bins are noisy,
/// so the test is statistical: ring sums (over `dv`, for each `du`) of the pair and of its
/// reversal must differ no more than the same ring does between two independent seeds (RMS
/// within 25%), with no systematic sign (mean signed difference below 0.5%).
#[test]
fn reciprocal_within_noise() {
    let m = medium(0.9, 0.0);
    let table = |seed| {
        let s = ScatterSettings {
            n_u: 8,
            dv: 0.05,
            half_v: 12,
            photons: 10000,
            splits: 8,
            seed,
            single_apart: false,
        };
        ScatterTable::compute(&m, GRID, &s)
    };
    let (f, g) = (table(3), table(4));
    let ring = |t: &ScatterTable, i: usize, du: usize, o: usize| -> f32 {
        (0..t.n_v).map(|dv| t.exits(i, du, dv)[o * 3]).sum()
    };
    let (mut recip, mut noise, mut signed, mut n) = (0.0f64, 0.0f64, 0.0f64, 0);
    for i in 0..GRID.len() {
        for o in 0..GRID.len() {
            for du in 0..8 {
                let a = ring(&f, i, du, o);
                let b = ring(&f, o, (8 - du) % 8, i);
                let a2 = ring(&g, i, du, o);
                let scale = a.max(b);
                let flux = scale
                    * f.cell_area()
                    * projected_solid_angle(&GRID, o)
                    * projected_solid_angle(&GRID, i);
                if flux < 1e-5 {
                    continue;
                }
                let d = ((a - b) / scale) as f64;
                recip += d * d;
                signed += d;
                noise += (((a - a2) / scale) as f64).powi(2);
                n += 1;
            }
        }
    }
    assert!(n > 5000, "only {n} rings compared");
    let (recip, noise, signed) = (
        (recip / n as f64).sqrt(),
        (noise / n as f64).sqrt(),
        signed / n as f64,
    );
    assert!(
        recip < 1.25 * noise,
        "reciprocity RMS {recip:.4} vs seed-to-seed noise {noise:.4}"
    );
    assert!(
        signed.abs() < 5e-3,
        "systematic asymmetry: mean signed difference {signed:.4}"
    );
}

/// The same table, bit for bit, for one thread and for two.
#[test]
fn deterministic_across_thread_counts() {
    let m = medium(0.8, 0.3);
    let s = settings(500);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| ScatterTable::compute(&m, GRID, &s))
    };
    let (a, b) = (run(1), run(2));
    for inc in 0..GRID.len() {
        assert_eq!(a.incident(inc), b.incident(inc));
    }
}

/// On a cylinder much thicker than the mean free path, F is the half-space's: the radiance
/// leaving near the normal per unit flux entering near the normal is the classic
/// `albedo / (4 pi) H(mu0) H(mu) / (mu0 + mu)` of isotropic scattering (Chandrasekhar's H
/// function, here at mu = mu0 = 1: 1.1268 for albedo 0.3, 1.8501 for 0.9), with all orders of
/// scattering. Stated tolerance 6%: the Monte Carlo noise of one 15-degree bin pair (seeds 3,
/// 5 and 11 gave -3.4%, +4.9%, -2.3% at albedo 0.3 and within 1% at 0.9).
#[test]
fn thick_cylinder_reflects_like_a_half_space() {
    let grid = DirGrid::new(6, 12);
    for (albedo, expected) in [(0.3f32, 0.01516f64), (0.9, 0.12257)] {
        let m = Medium {
            radius: 20.0,
            tau: 20.0,
            albedo: [albedo; 3],
            phase: Phase { g: 0.0 },
        };
        let s = ScatterSettings {
            n_u: 64,
            dv: 2.0,
            half_v: 2,
            photons: 8000,
            splits: 4,
            seed: 3,
            single_apart: false,
        };
        let f = ScatterTable::compute(&m, grid, &s);
        // Mean over the incidence and exit bins of the first ring (theta < 15 degrees) of
        // the radiance summed over exit cells, per unit entering flux per unit area.
        let n_phi = grid.n_phi as usize;
        let mut sum = 0.0f64;
        for inc in 0..n_phi {
            for du in 0..f.n_u {
                for dv in 0..f.n_v {
                    let e = f.exits(inc, du, dv);
                    sum += (0..n_phi).map(|x| e[x * 3] as f64).sum::<f64>();
                }
            }
        }
        let got = sum * f.cell_area() as f64 / (n_phi * n_phi) as f64;
        assert!(
            (got / expected - 1.0).abs() < 0.06,
            "albedo {albedo}: F gives {got:.5}, the half-space {expected:.5}"
        );
    }
}

/// The once-scattered part kept apart leaves F as it was, bit for bit; it is F's first
/// order: in proportion to the albedo (channel 1 has half of channel 0's), while
/// the rest, two orders and more, has at most its square (a quarter), within the f16 that F
/// is held in (2^-11 of each value).
#[test]
fn the_first_order_kept_apart_is_fs_part_linear_in_the_albedo() {
    let m = medium(0.8, 0.0);
    let table = |single_apart| {
        let s = ScatterSettings {
            single_apart,
            ..settings(2000)
        };
        ScatterTable::compute(&m, GRID, &s)
    };
    let (plain, apart) = (table(false), table(true));
    assert!(!plain.has_single() && apart.has_single());
    let mut once_total = 0.0f64;
    for inc in (0..GRID.len()).step_by(7) {
        for du in 0..plain.n_u {
            for dv in 0..plain.n_v {
                let (all, a) = (plain.exits(inc, du, dv), apart.exits(inc, du, dv));
                assert!(
                    all.iter()
                        .zip(a.iter())
                        .all(|(x, y)| x.to_bits() == y.to_bits())
                );
                for (all, once) in all.chunks(3).zip(apart.exits_single(inc, du, dv).chunks(3)) {
                    once_total += f64::from(once[0]);
                    assert!(once[0] <= all[0] * (1.0 + 1e-3), "once {once:?} of {all:?}");
                    assert!((once[1] - 0.5 * once[0]).abs() <= 1e-3 * once[0] + 1e-9);
                    let rest = [all[0] - once[0], all[1] - once[1]];
                    assert!(
                        rest[1] <= 0.25 * rest[0] + 2e-3 * all[0],
                        "{all:?} {once:?}"
                    );
                }
            }
        }
    }
    assert!(once_total > 0.0, "nothing scattered once");
}
