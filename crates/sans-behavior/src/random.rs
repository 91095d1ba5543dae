//! Counter-based random draws: every draw is a pure function of its key
//! `(seed, purpose, robot, step[, other robot])`, so no draw depends on the thread
//! count, on the order robots are visited in, on another robot or on another purpose.
//!
//! The generator is Philox4x32-10 (Salmon, Moraes, Dror and Shaw, "Parallel random
//! numbers: as easy as 1, 2, 3", SC 2011; the Random123 library's known answers are
//! unit tests here): the 64-bit seed is its key (low word first) and the counter is
//! `[robot, step, purpose, other]`, each 32 bits. One evaluation gives four 32-bit
//! words; a uniform draw in `[0, 1)` is `(w1 << 32 | w0) >> 11` times `2^-53` (and the
//! second from `w3, w2`). This layout is part of SANS's contract: changing it changes
//! every noisy run, and is a breaking change.

/// Philox4x32's round multipliers and key increments (Random123).
const M0: u32 = 0xD251_1F53;
const M1: u32 = 0xCD9E_8D57;
const W0: u32 = 0x9E37_79B9;
const W1: u32 = 0xBB67_AE85;

/// Philox4x32-10 of `counter` under `key`.
#[must_use]
pub fn philox4x32(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let [mut c0, mut c1, mut c2, mut c3] = counter;
    let [mut k0, mut k1] = key;
    for round in 0..10 {
        if round > 0 {
            k0 = k0.wrapping_add(W0);
            k1 = k1.wrapping_add(W1);
        }
        let p0 = u64::from(M0) * u64::from(c0);
        let p1 = u64::from(M1) * u64::from(c2);
        (c0, c1, c2, c3) = ((p1 >> 32) as u32 ^ c1 ^ k0, p1 as u32, (p0 >> 32) as u32 ^ c3 ^ k1, p0 as u32);
    }
    [c0, c1, c2, c3]
}

/// Two uniform draws in `[0, 1)` for one key.
#[must_use]
pub fn uniforms(seed: u64, purpose: u32, robot: usize, step: usize, other: u32) -> [f64; 2] {
    let w = philox4x32([robot as u32, step as u32, purpose, other], [seed as u32, (seed >> 32) as u32]);
    [unit(w[1], w[0]), unit(w[3], w[2])]
}

/// A standard normal draw for one key: Box-Muller on its two uniforms,
/// `sqrt(-2 ln(1 - u1)) cos(2 pi u2)` (`libm`'s `log` and `cos`).
#[must_use]
pub fn normal(seed: u64, purpose: u32, robot: usize, step: usize, other: u32) -> f64 {
    let [u1, u2] = uniforms(seed, purpose, robot, step, other);
    box_muller(u1, u2)
}

#[inline]
fn box_muller(u1: f64, u2: f64) -> f64 {
    libm::sqrt(-2.0 * libm::log(1.0 - u1)) * libm::cos(std::f64::consts::TAU * u2)
}

