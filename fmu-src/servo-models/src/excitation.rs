//! Excitation monitor (the paper's Definition 1): the smallest eigenvalue of
//! `(1/T) int_{t-T}^{t} phi phi^T`, with `phi` the identifier's regressor and `T = pe_window`.
//!
//! The integral is a running sum over a ring buffer of `(h_j, phi_j)`, so adding and evicting
//! a step is O(1) and allocation-free once the buffer has its size (allocated at the first
//! step for `pe_window / h` entries; it only grows if the step size later shrinks). The running
//! sum is rebuilt from the buffer once per buffer length, so round-off from the
//! add/subtract pairs cannot accumulate over a long run.

use nalgebra::{Matrix3, Matrix4};
use serde::{Deserialize, Serialize};

/// Most entries the window may hold (80 MB); beyond it `pe_window / h` is a parameter error.
pub const MAX_ENTRIES: usize = 1 << 21;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExcitationWindow {
    window: f64,
    /// 3 (bias off: the 3x3 block) or 4.
    dim: usize,
    /// `[h, phi_0..phi_3]`; the length is the capacity (the tail beyond `len` is unused), so a
    /// serialized and restored window keeps its size.
    entries: Vec<[f64; 5]>,
    head: usize,
    len: usize,
    covered: f64,
    sum: Matrix4<f64>,
    pushes_since_rebuild: usize,
}

impl ExcitationWindow {
    pub fn new(window: f64, dim: usize) -> Self {
        assert!(dim == 3 || dim == 4);
        ExcitationWindow { window, dim, entries: Vec::new(), head: 0, len: 0, covered: 0.0, sum: Matrix4::zeros(), pushes_since_rebuild: 0 }
    }

    /// Entries needed for a window at step size `h` (with a margin for rounding).
    fn needed(&self, h: f64) -> f64 {
        (self.window / h).ceil() + 2.0
    }

    /// Fails (without changing anything) if `pe_window / h` would need more than
    /// [`MAX_ENTRIES`] entries.
    pub fn check(&self, h: f64) -> Result<(), String> {
        if self.len < self.entries.len() || self.needed(h) <= MAX_ENTRIES as f64 {
            Ok(())
        } else {
            Err(format!("excitation window pe_window = {} at step {h} needs more than {MAX_ENTRIES} entries", self.window))
        }
    }

    fn outer(h: f64, phi: &[f64; 4]) -> Matrix4<f64> {
        let v = nalgebra::Vector4::from(*phi);
        v * v.transpose() * h
    }

    /// Add `phi phi^T h` for a step of length `h`, evicting what falls out of the window.
    pub fn push(&mut self, h: f64, phi: [f64; 4]) -> Result<(), String> {
        self.check(h)?;
        if self.len == self.entries.len() {
            self.grow(h);
        }
        let cap = self.entries.len();
        let tail = (self.head + self.len) % cap;
        self.entries[tail] = [h, phi[0], phi[1], phi[2], phi[3]];
        self.len += 1;
        self.covered += h;
        self.sum += Self::outer(h, &phi);
        // Keep the newest entries that fit in the window (at least one).
        while self.len > 1 && self.covered > self.window * (1.0 + 1e-9) {
            let e = self.entries[self.head];
            self.covered -= e[0];
            self.sum -= Self::outer(e[0], &[e[1], e[2], e[3], e[4]]);
            self.head = (self.head + 1) % cap;
            self.len -= 1;
        }
        self.pushes_since_rebuild += 1;
        if self.pushes_since_rebuild >= cap {
            self.rebuild();
        }
        Ok(())
    }

    fn grow(&mut self, h: f64) {
        let new_cap = (self.needed(h) as usize).max(2 * self.entries.len()).clamp(4, MAX_ENTRIES);
        let mut entries = vec![[0.0; 5]; new_cap];
        for (i, slot) in entries.iter_mut().enumerate().take(self.len) {
            *slot = self.entries[(self.head + i) % self.entries.len()];
        }
        self.entries = entries;
        self.head = 0;
    }

