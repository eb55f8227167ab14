//! Seeded, documented, reproducible random numbers.
//!
//! The uniform generator is the project's one [`SplitMix64`] (crate `splitmix`, shared with the
//! master's jittered steps and the sweep); its whole state is one `u64`, so it serializes
//! trivially with the FMU state. Standard normal variates come from the Box–Muller transform;
//! the second variate of each pair is kept (and serialized) so a restored state continues with
//! the same numbers.

use serde::{Deserialize, Serialize};
pub use splitmix::SplitMix64;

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
