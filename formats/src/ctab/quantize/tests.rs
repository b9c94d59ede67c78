use super::*;

/// Synthetic coefficients as an SVD would give: magnitude ~ 1/(k+1)^2, smooth in space.
fn synthetic(entries: usize, rank: usize) -> (Vec<f32>, Vec<f32>) {
    let n_light = 81;
    let mut coef = Vec::with_capacity(entries * rank * 3);
    for e in 0..entries {
        let t = e as f32 * 0.037;
        for k in 0..rank {
            for c in 0..3 {
                let m = 1.0 / ((k + 1) * (k + 1)) as f32;
                let smooth = if k == 0 {
                    2.0 + (t + c as f32).sin()
                } else {
                    (t * (k as f32 * 0.7 + 1.0) + c as f32 * 0.5 + k as f32).sin()
                };
                coef.push(m * smooth * (1.0 + 0.2 * c as f32));
            }
        }
    }
    // Orthonormal cosine basis over the light bins, positive first row.
    let basis = (0..rank)
        .flat_map(|k| {
            (0..n_light).map(move |l| {
                let x = (l as f32 + 0.5) / n_light as f32;
                let n = if k == 0 { 1.0 } else { 2f32.sqrt() };
                n * (std::f32::consts::PI * k as f32 * x).cos() / (n_light as f32).sqrt()
            })
        })
        .collect();
    (coef, basis)
}

#[test]
fn f32_is_exact() {
    let (coef, _) = synthetic(50, 4);
    assert_eq!(dequantize(&quantize(&coef, 4, Encoding::F32)), coef);
}

#[test]
fn block8_meets_the_error_and_size_targets() {
    for rank in [4, 16, 64] {
        let (coef, basis) = synthetic(400, rank);
        let q = quantize(&coef, rank, Encoding::Block8);
        let err = value_error(&coef, &dequantize(&q), &basis, rank);
        let ratio = (coef.len() * 4) as f64 / q.stored_bytes() as f64;
        assert!(
            err.rms_rel <= 0.01 && err.max_rel <= 0.02,
            "rank {rank}: {err:?}"
        );
        // Codes are 1 byte against 4, less the 2-byte block scale per K * 3 codes.
        let min_ratio = 0.99 * 4.0 * (rank * 3) as f64 / (rank * 3 + 2) as f64;
        assert!(ratio >= min_ratio, "rank {rank}: {ratio}");
        let q16 = quantize(&coef, rank, Encoding::Block16);
        let err16 = value_error(&coef, &dequantize(&q16), &basis, rank);
        assert!(
            err16.rms_rel <= 1e-4 && err16.max_rel <= 2e-4,
            "rank {rank}: {err16:?}"
        );
    }
}

/// The size ratio against f32 and the value error of `q`.
fn figures(coef: &[f32], basis: &[f32], rank: usize, q: &QuantizedArray) -> (f64, ValueError) {
    let ratio = (coef.len() * 4) as f64 / q.stored_bytes() as f64;
    (ratio, value_error(coef, &dequantize(q), basis, rank))
}

#[test]
fn mixed_meets_the_error_and_size_targets() {
    for (rank, min_ratio) in [(4, 4.5), (16, 7.0), (64, 10.0)] {
        let (coef, basis) = synthetic(400, rank);
        let col = column_scales(&[&coef], rank);
        let widths = bit_widths(&[&coef], rank, &col, &basis, MIXED_RMS_BUDGET);
        let q = quantize_mixed(&coef, rank, &col, &widths);
        let (ratio, err) = figures(&coef, &basis, rank, &q);
        // The budget is an estimate from the coefficients: allow a little over it.
        assert!(err.rms_rel <= 0.0075, "rank {rank}: {err:?} {widths:?}");
        assert!(err.max_rel <= 0.1, "rank {rank}: {err:?}");
        assert!(ratio >= min_ratio, "rank {rank}: {ratio} {widths:?}");
        assert_eq!(widths[0], 8, "the leading rank keeps 8 bits");
        // Without a basis (assumed orthonormal) the choice is close: this one is.
        let q2 = quantize(&coef, rank, Encoding::Mixed);
        let (ratio2, err2) = figures(&coef, &basis, rank, &q2);
        assert!(
            err2.rms_rel <= 0.01 && ratio2 >= min_ratio,
            "{err2:?} {ratio2}"
        );
    }
}

#[test]
fn mixed_codes_are_within_half_a_step() {
    let rank = 16;
    let (coef, _) = synthetic(100, rank);
    let col = column_scales(&[&coef], rank);
    let widths = [8, 8, 6, 6, 4, 4, 4, 2, 2, 2, 2, 2, 4, 8, 2, 6];
    let q = quantize_mixed(&coef, rank, &col, &widths);
    assert_eq!(q.bit_widths, widths);
    let back = dequantize(&q);
    assert_eq!(back.len(), coef.len());
    for (i, (&x, &y)) in coef.iter().zip(&back).enumerate() {
        let (b, k) = (i / (rank * 3), (i % (rank * 3)) / 3);
        let step = q.block_scale[b].to_f32() / width_max_code(widths[k]) * col[k];
        assert!(
            (x - y).abs() <= 0.5001 * step,
            "value {i}: {x} vs {y}, step {step}"
        );
    }
    // A width outside the set is stored as 8 bits.
    let q = quantize_mixed(&coef, rank, &col, &[3; 16]);
    assert_eq!(q.bit_widths, vec![8; 16]);
}

