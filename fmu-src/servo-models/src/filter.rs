//! Exact discretization of the second-order LTI filters the identifier uses.
//!
//! Every filter here has the form `y'' + a1 y' + a0 y = g r`, state `xi = [y, y']`:
//! the velocity filter (`g = a0`, velocity = `y'`, docs/design.md section 1) and the least-squares
//! regressor filter `F(s) = 1/(s^2 + l1 s + l2)` (`g = 1`).
//!
//! Over one communication step of length `h` the input is either held (zero-order hold, exact
//! for the DAC output, which really is piecewise constant) or interpolated linearly between the
//! samples at both ends (first-order hold, used for the measured position and `sin x`, which are
//! smooth between samples). docs/design.md section 2: holding `x` constant instead biases LS by ~1.5 %.
//!
//! Both input terms come from one matrix exponential of the augmented system
//! `d/dt [xi, r, r'] = [[A, B, 0], [0, 0, 1], [0, 0, 0]] [xi, r, r']` (Van Loan's construction):
//! the blocks of `exp(M h)` are `Phi = e^{A h}`, `Gamma0 = int_0^h e^{A s} B ds` (ZOH) and
//! `Gamma1 = int_0^h e^{A (h - s)} B s ds` (response to a unit ramp). With the ramp slope
//! `(r1 - r0)/h`, FOH is `xi1 = Phi xi0 + (Gamma0 - Gamma1/h) r0 + (Gamma1/h) r1`.
//!
//! The discretization depends only on `h`, so it is cached and recomputed only when `h` changes
//! (two slots, so a master alternating two step sizes does not recompute every step).

use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};

/// `y'' + a1 y' + a0 y = gain * r`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SecondOrderFilter {
    pub a1: f64,
    pub a0: f64,
    pub gain: f64,
}

/// The exact discrete-time update of a [`SecondOrderFilter`] over a step `h`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Discretization {
    pub h: f64,
    /// `e^{A h}`, row-major.
    pub phi: [[f64; 2]; 2],
    /// Zero-order-hold input vector `Gamma0`.
    pub zoh: [f64; 2],
    /// First-order hold: weight of the sample at the start of the step, `Gamma0 - Gamma1/h`.
    pub foh_start: [f64; 2],
    /// First-order hold: weight of the sample at the end of the step, `Gamma1/h`.
    pub foh_end: [f64; 2],
}

impl SecondOrderFilter {
    /// Velocity filter of docs/design.md section 1: unit DC gain, velocity = `y'`.
    pub fn velocity(a1: f64, a0: f64) -> Self {
        SecondOrderFilter { a1, a0, gain: a0 }
    }

    /// Least-squares regressor filter `F(s) = 1/(s^2 + l1 s + l2)`.
    pub fn regressor(l1: f64, l2: f64) -> Self {
        SecondOrderFilter { a1: l1, a0: l2, gain: 1.0 }
    }

    /// The state at rest under a constant input `r` (requires `a0 != 0`).
    pub fn steady_state(&self, r: f64) -> [f64; 2] {
        [self.gain * r / self.a0, 0.0]
    }

    /// Continuous-time derivative of the state (for tests and reference solutions).
    pub fn derivative(&self, xi: [f64; 2], r: f64) -> [f64; 2] {
        [xi[1], -self.a0 * xi[0] - self.a1 * xi[1] + self.gain * r]
    }

    /// Exact discretization over a step `h` (one 4x4 matrix exponential).
    pub fn discretize(&self, h: f64) -> Discretization {
        #[rustfmt::skip]
        let m = Matrix4::new(
            0.0,            h,              0.0,           0.0,
            -self.a0 * h,   -self.a1 * h,   self.gain * h, 0.0,
            0.0,            0.0,            0.0,           1.0,
            0.0,            0.0,            0.0,           0.0,
        );
        let e = m.exp();
        // The augmented slope state is scaled by h (it holds r1 - r0, the rise over the step), so
        // its entry in M h is 1 and column 3 of exp(M h) is Gamma1 / h directly.
        let zoh = [e[(0, 2)], e[(1, 2)]];
        let foh_end = [e[(0, 3)], e[(1, 3)]];
        Discretization {
            h,
            phi: [[e[(0, 0)], e[(0, 1)]], [e[(1, 0)], e[(1, 1)]]],
            zoh,
            foh_start: [zoh[0] - foh_end[0], zoh[1] - foh_end[1]],
            foh_end,
        }
    }
}

impl Discretization {
    fn free(&self, xi: [f64; 2]) -> [f64; 2] {
        [self.phi[0][0] * xi[0] + self.phi[0][1] * xi[1], self.phi[1][0] * xi[0] + self.phi[1][1] * xi[1]]
    }

    /// Advance over the step with the input held at `r`.
    pub fn step_zoh(&self, xi: [f64; 2], r: f64) -> [f64; 2] {
        let f = self.free(xi);
        [f[0] + self.zoh[0] * r, f[1] + self.zoh[1] * r]
    }

