//! `libm::atan2` of four pairs at once, bit for bit (the alignment metric's angles):
//! where the CPU has AVX2 (found at run time), the lanes that take `atan2`'s main path (`atan(|y / x|)`, then the
//! quadrant) run libm's own operations in one register each, in libm's order and
//! without fused multiply-adds, so each lane rounds as the scalar function does; a lane
//! that takes one of its special cases (a zero, an infinity, a NaN, `x = 1`, a ratio
//! below 2^-27 or past about 2^64) is the scalar function's. Elsewhere, the scalar
//! function four times. The alignment metric takes an angle a robot a sample: four at a time,
//! the observe stage of W2 at 10^4 robots takes 4.4-5.7 ms where it took 8.3-10.1 ms
//! (`sans run benches/scenarios/w2_10000.toml --record none --threads 1 --profile`,
//! BENCHMARKS.md).

/// libm's constants for `atan` (`s_atan.c` and `e_atan2.c`), written as libm writes them.
#[allow(
    clippy::excessive_precision,
    clippy::unreadable_literal,
    clippy::approx_constant,
    reason = "libm's constants, written as libm writes them"
)]
mod constants {
    /// `atan` of 0.5, 1, 1.5 and infinity, each as a high part and a low part (libm's, from
    /// FreeBSD's msun).
    pub(super) const ATANHI: [f64; 4] = [
        4.63647609000806093515e-01,
        7.85398163397448278999e-01,
        9.82793723247329054082e-01,
        1.57079632679489655800e+00,
    ];
    pub(super) const ATANLO: [f64; 4] = [
        2.26987774529616870924e-17,
        3.06161699786838301793e-17,
        1.39033110312309984516e-17,
        6.12323399573676603587e-17,
    ];

    /// The odd and even terms of `atan`'s polynomial (libm's).
    pub(super) const AT: [f64; 11] = [
        3.33333333333329318027e-01,
        -1.99999999998764832476e-01,
        1.42857142725034663711e-01,
        -1.11111104054623557880e-01,
        9.09088713343650656196e-02,
        -7.69187620504482999495e-02,
        6.66107313738753120669e-02,
        -5.83357013379057348645e-02,
        4.97687799461593236017e-02,
        -3.65315727442169155270e-02,
        1.62858201153657823623e-02,
    ];

    pub(super) const PI: f64 = 3.1415926535897931160E+00;
    pub(super) const PI_LO: f64 = 1.2246467991473531772E-16;
}

use constants::{AT, ATANHI, ATANLO, PI, PI_LO};

/// `[libm::atan2(y[l], x[l]); 4]`, bit for bit.
#[must_use]
#[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
pub fn atan2_lanes(y: [f64; 4], x: [f64; 4]) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2::atan2_lanes(y, x) };
    }
    std::array::from_fn(|l| libm::atan2(y[l], x[l]))
}