    /// Recompute the running sums from the buffer.
    fn rebuild(&mut self) {
        let cap = self.entries.len();
        let mut sum = Matrix4::zeros();
        let mut covered = 0.0;
        for i in 0..self.len {
            let e = self.entries[(self.head + i) % cap];
            sum += Self::outer(e[0], &[e[1], e[2], e[3], e[4]]);
            covered += e[0];
        }
        self.sum = sum;
        self.covered = covered;
        self.pushes_since_rebuild = 0;
    }

    /// Time covered by the entries held.
    pub fn covered(&self) -> f64 {
        self.covered
    }

    /// `(1/T) int phi phi^T` over the window. Before the window has filled, the sum is still
    /// divided by `T` (the definition's integral over `[t-T, t]` with phi = 0 before the start);
    /// if a single step is longer than the window it is divided by that step.
    pub fn normalized(&self) -> Matrix4<f64> {
        self.sum / self.window.max(self.covered)
    }

    /// Smallest eigenvalue of the normalized integral (of its 3x3 block with the bias off).
    pub fn smallest_eigenvalue(&self) -> f64 {
        let m = self.normalized();
        if self.dim == 3 {
            let m3: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
            smallest_eigenvalue_sym3(&m3)
        } else {
            m.symmetric_eigenvalues().min()
        }
    }
}

impl ExcitationWindow {
    /// The ring buffer's indices and sizes are consistent with a window of `window` seconds
    /// in `dim` dimensions (a restored state must not index out of its buffer).
    pub fn check_consistent(&self, window: f64, dim: usize) -> Result<(), String> {
        if self.window.to_bits() != window.to_bits() || self.dim != dim {
            return Err("excitation window differs from the parameters".into());
        }
        let n = self.entries.len();
        if n > MAX_ENTRIES || self.len > n || (n > 0 && self.head >= n) || (n == 0 && self.head != 0) {
            return Err(format!("excitation window indices out of range (head {}, len {}, capacity {n})", self.head, self.len));
        }
        if self.covered < 0.0 {
            return Err("excitation window covers negative time".into());
        }
        Ok(())
    }
}