/// Ranks of equal magnitude leave no room for narrower codes: the choice falls back to
/// (nearly) 8 bits everywhere and the error stays that of block8, not worse.
#[test]
fn mixed_with_ranks_of_equal_magnitude_falls_back_to_8_bits() {
    let rank = 16;
    let (mut coef, basis) = synthetic(400, rank);
    for (i, x) in coef.iter_mut().enumerate() {
        let k = (i % (rank * 3)) / 3;
        *x *= ((k + 1) * (k + 1)) as f32;
    }
    let col = column_scales(&[&coef], rank);
    let widths = bit_widths(&[&coef], rank, &col, &basis, MIXED_RMS_BUDGET);
    let (r8, e8) = figures(
        &coef,
        &basis,
        rank,
        &quantize(&coef, rank, Encoding::Block8),
    );
    let q = quantize_mixed(&coef, rank, &col, &widths);
    let (ratio, err) = figures(&coef, &basis, rank, &q);
    let eights = widths.iter().filter(|&&w| w == 8).count();
    assert!(eights >= rank * 3 / 4, "{widths:?}");
    assert!(
        err.rms_rel <= MIXED_RMS_BUDGET * 1.05,
        "{err:?} vs block8 {e8:?}"
    );
    assert!(ratio >= r8 * 0.99, "{ratio} vs {r8}");
    // A budget below what 8 bits reach keeps every rank at 8 bits: block8's error.
    let tight = bit_widths(&[&coef], rank, &col, &basis, e8.rms_rel * 0.5);
    assert_eq!(tight, vec![8; rank]);
    let (_, et) = figures(
        &coef,
        &basis,
        rank,
        &quantize_mixed(&coef, rank, &col, &tight),
    );
    assert!(
        (et.rms_rel - e8.rms_rel).abs() <= 1e-6 * e8.rms_rel,
        "{et:?} {e8:?}"
    );
    // All zeros: any width is exact, so the narrowest is chosen.
    let zeros = vec![0f32; rank * 3 * 10];
    assert_eq!(
        bit_widths(&[&zeros], rank, &col, &basis, MIXED_RMS_BUDGET),
        vec![2; rank]
    );
}

#[test]
fn column_scaling_beats_one_scale_per_block() {
    let rank = 32;
    let (coef, basis) = synthetic(400, rank);
    let scaled = quantize(&coef, rank, Encoding::Block8);
    let flat = quantize_with(&coef, rank, Encoding::Block8, &vec![1.0; rank]);
    let e_scaled = value_error(&coef, &dequantize(&scaled), &basis, rank);
    let e_flat = value_error(&coef, &dequantize(&flat), &basis, rank);
    assert!(
        e_scaled.rms_rel * 2.0 < e_flat.rms_rel,
        "{e_scaled:?} vs {e_flat:?}"
    );
}

#[test]
fn codes_stay_in_range_and_zeros_stay_zero() {
    let v = [0.0, 0.0, 0.0, 1e-30, -5e4, 7.0];
    let q = quantize(&v, 1, Encoding::Block8);
    let d = dequantize(&q);
    assert_eq!(&d[..3], &[0.0, 0.0, 0.0]);
    assert!((d[4] + 5e4).abs() < 5e4 / 100.0);
}

#[test]
#[ignore = "prints the figures quoted in formats/docs/ctab.md"]
fn report_figures() {
    for rank in [4, 16, 64] {
        let (coef, basis) = synthetic(2000, rank);
        let col = column_scales(&[&coef], rank);
        let widths = bit_widths(&[&coef], rank, &col, &basis, MIXED_RMS_BUDGET);
        println!("K={rank} mixed widths {widths:?}");
        for enc in [Encoding::Block8, Encoding::Block16, Encoding::Mixed] {
            let q = quantize(&coef, rank, enc);
            let flat = quantize_with(&coef, rank, enc, &vec![1.0; rank]);
            let e = value_error(&coef, &dequantize(&q), &basis, rank);
            let ef = value_error(&coef, &dequantize(&flat), &basis, rank);
            let ratio = (coef.len() * 4) as f64 / q.stored_bytes() as f64;
            println!(
                "K={rank} {enc:?}: rms {:.3e} max {:.3e} | one-scale rms {:.3e} max {:.3e} | {ratio:.2}x",
                e.rms_rel, e.max_rel, ef.rms_rel, ef.max_rel
            );
        }
    }
}
