//! SANS's random streams: counter-based, so no draw depends on the thread count or
//! on how many draws another robot made.
//!
//! The generator is `ChaCha8` (`rand_chacha`), seeded by `ChaCha8Rng::seed_from_u64(seed)`.
//! Each purpose has its own stream (`set_stream`), and within a stream each robot
//! owns a fixed window of words (`set_word_pos(robot * WORDS_PER_ROBOT)`). A uniform
//! draw in `[0, 1)` is `(next_u64() >> 11) * 2^-53`. This layout is part of SANS's
//! contract: changing it changes every random run, and is a breaking change.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Stream of the `random` initial condition.
pub const STREAM_INITIAL: u64 = 1;
/// Stream of a sweep's per-run draws (`uniform`, `normal`), one "robot" slot per key.
pub const STREAM_SWEEP_DRAWS: u64 = 2;
/// Words (32-bit) of a stream reserved for each robot.
const WORDS_PER_ROBOT: u128 = 64;

/// Uniform draws for one robot and one purpose.
pub struct UnitStream {
    rng: ChaCha8Rng,
}

impl UnitStream {
    /// The stream of `purpose` for `robot` under `seed`.
    #[must_use]
    pub fn new(seed: u64, purpose: u64, robot: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(purpose);
        rng.set_word_pos(robot as u128 * WORDS_PER_ROBOT);
        Self { rng }
    }

    /// The next draw, uniform in `[0, 1)`.
    pub fn next_unit(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_keyed_not_sequenced() {
        let a: Vec<f64> = (0..3).map(|_| UnitStream::new(7, 1, 5).next_unit()).collect();
        assert!(a.iter().all(|x| *x == a[0]));
        let mut s = UnitStream::new(7, 1, 5);
        let first = s.next_unit();
        let second = s.next_unit();
        assert_ne!(first, second);
        assert_ne!(UnitStream::new(7, 1, 4).next_unit(), first);
        assert_ne!(UnitStream::new(8, 1, 5).next_unit(), first);
        assert!((0.0..1.0).contains(&first));
    }
}