/// Whether `atan2(y, x)` takes its main path with `x != 1`: both finite and not zero,
/// and `|y / x|` within about 2^-64 to 2^64 (libm's tests on the high words).
fn main_path(y: f64, x: f64) -> bool {
    let (ix, lx) = ((x.to_bits() >> 32) as u32, x.to_bits() as u32);
    let (iy, ly) = ((y.to_bits() >> 32) as u32, y.to_bits() as u32);
    let one = (ix.wrapping_sub(0x3ff0_0000) | lx) == 0;
    let (ix, iy) = (ix & 0x7fff_ffff, iy & 0x7fff_ffff);
    !one && (iy | ly) != 0
        && (ix | lx) != 0
        && ix < 0x7ff0_0000
        && iy < 0x7ff0_0000
        && ix.wrapping_add(64 << 20) >= iy
        && iy.wrapping_add(64 << 20) >= ix
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code, reason = "AVX2 intrinsics on values in registers")]
mod avx2 {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_andnot_pd, _mm256_blendv_pd, _mm256_castpd_si256, _mm256_castsi256_pd,
        _mm256_cmpgt_epi64, _mm256_div_pd, _mm256_loadu_pd, _mm256_movemask_pd, _mm256_mul_pd, _mm256_or_pd,
        _mm256_set1_epi64x, _mm256_set1_pd, _mm256_srli_epi64, _mm256_storeu_pd, _mm256_sub_pd, _mm256_xor_pd,
    };

    use super::{AT, ATANHI, ATANLO, PI, PI_LO, main_path};

    /// [`super::atan2_lanes`] in AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) fn atan2_lanes(y: [f64; 4], x: [f64; 4]) -> [f64; 4] {
        let special = std::array::from_fn::<bool, 4, _>(|l| !main_path(y[l], x[l]));
        // SAFETY (of the loads and stores): each is of four f64, the arrays' own.
        let (vy, vx) = unsafe { (_mm256_loadu_pd(y.as_ptr()), _mm256_loadu_pd(x.as_ptr())) };
        let c = _mm256_set1_pd;
        let sign = c(-0.0);
        // `t = |y / x|`, and its high word (t >= 0: a positive 64-bit integer).
        let t = _mm256_andnot_pd(sign, _mm256_div_pd(vy, vx));
        let high = _mm256_srli_epi64::<32>(_mm256_castpd_si256(t));
        let below = |bound: i64| _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_set1_epi64x(bound), high));
        // atan's ranges: |t| < 7/16 (t itself), < 11/16, < 19/16, < 39/16, past it.
        let (r0, r1, r2, r3) = (below(0x3fdc_0000), below(0x3fe6_0000), below(0x3ff3_0000), below(0x4003_8000));
        let (one, two, half3) = (c(1.0), c(2.0), c(1.5));
        // Each range's reduction `num / den`, as atan writes it.
        let mut num = c(-1.0);
        let mut den = t;
        num = _mm256_blendv_pd(num, _mm256_sub_pd(t, half3), r3);
        den = _mm256_blendv_pd(den, _mm256_add_pd(one, _mm256_mul_pd(half3, t)), r3);
        num = _mm256_blendv_pd(num, _mm256_sub_pd(t, one), r2);
        den = _mm256_blendv_pd(den, _mm256_add_pd(t, one), r2);
        num = _mm256_blendv_pd(num, _mm256_sub_pd(_mm256_mul_pd(two, t), one), r1);
        den = _mm256_blendv_pd(den, _mm256_add_pd(two, t), r1);
        let v = _mm256_blendv_pd(_mm256_div_pd(num, den), t, r0);
        let z = _mm256_mul_pd(v, v);
        let w = _mm256_mul_pd(z, z);
        let (add, mul) = (|a: __m256d, b| _mm256_add_pd(a, b), |a: __m256d, b| _mm256_mul_pd(a, b));
        let odd = add(c(AT[6]), mul(w, add(c(AT[8]), mul(w, c(AT[10])))));
        let s1 = mul(z, add(c(AT[0]), mul(w, add(c(AT[2]), mul(w, add(c(AT[4]), mul(w, odd)))))));
        let even = add(c(AT[5]), mul(w, add(c(AT[7]), mul(w, c(AT[9])))));
        let s2 = mul(w, add(c(AT[1]), mul(w, add(c(AT[3]), mul(w, even)))));
        let vs = mul(v, add(s1, s2));
        let pick = |table: [f64; 4]| {
            let mut p = c(table[3]);
            p = _mm256_blendv_pd(p, c(table[2]), r3);
            p = _mm256_blendv_pd(p, c(table[1]), r2);
            _mm256_blendv_pd(p, c(table[0]), r1)
        };
        let reduced = _mm256_sub_pd(pick(ATANHI), _mm256_sub_pd(_mm256_sub_pd(vs, pick(ATANLO)), v));
        let z = _mm256_blendv_pd(reduced, _mm256_sub_pd(v, vs), r0);
        // The quadrant, by the signs of y and x: z, -z, pi - (z - pi_lo), (z - pi_lo) - pi.
        let zl = _mm256_sub_pd(z, c(PI_LO));
        let right = _mm256_blendv_pd(z, _mm256_xor_pd(z, sign), vy);
        let left = _mm256_blendv_pd(_mm256_sub_pd(c(PI), zl), _mm256_sub_pd(zl, c(PI)), vy);
        let angle = _mm256_blendv_pd(right, left, vx);
        // Ratios atan returns as they are (below 2^-27) or past its table (2^66 on).
        let huge = _mm256_castsi256_pd(_mm256_cmpgt_epi64(high, _mm256_set1_epi64x(0x440f_ffff)));
        let odd = _mm256_movemask_pd(_mm256_or_pd(below(0x3e40_0000), huge));
        let mut out = [0.0; 4];
        // SAFETY: four f64 into an array of four.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), angle) };
        for l in 0..4 {
            if special[l] || odd & (1 << l) != 0 {
                out[l] = libm::atan2(y[l], x[l]);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A generator of `f64`s from every part of the line: any bits (NaNs, infinities,
    /// subnormals, zeros of both signs), values near 1 and near atan's range bounds, and
    /// ordinary magnitudes, in equal shares.
    fn draws(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            let bits = state;
            let s = if bits >> 63 == 1 { -1.0 } else { 1.0 };
            let u = (bits >> 11) as f64 / (1u64 << 53) as f64;
            match (bits >> 8) % 6 {
                0 => f64::from_bits(bits.rotate_left(17)),
                1 => s * (1.0 + (u - 0.5) * 1e-12),
                2 => {
                    s * [0.4375, 0.6875, 1.1875, 2.4375, 2f64.powi(-27), 2f64.powi(66)][(bits % 6) as usize]
                        * (1.0 + (u - 0.5) * 1e-14)
                }
                3 => s * 10f64.powf(40.0 * u - 20.0),
                4 => s * 2f64.powi(((bits >> 20) % 2100) as i32 - 1075),
                _ => s * u * 100.0,
            }
        }
    }

    /// Every lane is libm's `atan2` bit for bit, over four million pairs of every kind,
    /// and pairs whose ratio sits on atan's range bounds; the AVX2 path is the one tested
    /// where the CPU has it.
    #[test]
    fn four_lanes_are_libms_atan2_bit_for_bit() {
        let mut next = draws(7);
        let mut vector = 0;
        for _ in 0..1_000_000 {
            let (y, x) = (std::array::from_fn(|_| next()), std::array::from_fn(|_| next()));
            let got = atan2_lanes(y, x);
            for l in 0..4 {
                let want = libm::atan2(y[l], x[l]);
                assert!(
                    got[l].to_bits() == want.to_bits() || (got[l].is_nan() && want.is_nan()),
                    "atan2({:e}, {:e}): {:e}, libm {:e}",
                    y[l],
                    x[l],
                    got[l],
                    want
                );
                vector += usize::from(main_path(y[l], x[l]));
            }
        }
        // Ratios on each bound, one ulp either side, in every quadrant.
        for bound in [0.4375f64, 0.6875, 1.1875, 2.4375, 2f64.powi(-27), 2f64.powi(66)] {
            for r in [f64::from_bits(bound.to_bits() - 1), bound, f64::from_bits(bound.to_bits() + 1)] {
                for (sy, sx) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
                    let (y, x) = ([sy * r, sy * r * 3.0, sy * r * 0.1, sy * r], [sx, sx * 3.0, sx * 0.1, sx * 2.0]);
                    let got = atan2_lanes(y, x);
                    for l in 0..4 {
                        assert_eq!(
                            got[l].to_bits(),
                            libm::atan2(y[l], x[l]).to_bits(),
                            "atan2({:e}, {:e})",
                            y[l],
                            x[l]
                        );
                    }
                }
            }
        }
        // (Where the CPU has AVX2, these lanes went through its path.)
        assert!(vector > 1_500_000, "only {vector} lanes took the main path");
    }
}
