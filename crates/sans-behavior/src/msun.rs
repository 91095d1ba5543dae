//! `log`, `cos` and `sincos` of a batch of [`LANES`] values at once, bit for bit the
//! results of `libm`'s (the pinned `libm` 0.2.16, whose functions are FreeBSD's msun
//! `e_log.c`, `s_cos.c`, `s_sincos.c`, `e_rem_pio2.c`, `k_cos.c` and `k_sin.c`): the same
//! operations in the same order on every lane, written as loops over the lanes that
//! the compiler vectorises, with no fused multiply-add (Rust never contracts). A lane
//! outside the ranges written here (for `log`: zero, negative, subnormal, infinite or
//! NaN; for `cos` and `sincos`: beyond `9 pi / 4` or one of `rem_pio2`'s cancellation
//! cases) is handed to `libm` itself. [`atan2_lanes`] (`e_atan2.c` and `s_atan.c`, for
//! the alignment metric) takes four pairs, written directly in AVX2 intrinsics where the
//! CPU has them (found at run time; elsewhere `libm` four times); it is the one function
//! here whose lanes take one of five reductions, chosen lane by lane by blends. Unit
//! tests compare each with `libm` on millions of values and on each range's edges.
//!
//! The method and constants are Sun's, under the notice below.

// ====================================================
// Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
//
// Developed at SunSoft, a Sun Microsystems, Inc. business.
// Permission to use, copy, modify, and distribute this
// software is freely granted, provided that this notice
// is preserved.
// ====================================================

use crate::random::LANES;

mod atan2;

pub use atan2::atan2_lanes;

const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // 6.93147180369123816490e-01
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // 1.90821492927058770002e-10
const LG1: f64 = f64::from_bits(0x3fe5_5555_5555_5593); // 6.666666666666735130e-01
const LG2: f64 = f64::from_bits(0x3fd9_9999_9997_fa04); // 3.999999999940941908e-01
const LG3: f64 = f64::from_bits(0x3fd2_4924_9422_9359); // 2.857142874366239149e-01
const LG4: f64 = f64::from_bits(0x3fcc_71c5_1d8e_78af); // 2.222219843214978396e-01
const LG5: f64 = f64::from_bits(0x3fc7_4664_96cb_03de); // 1.818357216161805012e-01
const LG6: f64 = f64::from_bits(0x3fc3_9a09_d078_c69f); // 1.531383769920937332e-01
const LG7: f64 = f64::from_bits(0x3fc2_f112_df3e_5244); // 1.479819860511658591e-01

const C1: f64 = f64::from_bits(0x3fa5_5555_5555_554c); // 4.16666666666666019037e-02
const C2: f64 = f64::from_bits(0xbf56_c16c_16c1_5177); // -1.38888888888741095749e-03
const C3: f64 = f64::from_bits(0x3efa_01a0_19cb_1590); // 2.48015872894767294178e-05
const C4: f64 = f64::from_bits(0xbe92_7e4f_809c_52ad); // -2.75573143513906633035e-07
const C5: f64 = f64::from_bits(0x3e21_ee9e_bdb4_b1c4); // 2.08757232129817482790e-09
const C6: f64 = f64::from_bits(0xbda8_fae9_be88_38d4); // -1.13596475577881948265e-11

const S1: f64 = f64::from_bits(0xbfc5_5555_5555_5549); // -1.66666666666666324348e-01
const S2: f64 = f64::from_bits(0x3f81_1111_1110_f8a6); // 8.33333333332248946124e-03
const S3: f64 = f64::from_bits(0xbf2a_01a0_19c1_61d5); // -1.98412698298579493134e-04
const S4: f64 = f64::from_bits(0x3ec7_1de3_57b1_fe7d); // 2.75573137070700676789e-06
const S5: f64 = f64::from_bits(0xbe5a_e5e6_8a2b_9ceb); // -2.50507602534068634195e-08
const S6: f64 = f64::from_bits(0x3de5_d93a_5acf_d57c); // 1.58969099521155010221e-10