    /// Advance over the step with the input linear from `r_start` to `r_end`.
    pub fn step_foh(&self, xi: [f64; 2], r_start: f64, r_end: f64) -> [f64; 2] {
        let f = self.free(xi);
        [f[0] + self.foh_start[0] * r_start + self.foh_end[0] * r_end, f[1] + self.foh_start[1] * r_start + self.foh_end[1] * r_end]
    }
}

/// A filter with its discretizations for the last two step sizes used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CachedFilter {
    pub filter: SecondOrderFilter,
    slots: [Option<Discretization>; 2],
    /// Slot to overwrite on the next miss.
    victim: usize,
}

impl CachedFilter {
    pub fn new(filter: SecondOrderFilter) -> Self {
        CachedFilter { filter, slots: [None, None], victim: 0 }
    }

    /// The discretization for step `h`, computed on a cache miss. The result depends only on
    /// `h` (bit-for-bit), so the cache never changes what is computed, only how fast.
    pub fn get(&mut self, h: f64) -> &Discretization {
        let hit = self.slots.iter().position(|s| s.is_some_and(|d| d.h.to_bits() == h.to_bits()));
        let index = match hit {
            Some(i) => i,
            None => {
                let i = self.victim;
                self.slots[i] = Some(self.filter.discretize(h));
                self.victim = 1 - i;
                i
            }
        };
        // Filled above on a miss.
        self.slots[index].as_ref().expect("slot just filled")
    }
}

