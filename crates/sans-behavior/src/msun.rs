//! `log` and `cos` of a batch of [`LANES`] values at once, bit for bit the results of
//! `libm`'s `log` and `cos` (the pinned `libm` 0.2.16, whose functions are FreeBSD's
//! msun `e_log.c`, `s_cos.c`, `e_rem_pio2.c`, `k_cos.c` and `k_sin.c`): the same
//! operations in the same order on every lane, written as loops over the lanes that
//! the compiler vectorises, with no fused multiply-add (Rust never contracts). A lane
//! outside the ranges written here (for `log`: zero, negative, subnormal, infinite or
//! NaN; for `cos`: beyond `9 pi / 4` or one of `rem_pio2`'s cancellation cases) is
//! handed to `libm` itself. Unit tests compare both with `libm` on millions of values
//! and on each range's edges.
//!
//! The method and constants are Sun's, under this notice:
//!
//! ====================================================
//! Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
//!
//! Developed at SunSoft, a Sun Microsystems, Inc. business.
//! Permission to use, copy, modify, and distribute this
//! software is freely granted, provided that this notice
//! is preserved.
//! ====================================================

use crate::random::LANES;

const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01; // 3fe62e42 fee00000
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10; // 3dea39ef 35793c76
const LG1: f64 = 6.666_666_666_666_735_130e-01; // 3FE55555 55555593
const LG2: f64 = 3.999_999_999_940_941_908e-01; // 3FD99999 9997FA04
const LG3: f64 = 2.857_142_874_366_239_149e-01; // 3FD24924 94229359
const LG4: f64 = 2.222_219_843_214_978_396e-01; // 3FCC71C5 1D8E78AF
const LG5: f64 = 1.818_357_216_161_805_012e-01; // 3FC74664 96CB03DE
const LG6: f64 = 1.531_383_769_920_937_332e-01; // 3FC39A09 D078C69F
const LG7: f64 = 1.479_819_860_511_658_591e-01; // 3FC2F112 DF3E5244

const C1: f64 = 4.166_666_666_666_660_190_37e-02; // 0x3FA55555, 0x5555554C
const C2: f64 = -1.388_888_888_887_410_957_49e-03; // 0xBF56C16C, 0x16C15177
const C3: f64 = 2.480_158_728_947_672_941_78e-05; // 0x3EFA01A0, 0x19CB1590
const C4: f64 = -2.755_731_435_139_066_330_35e-07; // 0xBE927E4F, 0x809C52AD
const C5: f64 = 2.087_572_321_298_174_827_90e-09; // 0x3E21EE9E, 0xBDB4B1C4
const C6: f64 = -1.135_964_755_778_819_482_65e-11; // 0xBDA8FAE9, 0xBE8838D4

const S1: f64 = -1.666_666_666_666_663_243_48e-01; // 0xBFC55555, 0x55555549
const S2: f64 = 8.333_333_333_322_489_461_24e-03; // 0x3F811111, 0x1110F8A6
const S3: f64 = -1.984_126_982_985_794_931_34e-04; // 0xBF2A01A0, 0x19C161D5
const S4: f64 = 2.755_731_370_707_006_767_89e-06; // 0x3EC71DE3, 0x57B1FE7D
const S5: f64 = -2.505_076_025_340_686_341_95e-08; // 0xBE5AE5E6, 0x8A2B9CEB
const S6: f64 = 1.589_690_995_211_550_102_21e-10; // 0x3DE5D93A, 0x5ACFD57C

const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00; // 0x3FF921FB, 0x54400000
const PIO2_1T: f64 = 6.077_100_506_506_192_249_32e-11; // 0x3DD0B461, 0x1A626331

/// `libm::log` of each lane.
#[must_use]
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

/// `libm::cos` of each lane.
#[must_use]
pub fn cos_lanes(x: [f64; LANES]) -> [f64; LANES] {
    // Each step is one loop over the lanes without a branch, which vectorises.
    let ix: [u32; LANES] = std::array::from_fn(|l| (x[l].to_bits() >> 32) as u32 & 0x7fff_ffff);
    // rem_pio2's quadrant for |x| <= 9 pi / 4 (0 within pi / 4, where cos takes x
    // itself: the reduction below then leaves y0 = x, y1 = 0 exactly), signed as x.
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
    fn the_constants_are_suns_bits() {
        let bits = [
            (LN2_HI, 0x3fe6_2e42_fee0_0000_u64),
            (LN2_LO, 0x3dea_39ef_3579_3c76),
            (LG1, 0x3FE5_5555_5555_5593),
            (LG2, 0x3FD9_9999_9997_FA04),
            (LG3, 0x3FD2_4924_9422_9359),
            (LG4, 0x3FCC_71C5_1D8E_78AF),
            (LG5, 0x3FC7_4664_96CB_03DE),
            (LG6, 0x3FC3_9A09_D078_C69F),
            (LG7, 0x3FC2_F112_DF3E_5244),
            (C1, 0x3FA5_5555_5555_554C),
            (C2, 0xBF56_C16C_16C1_5177),
            (C3, 0x3EFA_01A0_19CB_1590),
            (C4, 0xBE92_7E4F_809C_52AD),
            (C5, 0x3E21_EE9E_BDB4_B1C4),
            (C6, 0xBDA8_FAE9_BE88_38D4),
            (S1, 0xBFC5_5555_5555_5549),
            (S2, 0x3F81_1111_1110_F8A6),
            (S3, 0xBF2A_01A0_19C1_61D5),
            (S4, 0x3EC7_1DE3_57B1_FE7D),
            (S5, 0xBE5A_E5E6_8A2B_9CEB),
            (S6, 0x3DE5_D93A_5ACF_D57C),
            (PIO2_1, 0x3FF9_21FB_5440_0000),
            (PIO2_1T, 0x3DD0_B461_1A62_6331),
        ];
        for (value, expected) in bits {
            assert_eq!(value.to_bits(), expected, "{value:e}");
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
        // Each branch's edge, in the high word and in the value, and its cancellation cases.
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
        use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};
        edges.extend([FRAC_PI_4, FRAC_PI_2, 3.0 * FRAC_PI_4, PI, 1.25 * PI, 1.5 * PI, 1.75 * PI, TAU, 2.25 * PI]);
        let mut values = around(&edges, 40);
        values.extend(values.clone().iter().map(|v| -v));
        values.extend([0.0, -0.0, 1e-300, 1e9, f64::INFINITY, f64::NAN, 5e-324]);
        values.extend((0..20_000).map(|i| -8.0 + 16.0 * f64::from(i) / 20_000.0));
        agree(&values, cos_lanes, libm::cos);
    }
}