#[inline]
fn unit(hi: u32, lo: u32) -> f64 {
    ((u64::from(hi) << 32 | u64::from(lo)) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Keys a batch of draws evaluates together: each of Philox's rounds is one step for
/// all of them, in vector instructions (AVX2's four 32 x 32-bit products at once where
/// the CPU has it, found at run time; else a loop over the lanes; an AVX-512 path was
/// measured slower here, BENCHMARKS.md). The words are
/// integers, so every lane's are [`philox4x32`]'s for its counter, bit for bit, on
/// either path (a unit test compares both with the one-key function).
pub const LANES: usize = 8;

/// [`philox4x32`] of each lane's counter `[c[0][l], c[1][l], c[2][l], c[3][l]]`, in place.
#[inline]
#[allow(unsafe_code, reason = "the AVX2 path is called only where the CPU has AVX2")]
fn philox_lanes(c: &mut [[u32; LANES]; 4], key: [u32; 2]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        unsafe { avx2::philox_lanes(c, key) };
        return;
    }
    philox_lanes_portable(c, key);
}

/// [`philox_lanes`] as a loop over the lanes (any CPU).
#[inline]
#[allow(clippy::needless_range_loop, reason = "lane `l` of each of the four words")]
fn philox_lanes_portable(c: &mut [[u32; LANES]; 4], key: [u32; 2]) {
    let [mut k0, mut k1] = key;
    for round in 0..10 {
        if round > 0 {
            k0 = k0.wrapping_add(W0);
            k1 = k1.wrapping_add(W1);
        }
        for l in 0..LANES {
            let p0 = u64::from(M0) * u64::from(c[0][l]);
            let p1 = u64::from(M1) * u64::from(c[2][l]);
            (c[0][l], c[1][l], c[2][l], c[3][l]) =
                ((p1 >> 32) as u32 ^ c[1][l] ^ k0, p1 as u32, (p0 >> 32) as u32 ^ c[3][l] ^ k1, p0 as u32);
        }
    }
}

/// [`philox_lanes`] in AVX2: each word of four lanes in one register (a 32-bit value
/// in each 64-bit lane, the form `_mm256_mul_epu32` multiplies), the two halves of the
/// lanes interleaved.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code, reason = "unaligned loads and stores of the lanes' words")]
mod avx2 {
    use std::arch::x86_64::{
        __m256i, _mm_loadu_si128, _mm_storeu_si128, _mm256_castsi256_si128, _mm256_cvtepu32_epi64, _mm256_mul_epu32,
        _mm256_permutevar8x32_epi32, _mm256_set1_epi64x, _mm256_setr_epi32, _mm256_srli_epi64, _mm256_xor_si256,
    };

    use super::{LANES, M0, M1, W0, W1};

    #[target_feature(enable = "avx2")]
    #[allow(clippy::needless_range_loop, reason = "half `h` of each of the four words")]
    pub(super) fn philox_lanes(c: &mut [[u32; LANES]; 4], key: [u32; 2]) {
        // SAFETY: each load reads 4 of a word's 8 lanes, `w[4 * h..]` holding at least 4.
        let load =
            |w: &[u32; LANES], h: usize| unsafe { _mm256_cvtepu32_epi64(_mm_loadu_si128(w[4 * h..].as_ptr().cast())) };
        let mut v: [[__m256i; 2]; 4] = std::array::from_fn(|w| [load(&c[w], 0), load(&c[w], 1)]);
        let (m0, m1) = (_mm256_set1_epi64x(i64::from(M0)), _mm256_set1_epi64x(i64::from(M1)));
        let [mut k0, mut k1] = key;
        for round in 0..10 {
            if round > 0 {
                k0 = k0.wrapping_add(W0);
                k1 = k1.wrapping_add(W1);
            }
            let (key0, key1) = (_mm256_set1_epi64x(i64::from(k0)), _mm256_set1_epi64x(i64::from(k1)));
            for h in 0..2 {
                // The products' high words are shifted down; their low words stay in
                // place, the high half of each 64-bit lane ignored by the next product.
                let p0 = _mm256_mul_epu32(m0, v[0][h]);
                let p1 = _mm256_mul_epu32(m1, v[2][h]);
                v[0][h] = _mm256_xor_si256(_mm256_xor_si256(_mm256_srli_epi64::<32>(p1), v[1][h]), key0);
                v[1][h] = p1;
                v[2][h] = _mm256_xor_si256(_mm256_xor_si256(_mm256_srli_epi64::<32>(p0), v[3][h]), key1);
                v[3][h] = p0;
            }
        }
        // The low word of each 64-bit lane, packed back into four 32-bit lanes.
        let low = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
        for (w, v) in c.iter_mut().zip(v) {
            for (h, v) in v.into_iter().enumerate() {
                let packed = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(v, low));
                // SAFETY: the store writes 4 of the word's 8 lanes, `w[4 * h..]` holding at least 4.
                unsafe { _mm_storeu_si128(w[4 * h..].as_mut_ptr().cast(), packed) };
            }
        }
    }
}

/// Philox's four words for each lane's key `(seed, purpose, robots[l], step, others[l])`.
#[inline]
fn words_lanes(seed: u64, purpose: u32, step: usize, robots: [u32; LANES], others: [u32; LANES]) -> [[u32; LANES]; 4] {
    let mut c = [robots, [step as u32; LANES], [purpose; LANES], others];
    philox_lanes(&mut c, [seed as u32, (seed >> 32) as u32]);
    c
}