const PIO2_1: f64 = f64::from_bits(0x3ff9_21fb_5440_0000); // 1.57079632673412561417e+00
const PIO2_1T: f64 = f64::from_bits(0x3dd0_b461_1a62_6331); // 6.07710050650619224932e-11

/// `libm::log` of each lane.
#[must_use]
#[inline(always)]
#[allow(clippy::inline_always, reason = "inlined into the AVX2 build of `normal_lanes`, which compiles it for AVX2")]
pub fn log_lanes(x: [f64; LANES]) -> [f64; LANES] {
    let mut out = [0.0; LANES];
    let mut others = false;
    for l in 0..LANES {
        let ui = x[l].to_bits();
        let hx = (ui >> 32) as u32;
        // Zero, negative, subnormal, infinite or NaN: `libm` below.
        others |= !(0x0010_0000..0x7ff0_0000).contains(&hx);
        // x = 2^k (1 + f), sqrt(2)/2 < 1 + f < sqrt(2).
        let hx = hx.wrapping_add(0x3ff0_0000 - 0x3fe6_a09e);
        let k = ((hx >> 20) as i32) - 0x3ff;
        let hx = (hx & 0x000f_ffff) + 0x3fe6_a09e;
        let xr = f64::from_bits((u64::from(hx) << 32) | (ui & 0xffff_ffff));
        let f = xr - 1.0;
        let hfsq = 0.5 * f * f;
        let s = f / (2.0 + f);
        let z = s * s;
        let w = z * z;
        let t1 = w * (LG2 + w * (LG4 + w * LG6));
        let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
        let r = t2 + t1;
        let dk = f64::from(k);
        let v = s * (hfsq + r) + dk * LN2_LO - hfsq + f + dk * LN2_HI;
        out[l] = if ui == 0x3ff0_0000_0000_0000 { 0.0 } else { v };
    }
    if others {
        for l in (0..LANES).filter(|&l| !(0x0010_0000..0x7ff0_0000).contains(&((x[l].to_bits() >> 32) as u32))) {
            out[l] = libm::log(x[l]);
        }
    }
    out
}

/// Whether `cos` of a value with high word `ix` (sign cleared) is one [`cos_lanes`]
/// leaves to `libm`: beyond `9 pi / 4`, infinite or NaN, or near `pi / 2`, `pi`,
/// `3 pi / 2` or `2 pi`, where `rem_pio2` takes its "medium" path.
fn cos_elsewhere(ix: u32) -> bool {
    ix > 0x401c_463b
        || (ix > 0x3fe9_21fb && ix <= 0x400f_6a7a && (ix & 0xfffff) == 0x921fb)
        || ix == 0x4012_d97c
        || ix == 0x4019_21fb
}

/// `rem_pio2`'s short path for `|x| <= 9 pi / 4`, lane by lane: the quadrant (signed as
/// `x`; 0 within `pi / 4`, where the kernels take `x` itself: the reduction then leaves
/// `y0 = x`, `y1 = 0` exactly) and the reduced `y0`, `y1`.
#[inline(always)]
#[allow(clippy::inline_always, reason = "inlined into the lanes' functions, compiled for AVX2 where they are")]
fn reduce(x: [f64; LANES], ix: [u32; LANES]) -> ([i32; LANES], [f64; LANES], [f64; LANES]) {
    // Each step is one loop over the lanes without a branch, which vectorises.
    let mut m = [0_i32; LANES];
    let mut c1 = [0.0; LANES];
    let mut c1t = [0.0; LANES];
    for l in 0..LANES {
        let k = i32::from(ix[l] > 0x3fe9_21fb)
            + i32::from(ix[l] > 0x4002_d97c)
            + i32::from(ix[l] > 0x400f_6a7a)
            + i32::from(ix[l] > 0x4015_fdbc);
        // x + c is x - (-c), bit for bit: a negative x's reduction is a positive one's.
        let negative = x[l].to_bits() >> 63 != 0;
        let sign = if negative { -1.0 } else { 1.0 };
        m[l] = if negative { -k } else { k };
        c1[l] = sign * (f64::from(k) * PIO2_1);
        c1t[l] = sign * (f64::from(k) * PIO2_1T);
    }
    let mut y0 = [0.0; LANES];
    let mut y1 = [0.0; LANES];
    for l in 0..LANES {
        let z = x[l] - c1[l];
        y0[l] = z - c1t[l];
        y1[l] = (z - y0[l]) - c1t[l];
    }
    (m, y0, y1)
}

