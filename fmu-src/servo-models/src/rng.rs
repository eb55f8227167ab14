//! Seeded, documented, reproducible random numbers.
//!
//! SplitMix64 (Steele, Lea, Flood 2014; reference code by S. Vigna) is a 64-bit state generator
//! whose whole state is one `u64`, so it serializes trivially with the FMU state. Standard
//! normal variates come from the Box–Muller transform; the second variate of each pair is kept
//! (and serialized) so a restored state continues with the same numbers.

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

/// Standard normal variates by Box–Muller on a SplitMix64 stream.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NormalRng {
    pub uniform: SplitMix64,
    /// The unused second variate of the last pair, if any.
    pub spare: Option<f64>,
}

impl NormalRng {
    pub fn new(seed: u64) -> Self {
        NormalRng { uniform: SplitMix64::new(seed), spare: None }
    }

    pub fn from_i32(seed: i32) -> Self {
        NormalRng { uniform: SplitMix64::from_i32(seed), spare: None }
    }

    /// One standard normal variate.
    pub fn next_normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = self.uniform.next_f64_open0();
        let u2 = self.uniform.next_f64();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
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
        let expected: [u64; 5] = [
            6457827717110365317,
            3203168211198807973,
            9817491932198370423,
            4593380528125082431,
            16408922859458223821,
        ];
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

    #[test]
    fn normal_moments() {
        let mut rng = NormalRng::from_i32(12121);
        let n = 400_000;
        let (mut s1, mut s2, mut s3, mut s4) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..n {
            let z = rng.next_normal();
            s1 += z;
            s2 += z * z;
            s3 += z * z * z;
            s4 += z * z * z * z;
        }
        let nf = n as f64;
        let mean = s1 / nf;
        let var = s2 / nf - mean * mean;
        // Standard errors: mean 1/sqrt(n) = 0.0016, variance sqrt(2/n) = 0.0022,
        // third moment sqrt(15/n) = 0.0061, fourth moment sqrt(96/n) = 0.015; bounds are ~4 sigma.
        assert!(mean.abs() < 0.0065, "mean {mean}");
        assert!((var - 1.0).abs() < 0.009, "var {var}");
        assert!((s3 / nf).abs() < 0.025, "skew {}", s3 / nf);
        assert!((s4 / nf - 3.0).abs() < 0.06, "kurtosis {}", s4 / nf);
    }

    #[test]
    fn normal_stream_survives_copy_mid_pair() {
        let mut a = NormalRng::new(99);
        a.next_normal(); // leaves a spare
        let mut b = a;
        for _ in 0..10 {
            assert_eq!(a.next_normal().to_bits(), b.next_normal().to_bits());
        }
    }
}