/// [`uniforms`] of [`LANES`] keys at once: lane `l` is `uniforms(seed, purpose,
/// robots[l], step, others[l])`, its first uniform in `[0][l]` and its second in `[1][l]`.
#[must_use]
pub fn uniform_lanes(
    seed: u64,
    purpose: u32,
    step: usize,
    robots: [u32; LANES],
    others: [u32; LANES],
) -> [[f64; LANES]; 2] {
    let c = words_lanes(seed, purpose, step, robots, others);
    let mut u = [[0.0; LANES]; 2];
    for l in 0..LANES {
        u[0][l] = unit(c[1][l], c[0][l]);
        u[1][l] = unit(c[3][l], c[2][l]);
    }
    u
}

/// The first uniform of [`LANES`] keys as the integers it is made of: lane `l` is
/// `uniforms(seed, purpose, robots[l], step, others[l])[0]` times `2^53`, exactly (a
/// test against a probability needs no conversion: see [`below_probability`]).
#[must_use]
pub fn first_unit_bits_lanes(
    seed: u64,
    purpose: u32,
    step: usize,
    robots: [u32; LANES],
    others: [u32; LANES],
) -> [u64; LANES] {
    let c = words_lanes(seed, purpose, step, robots, others);
    std::array::from_fn(|l| (u64::from(c[1][l]) << 32 | u64::from(c[0][l])) >> 11)
}

/// The least integer `b` for which a uniform of bits `b` ([`first_unit_bits_lanes`])
/// is not below `p` in `[0, 1]`: `u < p` exactly when `bits < below_probability(p)`
/// (`u = bits 2^-53` and `p 2^53` are exact, so `u < p` is `bits < p 2^53`, that is
/// `bits < ceil(p 2^53)`).
#[must_use]
pub fn below_probability(p: f64) -> u64 {
    (p.clamp(0.0, 1.0) * (1u64 << 53) as f64).ceil() as u64
}

/// [`normal`] of [`LANES`] keys at once: lane `l` is `normal(seed, purpose, robots[l],
/// step, others[l])`, bit for bit.
#[must_use]
#[allow(unsafe_code, reason = "the AVX2 build is called only where the CPU has AVX2")]
pub fn normal_lanes(seed: u64, purpose: u32, step: usize, robots: [u32; LANES], others: [u32; LANES]) -> [f64; LANES] {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { normal_lanes_avx2(seed, purpose, step, robots, others) };
    }
    normal_lanes_portable(seed, purpose, step, robots, others)
}

/// [`normal_lanes`] compiled for AVX2: the same operations in the same order (the lane
/// loops of `log` and `cos` four lanes to an instruction; Rust never fuses a multiply
/// and an add), so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn normal_lanes_avx2(seed: u64, purpose: u32, step: usize, robots: [u32; LANES], others: [u32; LANES]) -> [f64; LANES] {
    normal_lanes_portable(seed, purpose, step, robots, others)
}

/// [`normal_lanes`] for any CPU.
#[inline(always)]
#[allow(clippy::inline_always, reason = "inlined into the AVX2 build of `normal_lanes`, which compiles it for AVX2")]
fn normal_lanes_portable(
    seed: u64,
    purpose: u32,
    step: usize,
    robots: [u32; LANES],
    others: [u32; LANES],
) -> [f64; LANES] {
    let [u1, u2] = uniform_lanes(seed, purpose, step, robots, others);
    // `box_muller` lane by lane, its `log` and `cos` in batches (crate::msun: `libm`'s,
    // bit for bit).
    let ln = crate::msun::log_lanes(std::array::from_fn(|l| 1.0 - u1[l]));
    let cos = crate::msun::cos_lanes(std::array::from_fn(|l| std::f64::consts::TAU * u2[l]));
    std::array::from_fn(|l| libm::sqrt(-2.0 * ln[l]) * cos[l])
}

/// The keys of a batch of `len` items (`1..=LANES`): lane `l` is `key(l)`, and a short
/// batch fills its other lanes with its last item's key (drawn, and unused).
#[must_use]
pub fn lane_keys(len: usize, key: impl Fn(usize) -> u32) -> [u32; LANES] {
    std::array::from_fn(|l| key(l.min(len - 1)))
}

/// `out[l] = normal(seed, purpose, robot(l), step, other)` for every `l`, a batch of
/// [`LANES`] at a time.
pub fn normals_into(seed: u64, purpose: u32, step: usize, other: u32, robot: impl Fn(usize) -> usize, out: &mut [f64]) {
    for (b, out) in out.chunks_mut(LANES).enumerate() {
        let robots = lane_keys(out.len(), |l| robot(b * LANES + l) as u32);
        out.copy_from_slice(&normal_lanes(seed, purpose, step, robots, [other; LANES])[..out.len()]);
    }
}