/// Each lane's high word, the sign cleared.
#[inline(always)]
#[allow(clippy::inline_always, reason = "inlined into the lanes' functions, compiled for AVX2 where they are")]
fn high_words(x: [f64; LANES]) -> [u32; LANES] {
    std::array::from_fn(|l| (x[l].to_bits() >> 32) as u32 & 0x7fff_ffff)
}

/// `libm::cos` of each lane.
#[must_use]
#[inline(always)]
#[allow(clippy::inline_always, reason = "inlined into the AVX2 build of `normal_lanes`, which compiles it for AVX2")]
pub fn cos_lanes(x: [f64; LANES]) -> [f64; LANES] {
    let ix = high_words(x);
    let (m, y0, y1) = reduce(x, ix);
    let cos: [f64; LANES] = std::array::from_fn(|l| k_cos(y0[l], y1[l]));
    let sin: [f64; LANES] = std::array::from_fn(|l| k_sin(y0[l], y1[l]));
    let mut out = [0.0; LANES];
    for l in 0..LANES {
        // Quadrants 0 to 3: cos, -sin, -cos, sin.
        let q = m[l] & 3;
        let v = if q & 1 == 0 { cos[l] } else { sin[l] };
        let v = if q == 1 || q == 2 { -v } else { v };
        // Below 2^-27 sqrt(2), cos is 1.
        out[l] = if ix[l] < 0x3e46_a09e { 1.0 } else { v };
    }
    if ix.iter().any(|&w| cos_elsewhere(w)) {
        for l in (0..LANES).filter(|&l| cos_elsewhere(ix[l])) {
            out[l] = libm::cos(x[l]);
        }
    }
    out
}

/// `libm::sincos` of each lane, as the sines and the cosines (`wander`'s directions):
/// where the CPU has AVX2 (found at run time) the lane loops four lanes to an
/// instruction, the same operations in the same order.
#[must_use]
#[allow(unsafe_code, reason = "the AVX2 build is called only where the CPU has AVX2")]
pub fn sincos_lanes(x: [f64; LANES]) -> ([f64; LANES], [f64; LANES]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { sincos_lanes_avx2(x) };
    }
    sincos_lanes_portable(x)
}

/// [`sincos_lanes`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sincos_lanes_avx2(x: [f64; LANES]) -> ([f64; LANES], [f64; LANES]) {
    sincos_lanes_portable(x)
}

/// [`sincos_lanes`] for any CPU.
#[inline(always)]
#[allow(clippy::inline_always, reason = "inlined into the AVX2 build of `sincos_lanes`, which compiles it for AVX2")]
fn sincos_lanes_portable(x: [f64; LANES]) -> ([f64; LANES], [f64; LANES]) {
    let ix = high_words(x);
    let (m, y0, y1) = reduce(x, ix);
    let cos: [f64; LANES] = std::array::from_fn(|l| k_cos(y0[l], y1[l]));
    let sin: [f64; LANES] = std::array::from_fn(|l| k_sin(y0[l], y1[l]));
    // Within pi / 4 sincos takes msun's `__sin(x, 0, 0)`.
    let direct: [f64; LANES] = std::array::from_fn(|l| k_sin_direct(x[l]));
    let (mut sines, mut cosines) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        let s = if ix[l] <= 0x3fe9_21fb { direct[l] } else { sin[l] };
        // Quadrants 0 to 3: (s, c), (c, -s), (-s, -c), (-c, s).
        let q = m[l] & 3;
        let (a, b) = if q & 1 == 0 { (s, cos[l]) } else { (cos[l], s) };
        let a = if q >= 2 { -a } else { a };
        let b = if q == 1 || q == 2 { -b } else { b };
        // Below 2^-27 sqrt(2), (x, 1).
        let tiny = ix[l] < 0x3e46_a09e;
        (sines[l], cosines[l]) = if tiny { (x[l], 1.0) } else { (a, b) };
    }
    if ix.iter().any(|&w| cos_elsewhere(w)) {
        for l in (0..LANES).filter(|&l| cos_elsewhere(ix[l])) {
            (sines[l], cosines[l]) = libm::sincos(x[l]);
        }
    }
    (sines, cosines)
}

