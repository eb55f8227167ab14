//! Residual analysis of a validation, as system identification toolboxes' `resid` does it:
//! the normalized autocorrelation of the simulation error `e = x - x_sim` and its
//! cross-correlation with the input `u`, against the 99 % bounds of white noise.
//!
//! With `R_e(k) = 1/N sum e(t) e(t-k)` and `R_eu(k) = 1/N sum e(t) u(t-k)` (no mean taken
//! out: a residual with an offset is not white either), the normalized values are
//! `R_e(k) / R_e(0)` for lags 1..[`MAX_LAG`] and `R_eu(k) / sqrt(R_e(0) R_u(0))` for lags
//! -[`MAX_LAG`]..[`MAX_LAG`]; a positive lag pairs `e` with an earlier `u` (u leading). For
//! white `e` (independent of `u`) each lies within `+-2.58 / sqrt(N)` with 99 % probability.
//!
//! The sums are kept while the validation streams the file: the last [`MAX_LAG`] values of
//! `e` and `u` and the sums of the lags, under 2 kB whatever the length of the log. Lags do
//! not reach across a part start (the simulation starts again there).

use serde::Serialize;

/// The largest lag, in samples (`resid`'s default, 25).
pub const MAX_LAG: usize = 25;
/// The two-sided 99 % quantile of the normal distribution.
pub const BOUND_Z: f64 = 2.58;

/// The running sums of one residual.
#[derive(Debug, Clone)]
pub struct Correlator {
    /// The last values, newest at index 0, and how many of them are of this part.
    e_recent: [f64; MAX_LAG],
    u_recent: [f64; MAX_LAG],
    recent: usize,
    /// `sum e(t) e(t-k)`, k = 0..=MAX_LAG.
    ee: [f64; MAX_LAG + 1],
    /// `sum e(t) u(t-k)`, k = -MAX_LAG..=MAX_LAG at index k + MAX_LAG.
    eu: [f64; 2 * MAX_LAG + 1],
    uu: f64,
    n: u64,
}

impl Default for Correlator {
    fn default() -> Self {
        Correlator {
            e_recent: [0.0; MAX_LAG],
            u_recent: [0.0; MAX_LAG],
            recent: 0,
            ee: [0.0; MAX_LAG + 1],
            eu: [0.0; 2 * MAX_LAG + 1],
            uu: 0.0,
            n: 0,
        }
    }
}

impl Correlator {
    /// A new part: the lags start again.
    pub fn new_part(&mut self) {
        self.recent = 0;
    }

    pub fn push(&mut self, e: f64, u: f64) {
        for k in 1..=self.recent {
            let (e_before, u_before) = (self.e_recent[k - 1], self.u_recent[k - 1]);
            self.ee[k] += e * e_before;
            self.eu[MAX_LAG + k] += e * u_before;
            // e(t - k) u(t): the pair of lag -k.
            self.eu[MAX_LAG - k] += e_before * u;
        }
        self.ee[0] += e * e;
        self.eu[MAX_LAG] += e * u;
        self.uu += u * u;
        self.n += 1;
        self.e_recent.rotate_right(1);
        self.u_recent.rotate_right(1);
        self.e_recent[0] = e;
        self.u_recent[0] = u;
        self.recent = (self.recent + 1).min(MAX_LAG);
    }

    /// The normalized correlations and their verdicts.
    pub fn result(&self) -> Correlations {
        let bound = BOUND_Z / (self.n as f64).sqrt();
        let auto: Vec<f64> = (1..=MAX_LAG).map(|k| self.ee[k] / self.ee[0]).collect();
        let scale = (self.ee[0] * self.uu).sqrt();
        let cross: Vec<f64> = self.eu.iter().map(|s| s / scale).collect();
        Correlations {
            samples: self.n,
            bound,
            autocorrelation: Lags::new(1, auto, bound),
            cross_correlation: Lags::new(-(MAX_LAG as i64), cross, bound),
        }
    }
}

/// Whether `value` leaves `+-bound` (a value that is not a number counts as outside).
fn outside(value: f64, bound: f64) -> bool {
    use std::cmp::Ordering::{Equal, Less};
    !matches!(value.abs().partial_cmp(&bound), Some(Less | Equal))
}

/// Correlations at consecutive lags and how many leave the bounds.
#[derive(Debug, Clone, Serialize)]
pub struct Lags {
    /// The lag of `values[0]`; the others follow one by one.
    pub first_lag: i64,
    pub values: Vec<f64>,
    /// How many values lie outside `+-bound`.
    pub outside: usize,
    /// The lag of the largest `|value|`, and that value.
    pub worst_lag: i64,
    pub worst: f64,
}