/// Purposes of the per-step draws (the counter's third word). The initial condition
/// and a sweep's draws have their own `ChaCha8` streams (`sans_engine`'s `rng`).
/// `robot` is the robot the draw is for; `other` tells apart the draws of one key.
pub mod purpose {
    /// `wander`'s angle, per robot per step.
    pub const WANDER: u32 = 3;
    /// The sensor's white noise `n_i(k)`, per robot per step.
    pub const SENSOR_NOISE: u32 = 4;
    /// The sensor's calibration, once per robot (step 0): `other` 0 the gain, 1 the offset.
    pub const SENSOR_CALIBRATION: u32 = 5;
    /// Actuation noise, per robot per step: `other` 0 the bearing, 1 the speed.
    pub const ACTUATION: u32 = 6;
    /// Whether the message from robot `other` to `robot` in step `step` is lost (the
    /// first uniform against `comm.drop_probability`).
    pub const MESSAGE_DROP: u32 = 7;
    /// Localisation error on the position `robot` broadcasts in `step`: `other` 0 for
    /// x, 1 for y.
    pub const POSITION_NOISE: u32 = 8;
    /// Whether working `robot` fails at the start of `step` (random failures).
    pub const FAILURE: u32 = 9;
    /// Which robots `failures.count` picks: robot `robot`'s rank, once (step 0).
    pub const FAILURE_CHOICE: u32 = 10;
    /// `heading`'s random direction, once per phase of a mission: robot 0, the step the
    /// phase began (docs/missions.md).
    pub const HEADING: u32 = 11;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random123_known_answers() {
        assert_eq!(philox4x32([0; 4], [0; 2]), [0x6627_e8d5, 0xe169_c58d, 0xbc57_ac4c, 0x9b00_dbd8]);
        assert_eq!(philox4x32([u32::MAX; 4], [u32::MAX; 2]), [0x408f_276d, 0x41c8_3b0e, 0xa20b_c7c6, 0x6d54_51fd]);
        assert_eq!(
            philox4x32([0x243f_6a88, 0x85a3_08d3, 0x1319_8a2e, 0x0370_7344], [0xa409_3822, 0x299f_31d0]),
            [0xd16c_fe09, 0x94fd_cceb, 0x5001_e420, 0x2412_6ea1]
        );
    }

