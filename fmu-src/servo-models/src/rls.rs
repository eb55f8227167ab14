//! Recursive least squares with exponential forgetting (Astrom & Wittenmark, Adaptive Control,
//! sec. 2.2), for up to four parameters, some of which may be inactive.
//!
//! An inactive parameter keeps its value and its row and column of `P` stay exactly zero: the
//! gain vector `P phi` then has no component along it and the forgetting division `P / lambda`
//! leaves zeros at zero, so an unused bias parameter cannot wind `P` up over a long run.

use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rls {
    pub theta: Vector4<f64>,
    pub p: Matrix4<f64>,
    pub lambda: f64,
    pub active: [bool; 4],
}

impl Rls {
    /// `P(0) = p0 I` on the active parameters, zero elsewhere.
    pub fn new(theta0: [f64; 4], p0: f64, lambda: f64, active: [bool; 4]) -> Self {
        let mut p = Matrix4::zeros();
        for i in 0..4 {
            if active[i] {
                p[(i, i)] = p0;
            }
        }
        Rls { theta: Vector4::from(theta0), p, lambda, active }
    }

    /// The prediction `phi^T theta` (inactive parameters count with their fixed value).
    pub fn predict(&self, phi: &[f64; 4]) -> f64 {
        self.theta.dot(&Vector4::from(*phi))
    }

    /// One update with regressor `phi` and measurement `z`:
    /// `K = P phi / (lambda + phi^T P phi)`, `theta += K (z - phi^T theta)`,
    /// `P = (P - K phi^T P) / lambda`, then `P` is symmetrized (round-off would otherwise make it
    /// drift asymmetric and, eventually, indefinite).
    pub fn update(&mut self, phi: &[f64; 4], z: f64) {
        let phi_v = Vector4::from(*phi);
        let p_phi = self.p * phi_v; // zero on inactive rows
        let denom = self.lambda + phi_v.dot(&p_phi);
        let gain = p_phi / denom;
        let error = z - self.theta.dot(&phi_v);
        self.theta += gain * error;
        self.p -= gain * p_phi.transpose();
        self.p /= self.lambda;
        let sym = 0.5 * (self.p + self.p.transpose());
        self.p = sym;
    }
}

impl Rls {
    /// Same forgetting factor and active set as `fresh`, and an inactive parameter's row
    /// and column of P exactly zero (the invariant that keeps P from winding up).
    pub fn check_consistent(&self, fresh: &Rls) -> Result<(), String> {
        if self.lambda.to_bits() != fresh.lambda.to_bits() || self.active != fresh.active {
            return Err("least-squares settings differ from the parameters".into());
        }
        for i in (0..4).filter(|&i| !self.active[i]) {
            if (0..4).any(|j| self.p[(i, j)] != 0.0 || self.p[(j, i)] != 0.0) {
                return Err("covariance of an inactive parameter is not zero".into());
            }
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::rng::NormalRng;

    #[test]
    fn recovers_parameters_from_noise_free_data() {
        let truth = [26.0, 10.0, 3.0, 0.5];
        let mut rls = Rls::new([13.0, 5.0, 1.5, 0.0], 500.0, 0.98, [true; 4]);
        let mut rng = NormalRng::new(5);
        for _ in 0..3000 {
            let phi = [rng.next_normal(), rng.next_normal(), rng.next_normal(), 1.0];
            let z: f64 = (0..4).map(|i| truth[i] * phi[i]).sum();
            rls.update(&phi, z);
        }
        for i in 0..4 {
            assert!((rls.theta[i] - truth[i]).abs() < 1e-9, "theta[{i}] = {}", rls.theta[i]);
        }
        assert_eq!(rls.p, rls.p.transpose());
    }

    #[test]
    fn inactive_parameter_stays_fixed_and_p_does_not_wind_up() {
        let truth = [26.0, 10.0, 3.0];
        let mut rls = Rls::new([1.0, 1.0, 1.0, 0.0], 500.0, 0.999, [true, true, true, false]);
        let mut rng = NormalRng::new(11);
        for _ in 0..20_000 {
            // The bias regressor is non-zero but the bias is inactive.
            let phi = [rng.next_normal(), rng.next_normal(), rng.next_normal(), 0.0025];
            let z: f64 = (0..3).map(|i| truth[i] * phi[i]).sum();
            rls.update(&phi, z);
        }
        assert_eq!(rls.theta[3], 0.0);
        for i in 0..4 {
            assert_eq!(rls.p[(3, i)], 0.0);
            assert_eq!(rls.p[(i, 3)], 0.0);
        }
        for i in 0..3 {
            assert!((rls.theta[i] - truth[i]).abs() < 1e-9);
        }
    }

    #[test]
    fn forgetting_tracks_a_parameter_change() {
        let mut rls = Rls::new([0.0; 4], 100.0, 0.95, [true, false, false, false]);
        let mut rng = NormalRng::new(3);
        for k in 0..2000 {
            let phi = [rng.next_normal(), 0.0, 0.0, 0.0];
            let a = if k < 1000 { 2.0 } else { -1.0 };
            rls.update(&phi, a * phi[0]);
        }
        assert!((rls.theta[0] + 1.0).abs() < 1e-9);
    }
}