impl Lags {
    fn new(first_lag: i64, values: Vec<f64>, bound: f64) -> Lags {
        let outside = values.iter().filter(|v| outside(**v, bound)).count();
        let (at, worst) = values.iter().enumerate().fold((0, 0.0f64), |(i, w), (j, v)| if v.abs() > w.abs() { (j, *v) } else { (i, w) });
        Lags { first_lag, worst_lag: first_lag + at as i64, worst, outside, values }
    }

    pub fn lags(&self) -> Vec<f64> {
        (0..self.values.len()).map(|i| (self.first_lag + i as i64) as f64).collect()
    }

    /// The lags whose value lies outside `+-bound`.
    pub fn outside_lags(&self, bound: f64) -> Vec<i64> {
        self.values.iter().enumerate().filter(|(_, v)| outside(**v, bound)).map(|(i, _)| self.first_lag + i as i64).collect()
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Correlations {
    pub samples: u64,
    /// `2.58 / sqrt(samples)`.
    pub bound: f64,
    /// Lags 1..=25.
    pub autocorrelation: Lags,
    /// Lags -25..=25.
    pub cross_correlation: Lags,
}

#[cfg(test)]
mod tests {
    use super::*;
    use servo_models::rng::NormalRng;

    fn correlations(e: &[f64], u: &[f64]) -> Correlations {
        let mut c = Correlator::default();
        for (e, u) in e.iter().zip(u) {
            c.push(*e, *u);
        }
        c.result()
    }

    fn noise(seed: u64, n: usize) -> Vec<f64> {
        let mut rng = NormalRng::new(seed);
        (0..n).map(|_| rng.next_normal()).collect()
    }

    #[test]
    fn white_noise_stays_within_the_bounds_and_a_correlated_residual_is_flagged() {
        let n = 20_000;
        let (w, u) = (noise(1, n), noise(2, n));
        let white = correlations(&w, &u);
        // 1 % of 25 and 51 lags expected outside: at most 2 of each.
        assert!(white.autocorrelation.outside <= 2, "{white:?}");
        assert!(white.cross_correlation.outside <= 2, "{white:?}");
        assert!((white.bound - 2.58 / (n as f64).sqrt()).abs() < 1e-15);
        // The control: an AR(1) residual e(t) = 0.6 e(t-1) + w(t) has r(k) = 0.6^k.
        let mut ar = vec![0.0; n];
        for k in 1..n {
            ar[k] = 0.6 * ar[k - 1] + w[k];
        }
        let c = correlations(&ar, &u);
        assert_eq!(c.autocorrelation.worst_lag, 1);
        assert!((c.autocorrelation.worst - 0.6).abs() < 0.03, "{c:?}");
        assert!(c.autocorrelation.outside >= 5, "0.6^k is above the bound up to k = 8: {c:?}");
        // A residual that follows u three samples late: flagged at lag +3 (u leading) only.
        let late: Vec<f64> = (0..n).map(|k| w[k] + if k >= 3 { 0.5 * u[k - 3] } else { 0.0 }).collect();
        let c = correlations(&late, &u);
        let white_outside = white.cross_correlation.outside_lags(white.bound);
        let new: Vec<i64> = c.cross_correlation.outside_lags(c.bound).into_iter().filter(|l| !white_outside.contains(l)).collect();
        assert_eq!((c.cross_correlation.worst_lag, new), (3, vec![3]), "{c:?}");
        assert!((c.cross_correlation.worst - 0.5 / 1.25f64.sqrt()).abs() < 0.03, "{c:?}");
        // And one that leads u (feedback: u reacting to e): negative lag.
        let early: Vec<f64> = (0..n).map(|k| if k + 2 < n { u[k + 2] } else { 0.0 }).collect();
        assert_eq!(correlations(&early, &u).cross_correlation.worst_lag, -2);
    }

    #[test]
    fn lags_do_not_reach_across_a_part_start() {
        let mut c = Correlator::default();
        c.push(1.0, 1.0);
        c.new_part();
        c.push(1.0, 1.0);
        let r = c.result();
        assert_eq!(r.autocorrelation.values[0], 0.0);
        // The control: without the new part the two samples pair at lag 1.
        let mut c = Correlator::default();
        c.push(1.0, 1.0);
        c.push(1.0, 1.0);
        assert_eq!(c.result().autocorrelation.values[0], 0.5);
    }
}