impl CachedFilter {
    /// A restored cache must hold exactly what `get` would compute: each cached
    /// discretization is recomputed and compared bit for bit.
    pub fn check_consistent(&self, expected: &SecondOrderFilter) -> Result<(), String> {
        if self.filter != *expected {
            return Err("filter coefficients differ from the parameters".into());
        }
        if self.victim >= self.slots.len() {
            return Err(format!("cache slot index {} out of range", self.victim));
        }
        for d in self.slots.iter().flatten() {
            if !(d.h.is_finite() && d.h > 0.0) || self.filter.discretize(d.h) != *d {
                return Err(format!("cached discretization for h = {} is not the filter's", d.h));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// Step response of w'' + 1100 w' + 300000 w = 300000 r (poles 500 and 600).
    fn velocity_step_response(t: f64) -> [f64; 2] {
        let (p1, p2) = (500.0f64, 600.0f64);
        let w = 1.0 - (p2 * (-p1 * t).exp() - p1 * (-p2 * t).exp()) / (p2 - p1);
        let dw = p1 * p2 / (p2 - p1) * ((-p1 * t).exp() - (-p2 * t).exp());
        [w, dw]
    }

    /// Responses of F(s) = 1/(s + a)^2 (l1 = 2a, l2 = a^2) from rest.
    fn double_pole_step(a: f64, t: f64) -> [f64; 2] {
        let e = (-a * t).exp();
        [(1.0 - e * (1.0 + a * t)) / (a * a), t * e]
    }
    fn double_pole_ramp(a: f64, t: f64) -> [f64; 2] {
        // L^-1 of 1/(s^2 (s+a)^2) and its derivative.
        let e = (-a * t).exp();
        let y = -2.0 / a.powi(3) + t / (a * a) + 2.0 / a.powi(3) * e + t * e / (a * a);
        let dy = 1.0 / (a * a) - 2.0 / (a * a) * e + e / (a * a) - a * t * e / (a * a);
        [y, dy]
    }

    #[test]
    fn zoh_matches_analytic_step_response_of_velocity_filter() {
        let f = SecondOrderFilter::velocity(1100.0, 300000.0);
        for &h in &[1e-4, 1e-3, 1.5e-3, 1e-2] {
            let d = f.discretize(h);
            let mut xi = [0.0, 0.0];
            for k in 1..=200 {
                xi = d.step_zoh(xi, 1.0);
                let exact = velocity_step_response(k as f64 * h);
                assert!(close(xi[0], exact[0], 1e-12), "h {h} k {k}: {} vs {}", xi[0], exact[0]);
                // The velocity peaks near 300 rad/s per rad; relative 1e-12.
                assert!(close(xi[1], exact[1], 3e-10), "h {h} k {k}: {} vs {}", xi[1], exact[1]);
            }
        }
    }

    #[test]
    fn zoh_and_foh_match_analytic_responses_of_ls_filter() {
        let a = 20.0;
        let f = SecondOrderFilter::regressor(2.0 * a, a * a);
        for &h in &[1e-3, 0.7e-3, 5e-3] {
            let d = f.discretize(h);
            let mut step = [0.0, 0.0];
            let mut ramp = [0.0, 0.0];
            // FOH of a constant is a step: must equal ZOH.
            let mut foh_const = [0.0, 0.0];
            for k in 1..=400 {
                let t0 = (k - 1) as f64 * h;
                let t1 = k as f64 * h;
                step = d.step_zoh(step, 1.0);
                ramp = d.step_foh(ramp, t0, t1);
                foh_const = d.step_foh(foh_const, 1.0, 1.0);
                let s = double_pole_step(a, t1);
                let r = double_pole_ramp(a, t1);
                assert!(close(step[0], s[0], 1e-15) && close(step[1], s[1], 1e-14), "step k {k}");
                assert!(close(ramp[0], r[0], 1e-15) && close(ramp[1], r[1], 1e-14), "ramp k {k}");
                assert!(close(foh_const[0], s[0], 1e-15) && close(foh_const[1], s[1], 1e-14));
            }
        }
    }

    #[test]
    fn foh_of_ramp_matches_velocity_filter_analytics() {
        // Ramp response of the velocity filter: w = t - a1/a0 + transient, v = w' -> 1.
        let f = SecondOrderFilter::velocity(1100.0, 300000.0);
        let h = 1e-3;
        let d = f.discretize(h);
        let slope = 0.37;
        let mut xi = [0.0, 0.0];
        for k in 1..=100 {
            xi = d.step_foh(xi, slope * (k - 1) as f64 * h, slope * k as f64 * h);
            let t = k as f64 * h;
            let (p1, p2) = (500.0f64, 600.0f64);
            // L^-1 of p1 p2 / (s^2 (s+p1)(s+p2)).
            let w = t - (p1 + p2) / (p1 * p2) + (p2 / p1 * (-p1 * t).exp() - p1 / p2 * (-p2 * t).exp()) / (p2 - p1);
            let v = 1.0 - (p2 * (-p1 * t).exp() - p1 * (-p2 * t).exp()) / (p2 - p1);
            assert!(close(xi[0], slope * w, 1e-14), "k {k}");
            assert!(close(xi[1], slope * v, 1e-12), "k {k}");
        }
        // Derivative of a ramp after the transient: exactly the slope.
        assert!(close(xi[1], slope, 1e-12));
    }

    #[test]
    fn velocity_filter_has_unit_dc_gain() {
        let f = SecondOrderFilter::velocity(1100.0, 300000.0);
        let d = f.discretize(1e-3);
        // Fixed point of the ZOH update for r = 1 is (1, 0).
        let xi = d.step_zoh([1.0, 0.0], 1.0);
        assert!(close(xi[0], 1.0, 1e-14) && close(xi[1], 0.0, 1e-11));
        assert_eq!(f.steady_state(2.5), [2.5, 0.0]);
        let ls = SecondOrderFilter::regressor(40.0, 400.0);
        assert_eq!(ls.steady_state(1.0), [1.0 / 400.0, 0.0]);
    }

    #[test]
    fn foh_is_second_order_accurate_for_smooth_input() {
        // Input sin(3 t): the FOH error should drop ~4x when h halves.
        let f = SecondOrderFilter::regressor(40.0, 400.0);
        let reference = {
            // Fine RK4 of the continuous filter.
            let n = 200_000;
            let dt = 1.0 / n as f64;
            let mut xi = [0.0, 0.0];
            for i in 0..n {
                let t = i as f64 * dt;
                let k1 = f.derivative(xi, (3.0 * t).sin());
                let m = |xi: [f64; 2], k: [f64; 2], c: f64| [xi[0] + c * k[0], xi[1] + c * k[1]];
                let k2 = f.derivative(m(xi, k1, dt / 2.0), (3.0 * (t + dt / 2.0)).sin());
                let k3 = f.derivative(m(xi, k2, dt / 2.0), (3.0 * (t + dt / 2.0)).sin());
                let k4 = f.derivative(m(xi, k3, dt), (3.0 * (t + dt)).sin());
                for j in 0..2 {
                    xi[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
                }
            }
            xi
        };
        let err = |n: usize| {
            let h = 1.0 / n as f64;
            let d = f.discretize(h);
            let mut xi = [0.0, 0.0];
            for k in 0..n {
                xi = d.step_foh(xi, (3.0 * k as f64 * h).sin(), (3.0 * (k + 1) as f64 * h).sin());
            }
            (xi[0] - reference[0]).abs()
        };
        let (e1, e2) = (err(100), err(200));
        assert!(e1 / e2 > 3.5 && e1 / e2 < 4.5, "ratio {}", e1 / e2);
    }

    #[test]
    fn cache_recomputes_only_on_new_h_and_gives_identical_bits() {
        let mut c = CachedFilter::new(SecondOrderFilter::velocity(1100.0, 300000.0));
        let a = *c.get(1e-3);
        let b = *c.get(1.5e-3);
        assert_eq!(*c.get(1e-3), a);
        assert_eq!(*c.get(1.5e-3), b);
        let _ = c.get(0.5e-3); // evicts one slot
        let fresh = c.filter.discretize(1e-3);
        assert_eq!(*c.get(1e-3), fresh);
        assert_eq!(a, c.filter.discretize(1e-3));
    }
}
