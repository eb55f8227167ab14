//! Built-in reference signals of the identifier.

use serde::{Deserialize, Serialize};

use crate::rng::NormalRng;

/// Position, velocity and acceleration of a reference.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReferenceSample {
    pub xd: f64,
    pub xd_dot: f64,
    pub xd_ddot: f64,
}

/// `amplitude sin(omega tau)` with its exact derivatives.
pub fn sine(amplitude: f64, omega: f64, tau: f64) -> ReferenceSample {
    let (s, c) = (omega * tau).sin_cos();
    ReferenceSample { xd: amplitude * s, xd_dot: amplitude * omega * c, xd_ddot: -amplitude * omega * omega * s }
}

/// Relative tolerance (in units of the hold time) for deciding which hold interval a sample
/// time falls in: a time accumulated from many steps may land a hair before the boundary it is
/// meant to be at (100 steps of 1 ms sum to 0.09999999999999999).
const INDEX_TOLERANCE: f64 = 1e-6;

/// Random steps: a new value every `hold` seconds, counted from t = 0, each `N(0, power/hold)`
/// (the variance of Simulink's Band-Limited White Noise for noise power `power` and sample time
/// `hold`). One value is drawn per hold interval, also for intervals no sample fell in, so the
/// sequence of values depends on the seed only, never on the communication step sizes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RandomSteps {
    rng: NormalRng,
    hold: f64,
    std: f64,
    /// Index of the interval whose value is `value` (-1: none drawn yet; before t = 0 the
    /// reference is 0).
    index: i64,
    value: f64,
}

impl RandomSteps {
    pub fn new(seed: i32, power: f64, hold: f64) -> Self {
        RandomSteps { rng: NormalRng::from_i32(seed), hold, std: (power / hold).sqrt(), index: -1, value: 0.0 }
    }

    /// Index of the hold interval containing time `t`.
    pub fn interval_index(&self, t: f64) -> f64 {
        (t / self.hold + INDEX_TOLERANCE).floor()
    }

    /// The reference at time `t`; `t` must not decrease between calls on one value (the
    /// identifier only moves forward; a restored copy continues identically).
    pub fn value_at(&mut self, t: f64) -> f64 {
        let target = self.interval_index(t);
        while (self.index as f64) < target {
            self.index += 1;
            self.value = self.std * self.rng.next_normal();
        }
        self.value
    }
}

impl RandomSteps {
    /// Same hold time and amplitude as a fresh generator for the same parameters.
    /// Same hold time and amplitude as a fresh generator for the same parameters, and an
    /// interval index at most `max_behind` intervals behind time `t` (and not ahead of it):
    /// a restored index far behind `t` would make the next sample draw values for hours.
    pub fn check_consistent(&self, fresh: &RandomSteps, t: f64, max_behind: f64) -> Result<(), String> {
        if self.hold.to_bits() != fresh.hold.to_bits() || self.std.to_bits() != fresh.std.to_bits() || self.index < -1 {
            return Err("random-step reference differs from the parameters".into());
        }
        let behind = self.interval_index(t) - self.index as f64;
        if !(-2.0..=max_behind + 2.0).contains(&behind) {
            return Err(format!("random-step index {} does not belong to time {t}", self.index));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_derivatives() {
        let r = sine(0.25, 4.0, 0.3);
        let e = 1e-6;
        let a = sine(0.25, 4.0, 0.3 + e);
        let b = sine(0.25, 4.0, 0.3 - e);
        assert!(((a.xd - b.xd) / (2.0 * e) - r.xd_dot).abs() < 1e-8);
        assert!(((a.xd_dot - b.xd_dot) / (2.0 * e) - r.xd_ddot).abs() < 1e-7);
    }

    #[test]
    fn random_steps_do_not_depend_on_sampling() {
        let mut fine = RandomSteps::new(12121, 0.00225, 0.1);
        let mut coarse = fine;
        let mut fine_values = Vec::new();
        let mut t = 0.0;
        for _ in 0..10_000 {
            fine_values.push(fine.value_at(t));
            t += 1e-3; // accumulated, as a master does
        }
        // Every 0.1 s: the first sample of each interval.
        for k in 0..100 {
            let tk = k as f64 * 0.1;
            assert_eq!(coarse.value_at(tk), fine_values[k * 100], "interval {k}");
        }
        // Skipping intervals still draws for them.
        let mut skipping = RandomSteps::new(12121, 0.00225, 0.1);
        assert_eq!(skipping.value_at(5.05), fine_values[5050]);
        // Piecewise constant within an interval.
        assert_eq!(fine_values[1234], fine_values[1299]);
        assert_ne!(fine_values[1299], fine_values[1300]);
    }

    #[test]
    fn random_steps_have_requested_std() {
        let mut r = RandomSteps::new(12121, 0.00225, 0.1);
        let n = 20_000;
        let mut s2 = 0.0;
        for k in 0..n {
            s2 += r.value_at(k as f64 * 0.1).powi(2);
        }
        let std = (s2 / n as f64).sqrt();
        assert!((std - 0.15).abs() < 0.005, "std {std}");
    }

    #[test]
    fn before_time_zero_the_reference_is_zero() {
        let mut r = RandomSteps::new(1, 1.0, 0.1);
        assert_eq!(r.value_at(-0.5), 0.0);
        assert_ne!(r.value_at(0.0), 0.0);
    }
}
