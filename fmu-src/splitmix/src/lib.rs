//! SplitMix64 (Steele, Lea, Flood 2014; reference code by S. Vigna): the project's one
//! pseudo-random generator. A 64-bit state generator whose whole state is one `u64`, so it
//! serializes trivially (the FMUs keep it in their state); seeded, documented and
//! reproducible. The models draw their reference and noise from it, the co-simulation master
//! its jittered steps, the sweep its random values and the fuzzers their cases.

use serde::{Deserialize, Serialize};

/// The SplitMix64 generator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitMix64 {
    pub state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// Seed from an FMI Integer parameter: the i32 is sign-extended, so seed -1 and seed
    /// u64::MAX are the same stream.
    pub fn from_i32(seed: i32) -> Self {
        SplitMix64::new(seed as i64 as u64)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform on (0, 1]: safe to take the logarithm of.
    pub fn next_f64_open0(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The published reference outputs for seed 1234567 (Rosetta Code, "Pseudo-random
    /// numbers/Splitmix64"; they match Vigna's splitmix64.c).
    #[test]
    fn splitmix64_known_answers() {
        let mut rng = SplitMix64::new(1234567);
        let expected: [u64; 5] = [6457827717110365317, 3203168211198807973, 9817491932198370423, 4593380528125082431, 16408922859458223821];
        for e in expected {
            assert_eq!(rng.next_u64(), e);
        }
    }

    #[test]
    fn uniform_ranges() {
        let mut rng = SplitMix64::new(7);
        for _ in 0..100_000 {
            let a = rng.next_f64();
            assert!((0.0..1.0).contains(&a));
            let b = rng.next_f64_open0();
            assert!(b > 0.0 && b <= 1.0);
        }
    }
}
