//! Classical Runge–Kutta integration of the servo ODE
//! `x'' = -gamma1 sin x - gamma2 x' + b u + d - coulomb sign(x')` with `u` and `d` held.
//!
//! The plant and the identifier's estimated model both call [`integrate`] with the same substep
//! rule, so with exact parameters and ideal sensing the model reproduces the plant bit for bit:
//! any mismatch in a test is then a logic error, not integration error.

use serde::{Deserialize, Serialize};

/// Refuse more substeps than this in one communication step (an absurd `h / max_substep` is a
/// parameter error, and would otherwise hang the caller).
pub const MAX_SUBSTEPS: f64 = 1e8;

/// Coefficients of the servo ODE.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ServoCoefficients {
    pub gamma1: f64,
    pub gamma2: f64,
    pub b: f64,
    pub coulomb: f64,
}

/// `sign` with `sign(0) = 0` (`f64::signum(0.0)` is 1, which would make Coulomb friction push
/// a resting shaft).
fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl ServoCoefficients {
    /// Acceleration for position `x`, velocity `v`, applied voltage `u`, disturbance `d`.
    #[inline]
    pub fn acceleration(&self, x: f64, v: f64, u: f64, d: f64) -> f64 {
        -self.gamma1 * x.sin() - self.gamma2 * v + self.b * u + d - self.coulomb * sign(v)
    }
}

/// Number of equal substeps so that none exceeds `max_substep`: `ceil(h / max_substep)`, but
/// robust to the rounding of the quotient (1e-3 / 1e-4 evaluates to 10.000000000000002, which
/// must give 10, not 11). A quotient within a relative 1e-9 of an integer counts as that integer.
pub fn substep_count(h: f64, max_substep: f64) -> Result<u64, String> {
    if !(h.is_finite() && h > 0.0) {
        return Err(format!("step size must be finite and > 0, got {h}"));
    }
    if !(max_substep.is_finite() && max_substep > 0.0) {
        return Err(format!("max_substep must be finite and > 0, got {max_substep}"));
    }
    let ratio = h / max_substep;
    // Finite and positive inputs: the ratio is positive, possibly infinite, never NaN.
    if ratio > MAX_SUBSTEPS {
        return Err(format!(
            "step size {h} needs {ratio:.3e} substeps of at most {max_substep} (limit {MAX_SUBSTEPS:e})"
        ));
    }
    let nearest = ratio.round();
    let n = if (ratio - nearest).abs() <= 1e-9 * nearest.max(1.0) { nearest } else { ratio.ceil() };
    Ok(n.max(1.0) as u64)
}

/// Integrate the servo ODE from `state = [x, x']` over `h` in `n` equal RK4 substeps, with `u`
/// and `d` held constant.
pub fn integrate(c: &ServoCoefficients, state: [f64; 2], u: f64, d: f64, h: f64, n: u64) -> [f64; 2] {
    let dt = h / n as f64;
    let half = 0.5 * dt;
    let sixth = dt / 6.0;
    let [mut x, mut v] = state;
    for _ in 0..n {
        let a1 = c.acceleration(x, v, u, d);
        let (x2, v2) = (x + half * v, v + half * a1);
        let a2 = c.acceleration(x2, v2, u, d);
        let (x3, v3) = (x + half * v2, v + half * a2);
        let a3 = c.acceleration(x3, v3, u, d);
        let (x4, v4) = (x + dt * v3, v + dt * a3);
        let a4 = c.acceleration(x4, v4, u, d);
        x += sixth * (v + 2.0 * v2 + 2.0 * v3 + v4);
        v += sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    }
    [x, v]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substep_count_is_robust_to_rounding() {
        assert_eq!(substep_count(1e-3, 1e-4).unwrap(), 10);
        assert_eq!(substep_count(0.3, 0.1).unwrap(), 3); // 0.3/0.1 = 2.9999999999999996
        assert_eq!(substep_count(0.7e-3, 1e-4).unwrap(), 7);
        assert_eq!(substep_count(1.5e-3, 1e-4).unwrap(), 15);
        assert_eq!(substep_count(1.05e-3, 1e-4).unwrap(), 11);
        assert_eq!(substep_count(1e-5, 1e-4).unwrap(), 1);
        assert_eq!(substep_count(1e-3, 1e-3).unwrap(), 1);
        // Just above an integer (beyond rounding) needs one more.
        assert_eq!(substep_count(1.0001e-3, 1e-4).unwrap(), 11);
        for k in 1..2000u64 {
            let h = k as f64 * 1e-4;
            assert_eq!(substep_count(h, 1e-4).unwrap(), k, "h = {h}");
        }
    }

    #[test]
    fn substep_count_refuses_bad_input() {
        assert!(substep_count(1.0, 1e-9).is_err()); // 1e9 substeps
        assert!(substep_count(0.0, 1e-4).is_err());
        assert!(substep_count(-1e-3, 1e-4).is_err());
        assert!(substep_count(f64::NAN, 1e-4).is_err());
        assert!(substep_count(f64::INFINITY, 1e-4).is_err());
        assert!(substep_count(1e-3, 0.0).is_err());
        assert!(substep_count(1e-3, f64::NAN).is_err());
        assert!(substep_count(1e-1, 1e-9).is_ok()); // exactly 1e8
    }

    #[test]
    fn linear_case_matches_analytic_solution() {
        // gamma1 = 0: x'' = -g2 x' + b u, from rest: v = (b u/g2)(1 - e^{-g2 t}).
        let c = ServoCoefficients { gamma1: 0.0, gamma2: 10.0, b: 3.0, coulomb: 0.0 };
        let mut s = [0.0, 0.0];
        let u = 2.0;
        for _ in 0..1000 {
            s = integrate(&c, s, u, 0.0, 1e-3, 10);
        }
        let t = 1.0;
        let vinf = 3.0 * u / 10.0;
        let v = vinf * (1.0 - (-10.0f64 * t).exp());
        let x = vinf * (t - (1.0 - (-10.0f64 * t).exp()) / 10.0);
        assert!((s[1] - v).abs() < 1e-12, "{} vs {v}", s[1]);
        assert!((s[0] - x).abs() < 1e-12, "{} vs {x}", s[0]);
    }

    #[test]
    fn pendulum_error_is_fourth_order() {
        let c = ServoCoefficients { gamma1: 26.0, gamma2: 10.0, b: 3.0, coulomb: 0.0 };
        let run = |n: u64| {
            let mut s = [1.0, 0.0];
            for k in 0..100 {
                s = integrate(&c, s, if k % 20 < 10 { 4.0 } else { -3.0 }, 0.5, 1e-2, n);
            }
            s
        };
        let reference = run(1000);
        let e1 = (run(5)[0] - reference[0]).abs();
        let e2 = (run(10)[0] - reference[0]).abs();
        let ratio = e1 / e2;
        assert!(ratio > 12.0 && ratio < 20.0, "ratio {ratio}");
    }

    #[test]
    fn coulomb_friction_does_not_move_a_resting_shaft() {
        let c = ServoCoefficients { gamma1: 0.0, gamma2: 10.0, b: 3.0, coulomb: 2.0 };
        assert_eq!(c.acceleration(0.0, 0.0, 0.0, 0.0), 0.0);
        assert_eq!(c.acceleration(0.0, 1.0, 0.0, 0.0), -12.0);
        assert_eq!(c.acceleration(0.0, -1.0, 0.0, 0.0), 12.0);
    }
}