    #[test]
    #[allow(unsafe_code, reason = "the AVX2 path, called only where the CPU has AVX2")]
    fn philox_in_avx2_gives_the_portable_words_for_any_counter_and_key() {
        let mut x = 0x2545_f491_u32;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x
        };
        for _ in 0..20_000 {
            let c: [[u32; LANES]; 4] = std::array::from_fn(|_| std::array::from_fn(|_| next()));
            let key = [next(), next()];
            let mut portable = c;
            philox_lanes_portable(&mut portable, key);
            let l = (next() as usize) % LANES;
            assert_eq!(portable.map(|w| w[l]), philox4x32(c.map(|w| w[l]), key));
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut v = c;
                // SAFETY: the CPU has AVX2, checked just above.
                unsafe { avx2::philox_lanes(&mut v, key) };
                assert_eq!(v, portable);
            }
        }
    }

    #[test]
    #[allow(unsafe_code, reason = "the AVX2 build, called only where the CPU has AVX2")]
    fn the_normals_avx2_build_draws_the_portable_bits() {
        let mut ones = 0;
        for b in 0..200_000_u32 {
            let (seed, step) = (u64::from(b).wrapping_mul(0x9E37_79B9_7F4A_7C15), b as usize / 7);
            let robots = std::array::from_fn(|l| b.wrapping_mul(8) + l as u32);
            let others = [b % 3; LANES];
            let portable = normal_lanes_portable(seed, purpose::SENSOR_NOISE, step, robots, others);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2, checked just above.
                let avx2 = unsafe { normal_lanes_avx2(seed, purpose::SENSOR_NOISE, step, robots, others) };
                assert_eq!(portable.map(f64::to_bits), avx2.map(f64::to_bits), "batch {b}");
            }
            if b % 1000 == 0 {
                for l in 0..LANES {
                    let one = normal(seed, purpose::SENSOR_NOISE, robots[l] as usize, step, others[l]);
                    assert_eq!(portable[l].to_bits(), one.to_bits(), "batch {b} lane {l}");
                    ones += 1;
                }
            }
        }
        assert_eq!(ones, 200 * LANES);
    }

    #[test]
    fn a_batch_of_lanes_draws_each_key_bit_for_bit() {
        for (seed, step) in [(0, 0), (7, 11), (u64::MAX, usize::MAX), (0x0123_4567_89ab_cdef, 1 << 31)] {
            for purpose in [purpose::MESSAGE_DROP, purpose::ACTUATION, u32::MAX] {
                let robots = std::array::from_fn(|l| (l as u32).wrapping_mul(0x9E37_79B9) ^ seed as u32);
                let others = std::array::from_fn(|l| if l % 2 == 0 { l as u32 } else { u32::MAX - l as u32 });
                let u = uniform_lanes(seed, purpose, step, robots, others);
                let n = normal_lanes(seed, purpose, step, robots, others);
                for l in 0..LANES {
                    let one = uniforms(seed, purpose, robots[l] as usize, step, others[l]);
                    assert_eq!([u[0][l].to_bits(), u[1][l].to_bits()], [one[0].to_bits(), one[1].to_bits()]);
                    let one = normal(seed, purpose, robots[l] as usize, step, others[l]);
                    assert_eq!(n[l].to_bits(), one.to_bits());
                }
            }
        }
        // The first uniform's bits and a probability's threshold decide as the uniform does.
        let bits = first_unit_bits_lanes(7, purpose::MESSAGE_DROP, 3, std::array::from_fn(|l| l as u32), [9; LANES]);
        for p in [0.0, 1e-300, 0.1, 0.5, 0.7, 1.0 - f64::EPSILON, 1.0] {
            for (l, &b) in bits.iter().enumerate() {
                let u = uniforms(7, purpose::MESSAGE_DROP, l, 3, 9)[0];
                assert_eq!(b < below_probability(p), u < p, "{p} {u}");
                // The uniform at its own value, and one bit either side.
                for b in [b.saturating_sub(1), b, b + 1] {
                    assert_eq!(b < below_probability(p), (b as f64) * (1.0 / (1u64 << 53) as f64) < p);
                }
            }
        }
        // Both paths of the batch, where this CPU has both.
        let mut c: [[u32; LANES]; 4] =
            std::array::from_fn(|w| std::array::from_fn(|l| (w * 1000 + l) as u32 * 0x0101_0101));
        let one: [[u32; 4]; LANES] = std::array::from_fn(|l| philox4x32(c.map(|w| w[l]), [9, u32::MAX]));
        let mut portable = c;
        philox_lanes_portable(&mut portable, [9, u32::MAX]);
        for l in 0..LANES {
            assert_eq!(portable.map(|w| w[l]), one[l]);
        }
        philox_lanes(&mut c, [9, u32::MAX]);
        assert_eq!(c, portable);
        for len in [0, 1, LANES - 1, LANES, 3 * LANES + 5] {
            let mut out = vec![f64::NAN; len];
            normals_into(3, purpose::SENSOR_NOISE, 9, 1, |l| 1000 + 7 * l, &mut out);
            for (l, x) in out.iter().enumerate() {
                assert_eq!(x.to_bits(), normal(3, purpose::SENSOR_NOISE, 1000 + 7 * l, 9, 1).to_bits());
            }
        }
    }

    #[test]
    fn draws_are_keyed_uniform_and_independent() {
        let a = uniforms(7, purpose::WANDER, 5, 11, 0);
        assert_eq!(a, uniforms(7, purpose::WANDER, 5, 11, 0));
        for other in
            [uniforms(8, 3, 5, 11, 0), uniforms(7, 4, 5, 11, 0), uniforms(7, 3, 6, 11, 0), uniforms(7, 3, 5, 12, 0)]
        {
            assert_ne!(a, other);
        }
        // Mean and variance of many draws: 1/2 and 1/12.
        let n = 200_000;
        let (mut sum, mut sq) = (0.0, 0.0);
        for k in 0..n {
            for u in uniforms(3, 9, k % 1000, k / 1000, 0) {
                assert!((0.0..1.0).contains(&u));
                sum += u;
                sq += u * u;
            }
        }
        let m = sum / (2 * n) as f64;
        let var = sq / (2 * n) as f64 - m * m;
        assert!((m - 0.5).abs() < 0.002, "{m}");
        assert!((var - 1.0 / 12.0).abs() < 0.001, "{var}");
    }
}