/// Smallest eigenvalue of a symmetric 3x3 matrix in closed form (the trigonometric solution of
/// the characteristic cubic), polished by Newton steps on `det(A - λI)`. About a fifth of the
/// cost of an iterative decomposition; it runs on every step whose excitation is read, and the
/// result agrees with `symmetric_eigenvalues().min()` to about 1e-15 of the matrix's norm.
/// When the two smallest eigenvalues (nearly) coincide (a rank-deficient window, as at the
/// start of a run), it falls back to the iterative decomposition.
// `!(x > 0.0)` on purpose: NaN takes the same exit as zero.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn smallest_eigenvalue_sym3(m: &Matrix3<f64>) -> f64 {
    let (a, b, c) = (m[(0, 0)], m[(1, 1)], m[(2, 2)]);
    let (d, e, f) = (0.5 * (m[(0, 1)] + m[(1, 0)]), 0.5 * (m[(1, 2)] + m[(2, 1)]), 0.5 * (m[(0, 2)] + m[(2, 0)]));
    let off = d * d + e * e + f * f;
    if off == 0.0 {
        return a.min(b).min(c);
    }
    let q = (a + b + c) / 3.0;
    let (aq, bq, cq) = (a - q, b - q, c - q);
    let p = ((aq * aq + bq * bq + cq * cq + 2.0 * off) / 6.0).sqrt();
    if !(p > 0.0) {
        return q;
    }
    // det((A - qI) / p) / 2, the cosine of three times the angle of the eigenvalues.
    let det = aq * (bq * cq - e * e) - d * (d * cq - e * f) + f * (d * e - bq * f);
    let r = (det / (2.0 * p * p * p)).clamp(-1.0, 1.0);
    if r > 1.0 - 1e-6 {
        // The two smallest eigenvalues (nearly) coincide, where `acos` turns the rounding of
        // `r` into an error of about 1e-8 p: decompose iteratively instead.
        return m.symmetric_eigenvalues().min();
    }
    let phi = r.acos() / 3.0;
    let mut lambda = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    // Newton on g(λ) = det(A - λI); only small corrections are taken (near a double root the
    // derivative vanishes and the closed form is already as good as the data allow).
    for _ in 0..2 {
        let (x, y, z) = (a - lambda, b - lambda, c - lambda);
        let g = x * (y * z - e * e) - d * (d * z - e * f) + f * (d * e - y * f);
        let dg = -((y * z - e * e) + (x * z - f * f) + (x * y - d * d));
        if !(dg.abs() > 0.0) {
            break;
        }
        let step = g / dg;
        if !(step.abs() <= 1e-6 * p) {
            break;
        }
        lambda -= step;
    }
    lambda
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_matches_the_iterative_decomposition() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for case in 0..3000 {
            // Sums of outer products, some nearly rank-deficient, some with scaled columns.
            let mut m = Matrix3::<f64>::zeros();
            let terms = 1 + case % 5;
            let scale = [1.0, 10f64.powi(case % 7 - 3), 25.0];
            for _ in 0..terms {
                let v = nalgebra::Vector3::new(scale[0] * next(), scale[1] * next(), scale[2] * next());
                m += v * v.transpose();
            }
            if case % 11 == 0 {
                m += Matrix3::identity() * 1e-9;
            }
            let expected = m.symmetric_eigenvalues().min();
            let got = smallest_eigenvalue_sym3(&m);
            let norm = m.norm();
            assert!((got - expected).abs() <= 1e-13 * norm, "case {case}: {got} vs {expected} (norm {norm})");
        }
        assert_eq!(smallest_eigenvalue_sym3(&Matrix3::zeros()), 0.0);
        assert_eq!(smallest_eigenvalue_sym3(&Matrix3::from_diagonal(&nalgebra::Vector3::new(3.0, 1.0, 2.0))), 1.0);
        assert!((smallest_eigenvalue_sym3(&(Matrix3::identity() * 2.0)) - 2.0).abs() < 1e-15);
    }

    #[test]
    fn constant_diagonal_excitation() {
        // phi alternating between unit vectors: the mean of phi phi^T is I/4.
        let mut w = ExcitationWindow::new(1.0, 4);
        for k in 0..5000 {
            let mut phi = [0.0; 4];
            phi[k % 4] = 1.0;
            w.push(1e-3, phi).unwrap();
        }
        let m = w.normalized();
        for i in 0..4 {
            assert!((m[(i, i)] - 0.25).abs() < 1e-12, "{}", m[(i, i)]);
        }
        assert!((w.smallest_eigenvalue() - 0.25).abs() < 1e-12);
        assert!((w.covered() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn window_forgets_old_data() {
        let mut w = ExcitationWindow::new(0.3, 3);
        for _ in 0..1000 {
            w.push(1e-3, [1.0, 1.0, 1.0, 0.0]).unwrap();
        }
        assert!(w.smallest_eigenvalue().abs() < 1e-12); // rank one
        for k in 0..600 {
            let mut phi = [0.0; 4];
            phi[k % 3] = 3.0f64.sqrt();
            w.push(1e-3, phi).unwrap();
        }
        // Only the last 300 steps remain: mean of phi phi^T = I.
        assert!((w.smallest_eigenvalue() - 1.0).abs() < 1e-9, "{}", w.smallest_eigenvalue());
    }

    #[test]
    fn variable_steps_and_growth() {
        let mut w = ExcitationWindow::new(1.0, 3);
        w.push(0.1, [1.0, 0.0, 0.0, 0.0]).unwrap(); // sized for 0.1 s steps
        for _ in 0..3000 {
            w.push(1e-3, [1.0, 2.0, 0.0, 0.0]).unwrap();
            w.push(0.5e-3, [0.0, 0.0, 2.0, 0.0]).unwrap();
        }
        let m = w.normalized();
        // The window edge cuts the alternation, so expect the ratios to within one step.
        let (a, b) = (1.0 / 1.5, 0.5 / 1.5);
        assert!((m[(0, 0)] - a).abs() < 2e-3 && (m[(1, 1)] - 4.0 * a).abs() < 8e-3, "{m}");
        assert!((m[(2, 2)] - 4.0 * b).abs() < 4e-3, "{m}");
        assert_eq!(m[(0, 2)], 0.0);
        assert!((w.covered() - 1.0).abs() < 1e-3);
    }

    #[test]
    fn refuses_absurd_windows() {
        let mut w = ExcitationWindow::new(1e3, 3);
        assert!(w.push(1e-6, [1.0; 4]).is_err());
        assert!(w.push(1e-3, [1.0; 4]).is_ok());
    }
}