/// msun's `__cos(x, y)` on `[-pi/4, pi/4]`.
#[inline]
fn k_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// msun's `__sin(x, 0, 0)` on `[-pi/4, pi/4]`.
#[inline]
fn k_sin_direct(x: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x + v * (S1 + z * r)
}

/// msun's `__sin(x, y, 1)` on `[-pi/4, pi/4]`.
#[inline]
fn k_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lane of `f`'s batches equals `one`'s, bit for bit (NaNs as NaNs).
    fn agree(values: &[f64], lanes: fn([f64; LANES]) -> [f64; LANES], one: fn(f64) -> f64) {
        for batch in values.chunks(LANES) {
            let x: [f64; LANES] = std::array::from_fn(|l| batch[l % batch.len()]);
            let got = lanes(x);
            for l in 0..LANES {
                let want = one(x[l]);
                assert!(
                    got[l].to_bits() == want.to_bits() || (got[l].is_nan() && want.is_nan()),
                    "{:e} ({:#018x}): {:e} against libm's {:e}",
                    x[l],
                    x[l].to_bits(),
                    got[l],
                    want
                );
            }
        }
    }

    /// Values on each side of every boundary: `count` ulps below and above each.
    fn around(edges: &[f64], count: u64) -> Vec<f64> {
        let mut v = Vec::new();
        for &e in edges {
            for d in 0..=count {
                v.push(f64::from_bits(e.to_bits().saturating_sub(d)));
                v.push(f64::from_bits(e.to_bits() + d));
            }
        }
        v
    }

    fn uniforms(n: usize) -> Vec<f64> {
        (0..n).map(|i| crate::random::uniforms(5, 99, i, i / 7, 3)[i % 2]).collect()
    }

    #[test]
    #[allow(clippy::excessive_precision, clippy::unreadable_literal, reason = "Sun's decimals, as printed")]
    fn the_constants_are_suns_decimals() {
        let decimals: [(f64, f64); 23] = [
            (LN2_HI, 6.93147180369123816490e-01),
            (LN2_LO, 1.90821492927058770002e-10),
            (LG1, 6.666666666666735130e-01),
            (LG2, 3.999999999940941908e-01),
            (LG3, 2.857142874366239149e-01),
            (LG4, 2.222219843214978396e-01),
            (LG5, 1.818357216161805012e-01),
            (LG6, 1.531383769920937332e-01),
            (LG7, 1.479819860511658591e-01),
            (C1, 4.16666666666666019037e-02),
            (C2, -1.38888888888741095749e-03),
            (C3, 2.48015872894767294178e-05),
            (C4, -2.75573143513906633035e-07),
            (C5, 2.08757232129817482790e-09),
            (C6, -1.13596475577881948265e-11),
            (S1, -1.66666666666666324348e-01),
            (S2, 8.33333333332248946124e-03),
            (S3, -1.98412698298579493134e-04),
            (S4, 2.75573137070700676789e-06),
            (S5, -2.50507602534068634195e-08),
            (S6, 1.58969099521155010221e-10),
            (PIO2_1, 1.57079632673412561417e+00),
            (PIO2_1T, 6.07710050650619224932e-11),
        ];
        for (bits, decimal) in decimals {
            assert_eq!(bits.to_bits(), decimal.to_bits(), "{decimal:e}");
        }
    }

    #[test]
    fn log_is_libms_on_box_mullers_range_and_elsewhere() {
        // Box-Muller's argument 1 - u, and the unit interval's edges.
        let box_muller: Vec<f64> = uniforms(1 << 21).iter().map(|u| 1.0 - u).collect();
        agree(&box_muller, log_lanes, libm::log);
        let high = |w: u64| f64::from_bits(w << 32);
        let mut edges = vec![1.0, 0.5, 2.0, f64::MIN_POSITIVE, f64::MAX, 1.0 - f64::EPSILON, f64::EPSILON];
        edges.extend([0x3fe6_a09e, 0x3ff6_a09e, 0x3fe6_a09f].map(high));
        let mut values = around(&edges, 40);
        values.extend([0.0, -0.0, -1.0, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 1e-310, 5e-324]);
        values.extend((0..4000).map(|i| 1e-300 * 1.37_f64.powi(i % 2000) * if i < 2000 { 1.0 } else { 3.1 }));
        agree(&values, log_lanes, libm::log);
    }

    #[test]
    fn cos_is_libms_on_box_mullers_range_and_elsewhere() {
        // Box-Muller's argument 2 pi u.
        let box_muller: Vec<f64> = uniforms(1 << 21).iter().map(|u| std::f64::consts::TAU * u).collect();
        agree(&box_muller, cos_lanes, libm::cos);
        agree(&trig_edges(), cos_lanes, libm::cos);
    }

    /// Each branch's edge of cos and sincos, in the high word and in the value, 40 ulps
    /// either side, both signs, and values beyond.
    fn trig_edges() -> Vec<f64> {
        use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};
        let high = |w: u64| f64::from_bits(w << 32);
        let words = [
            0x3e46_a09e,
            0x3fe9_21fb,
            0x3fe9_21fc,
            0x4002_d97c,
            0x4002_d97d,
            0x400f_6a7a,
            0x400f_6a7b,
            0x4015_fdbc,
            0x4015_fdbd,
            0x401c_463b,
            0x401c_463c,
            0x3ff9_21fb,
            0x4009_21fb,
            0x4012_d97c,
            0x4019_21fb,
        ];
        let mut edges: Vec<f64> = words.iter().map(|&w| high(w)).collect();
        edges.extend(words.iter().map(|&w| f64::from_bits((w << 32) | 0xffff_ffff)));
        edges.extend([FRAC_PI_4, FRAC_PI_2, 3.0 * FRAC_PI_4, PI, 1.25 * PI, 1.5 * PI, 1.75 * PI, TAU, 2.25 * PI]);
        let mut values = around(&edges, 40);
        values.extend(values.clone().iter().map(|v| -v));
        values.extend([0.0, -0.0, 1e-300, 1e-9, 1e9, f64::INFINITY, f64::NAN, 5e-324]);
        values.extend((0..20_000).map(|i| -8.0 + 16.0 * f64::from(i) / 20_000.0));
        values
    }

    /// Every lane of `sincos_lanes` (AVX2 where the CPU has it, and the portable build)
    /// is `libm::sincos`'s, bit for bit: wander's angles `2 pi u` and every edge.
    #[test]
    fn sincos_is_libms_on_wanders_range_and_elsewhere() {
        let mut values: Vec<f64> = uniforms(1 << 21).iter().map(|u| std::f64::consts::TAU * u).collect();
        values.extend(trig_edges());
        for batch in values.chunks(LANES) {
            let x: [f64; LANES] = std::array::from_fn(|l| batch[l % batch.len()]);
            for (s, c) in [sincos_lanes(x), sincos_lanes_portable(x)] {
                for l in 0..LANES {
                    let (ws, wc) = libm::sincos(x[l]);
                    let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
                    assert!(
                        same(s[l], ws) && same(c[l], wc),
                        "sincos({:e}): ({:e}, {:e}), libm ({ws:e}, {wc:e})",
                        x[l],
                        s[l],
                        c[l]
                    );
                }
            }
        }
    }
}
