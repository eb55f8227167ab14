//! Excitation monitor (the paper's Definition 1): the smallest eigenvalue of
//! `(1/T) int_{t-T}^{t} phi phi^T`, with `phi` the identifier's regressor and `T = pe_window`.
//!
//! The integral is a running sum over a ring buffer of `(h_j, phi_j)`, so adding and evicting
//! a step is O(1) and allocation-free once the buffer has its size (allocated at the first
//! step for `pe_window / h` entries; it only grows if the step size later shrinks).
//!
//! Round-off from the add/subtract pairs must not accumulate over a long run, and no single
//! step may pay for preventing it (a real-time host sees the slowest step): the sum is held in
//! two parts. `new` takes every pushed entry (additions only); `old` holds the entries of the
//! previous epoch that are still in the window and loses them one by one as they are evicted
//! (subtractions only). When the last entry of `old` is evicted, `old` (by then zero up to the
//! round-off of one window's operations) is dropped and `new` becomes `old`. So every figure
//! carries the round-off of at most two windows of operations, at the same cost at every step.
//! (It replaces a rebuild of the sum from the buffer once per buffer length, which made one
//! step in a thousand about 20 times slower than the others.)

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
    /// The current epoch's entries: `sum(h phi phi^T)` and `sum(h)`.
    new: Matrix4<f64>,
    covered_new: f64,
    /// The previous epoch's entries still held, the oldest `old_len` of the buffer.
    old: Matrix4<f64>,
    covered_old: f64,
    old_len: usize,
}

impl ExcitationWindow {
    pub fn new(window: f64, dim: usize) -> Self {
        assert!(dim == 3 || dim == 4);
        ExcitationWindow {
            window,
            dim,
            entries: Vec::new(),
            head: 0,
            len: 0,
            new: Matrix4::zeros(),
            covered_new: 0.0,
            old: Matrix4::zeros(),
            covered_old: 0.0,
            old_len: 0,
        }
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

    /// `sum += (phi phi^T) w` over the window's `dim` dimensions, entry by entry as
    /// `(phi_i phi_j) w`, what `v * v.transpose() * w` gives, without its temporary matrices
    /// (a subtraction is `w = -h`: `a + p (-h)` is `a - p h` bit for bit). The upper triangle
    /// is computed and mirrored: the two triangles hold the same sums of the same products. With
    /// the bias off, the fourth row and column stay zero, as the products of its zero
    /// regressor would have kept them.
    #[inline(always)]
    fn add_outer(sum: &mut Matrix4<f64>, dim: usize, w: f64, phi: &[f64; 4]) {
        if dim == 3 { Self::add_outer_in::<3>(sum, w, phi) } else { Self::add_outer_in::<4>(sum, w, phi) }
    }

    /// [`Self::add_outer`] over `DIM` dimensions (a constant, so the loops unroll).
    #[inline(always)]
    fn add_outer_in<const DIM: usize>(sum: &mut Matrix4<f64>, w: f64, phi: &[f64; 4]) {
        for j in 0..DIM {
            for i in 0..=j {
                let entry = sum[(i, j)] + (phi[i] * phi[j]) * w;
                sum[(i, j)] = entry;
                sum[(j, i)] = entry;
            }
        }
    }

    /// `index` (below twice the capacity) as a position in the ring buffer, without a division.
    #[inline(always)]
    fn wrapped(index: usize, capacity: usize) -> usize {
        if index >= capacity { index - capacity } else { index }
    }

    /// Add `phi phi^T h` for a step of length `h`, evicting what falls out of the window.
    pub fn push(&mut self, h: f64, phi: [f64; 4]) -> Result<(), String> {
        self.check(h)?;
        if self.len == self.entries.len() {
            self.grow(h);
        }
        let cap = self.entries.len();
        // head < cap and len < cap here.
        let tail = Self::wrapped(self.head + self.len, cap);
        self.entries[tail] = [h, phi[0], phi[1], phi[2], phi[3]];
        self.len += 1;
        self.covered_new += h;
        Self::add_outer(&mut self.new, self.dim, h, &phi);
        // Keep the newest entries that fit in the window (at least one).
        while self.len > 1 && self.covered() > self.window * (1.0 + 1e-9) {
            if self.old_len == 0 {
                self.next_epoch();
            }
            let e = self.entries[self.head];
            self.covered_old -= e[0];
            Self::add_outer(&mut self.old, self.dim, -e[0], &[e[1], e[2], e[3], e[4]]);
            self.old_len -= 1;
            self.head = Self::wrapped(self.head + 1, cap);
            self.len -= 1;
        }
        Ok(())
    }

    /// The previous epoch's entries are all evicted: its sums are dropped, and the current
    /// epoch's entries (every entry held) become the previous epoch.
    fn next_epoch(&mut self) {
        (self.old, self.covered_old, self.old_len) = (self.new, self.covered_new, self.len);
        (self.new, self.covered_new) = (Matrix4::zeros(), 0.0);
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

    /// Time covered by the entries held.
    pub fn covered(&self) -> f64 {
        self.covered_old + self.covered_new
    }

    /// `(1/T) int phi phi^T` over the window. Before the window has filled, the sum is still
    /// divided by `T` (the definition's integral over `[t-T, t]` with phi = 0 before the start);
    /// if a single step is longer than the window it is divided by that step.
    pub fn normalized(&self) -> Matrix4<f64> {
        (self.old + self.new) / self.window.max(self.covered())
    }

    /// Smallest eigenvalue of the normalized integral (of its 3x3 block with the bias off).
    pub fn smallest_eigenvalue(&self) -> f64 {
        if self.dim == 3 {
            // The block alone, its eigenvalue scaled (one division instead of nine).
            let scale = self.window.max(self.covered());
            let m3 = Matrix3::from_fn(|i, j| self.old[(i, j)] + self.new[(i, j)]);
            smallest_eigenvalue_sym3(&m3) / scale
        } else {
            self.normalized().symmetric_eigenvalues().min()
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
        if self.old_len > self.len {
            return Err(format!("excitation window: {} entries of the previous epoch in {} held", self.old_len, self.len));
        }
        if self.covered() < 0.0 {
            return Err("excitation window covers negative time".into());
        }
        self.check_current_epoch()
    }

    /// The current epoch's sums are those of its entries (the newest `len - old_len`), to the
    /// bit: they were built by the same additions from zero in the same order, so a restored
    /// state whose sums disagree with its entries would report an excitation no run gives. The
    /// previous epoch's sums cannot be checked so: they have lost the entries evicted since.
    fn check_current_epoch(&self) -> Result<(), String> {
        // head < capacity and len <= capacity (checked before), so head + i < 2 capacity.
        let (mut sum, mut covered) = (Matrix4::zeros(), 0.0);
        for i in self.old_len..self.len {
            let e = self.entries[Self::wrapped(self.head + i, self.entries.len())];
            covered += e[0];
            Self::add_outer(&mut sum, self.dim, e[0], &[e[1], e[2], e[3], e[4]]);
        }
        if covered.to_bits() != self.covered_new.to_bits() || sum.map(f64::to_bits) != self.new.map(f64::to_bits) {
            return Err(format!("excitation window: the sums of the current epoch disagree with its {} entries", self.len - self.old_len));
        }
        Ok(())
    }
}

/// Smallest eigenvalue of a symmetric 3x3 matrix in closed form, the trigonometric solution
/// of the characteristic cubic with its cosine root taken from a polynomial
/// ([`smallest_cosine_root`]), polished by a Newton step on `det(A - λI)`. It runs on every
/// step whose excitation is read, where `acos` and `cos` in a row were the longest chain of
/// the step; the result agrees with `symmetric_eigenvalues().min()` to about 1e-15 of the
/// matrix's norm. When the two smallest eigenvalues (nearly) coincide (a rank-deficient
/// window, as at the start of a run), it falls back to the iterative decomposition.
// `!(x > 0.0)` on purpose: NaN takes the same exit as zero.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn smallest_eigenvalue_sym3(m: &Matrix3<f64>) -> f64 {
    let (a, b, c) = (m[(0, 0)], m[(1, 1)], m[(2, 2)]);
    let (d, e, f) = (0.5 * (m[(0, 1)] + m[(1, 0)]), 0.5 * (m[(1, 2)] + m[(2, 1)]), 0.5 * (m[(0, 2)] + m[(2, 0)]));
    let off = d * d + e * e + f * f;
    if off == 0.0 {
        return a.min(b).min(c);
    }
    // det(A - sI) and its derivative in s: at q for the cubic's angle, at the root's estimate
    // for the Newton step.
    let shifted = |s: f64| {
        let (x, y, z) = (a - s, b - s, c - s);
        let det = x * (y * z - e * e) - d * (d * z - e * f) + f * (d * e - y * f);
        (det, -((y * z - e * e) + (x * z - f * f) + (x * y - d * d)))
    };
    let q = (a + b + c) / 3.0;
    let (aq, bq, cq) = (a - q, b - q, c - q);
    let p = ((aq * aq + bq * bq + cq * cq + 2.0 * off) / 6.0).sqrt();
    if !(p > 0.0) {
        return q;
    }
    // det((A - qI) / p) / 2, the cosine of three times the angle of the eigenvalues.
    let (det, _) = shifted(q);
    let r = (det / (2.0 * p * p * p)).clamp(-1.0, 1.0);
    if r > 1.0 - 1e-6 {
        // The two smallest eigenvalues (nearly) coincide, where the cosine root is
        // ill-conditioned (an error of about 1e-8 p): decompose iteratively instead.
        return m.symmetric_eigenvalues().min();
    }
    let lambda = q + 2.0 * p * smallest_cosine_root(r);
    // Newton on g(λ) = det(A - λI). The root is within 6e-13 p; the second smallest
    // eigenvalue is at least 1.6e-3 p above it (r <= 1 - 1e-6), so one step leaves an error
    // of at most 3e-22 p, below the rounding of g. Only a small correction is taken (near a
    // double root the derivative vanishes and the closed form is already as good as the data
    // allow).
    let (g, dg) = shifted(lambda);
    let step = g / dg;
    if dg.abs() > 0.0 && step.abs() <= 1e-6 * p { lambda - step } else { lambda }
}

/// Coefficients of [`smallest_cosine_root`] in `x = sqrt(2) sqrt(1 - r) - 1`, from
/// `scripts/fit_excitation_root.py` (Chebyshev interpolation of degree 13; largest error of
/// the float64 evaluation 2.8e-13 over the whole range).
const SMALLEST_COSINE_ROOT: [f64; 14] = [
    -0.7660444431187792,
    -0.24740906632291382,
    0.015509188417026426,
    -0.002466352809208234,
    0.0005041250009004247,
    -0.00011642554632729524,
    2.8918095510024572e-05,
    -7.540524037979716e-06,
    2.041042173757539e-06,
    -5.657088181011828e-07,
    1.5218004541495552e-07,
    -4.364321184587587e-08,
    1.8382904400712453e-08,
    -5.445417430355359e-09,
];

/// The smallest root of `4c³ - 3c = r` for `r` in `[-1, 1]`: `cos((acos r + 2π) / 3)`, to
/// 3e-13. In `s = sqrt(1 - r)` the root is smooth over the whole range (the double root at
/// `r = 1` unfolds), so a polynomial in `s` replaces the two library calls; evaluated in
/// Estrin's scheme, whose chain of dependent operations is 5 deep instead of Horner's 13.
#[inline]
fn smallest_cosine_root(r: f64) -> f64 {
    let x = (1.0 - r).sqrt() * std::f64::consts::SQRT_2 - 1.0;
    let k = &SMALLEST_COSINE_ROOT;
    let (x2, pair) = (x * x, |i: usize| k[i] + k[i + 1] * x);
    let (x4, quad) = (x2 * x2, |i: usize| pair(i) + pair(i + 2) * x2);
    let x8 = x4 * x4;
    let low = quad(0) + quad(4) * x4;
    let high = quad(8) + pair(12) * x4;
    low + high * x8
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
        let mut largest = 0.0f64;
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
            largest = largest.max((got - expected).abs() / norm);
        }
        println!("largest difference from the decomposition: {largest:.1e} of the norm");
        assert_eq!(smallest_eigenvalue_sym3(&Matrix3::zeros()), 0.0);
        assert_eq!(smallest_eigenvalue_sym3(&Matrix3::from_diagonal(&nalgebra::Vector3::new(3.0, 1.0, 2.0))), 1.0);
        assert!((smallest_eigenvalue_sym3(&(Matrix3::identity() * 2.0)) - 2.0).abs() < 1e-15);
    }

    /// The polynomial root against the trigonometric formula over the whole range, densest
    /// near the double root at r = 1.
    #[test]
    fn cosine_root_matches_the_trigonometric_formula() {
        let mut largest = 0.0f64;
        for k in 0..=200_000 {
            let u = k as f64 / 200_000.0;
            for r in [2.0 * u - 1.0, 1.0 - u.powi(4)] {
                let expected = ((r.acos() + 2.0 * std::f64::consts::PI) / 3.0).cos();
                largest = largest.max((smallest_cosine_root(r) - expected).abs());
            }
        }
        assert!(largest <= 4e-13, "largest error {largest:e}");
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
    fn running_sum_does_not_drift_over_a_long_run() {
        // 200 windows of pseudo-random regressors, the first window a million times larger:
        // the running sum agrees with the sum of the entries held, recomputed from scratch (a
        // sum that only adds and subtracts would keep the round-off of the large entries,
        // about 1e-10 here, for ever).
        let mut w = ExcitationWindow::new(1.0, 4);
        let mut state = 12345u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for k in 0..200_000 {
            let scale = if k < 1000 { 1e6 } else { 1.0 };
            w.push(1e-3, [scale * next(), next(), 1e-3 * next(), next()]).unwrap();
        }
        let cap = w.entries.len();
        let mut fresh = Matrix4::zeros();
        for i in 0..w.len {
            let e = w.entries[(w.head + i) % cap];
            let phi = nalgebra::Vector4::new(e[1], e[2], e[3], e[4]);
            fresh += phi * phi.transpose() * e[0];
        }
        let err = (w.old + w.new - fresh).abs().max();
        assert!(err <= 1e-12 * fresh.abs().max(), "running sum off by {err:e} of {:e}", fresh.abs().max());
        assert!(w.old_len <= w.len && (w.covered() - 1.0).abs() < 1e-9, "{} {}", w.old_len, w.covered());
    }

    /// The entry-by-entry update adds exactly what `(phi phi^T) h` in nalgebra adds.
    #[test]
    fn running_sum_is_the_outer_products_bit_for_bit() {
        for dim in [3, 4] {
            let mut w = ExcitationWindow::new(10.0, dim);
            let mut expected = Matrix4::zeros();
            for k in 0..500 {
                let x = k as f64 * 0.37;
                // With the bias off the identifier pushes a zero fourth regressor.
                let bias = if dim == 3 || k % 7 == 0 { 0.0 } else { -1.0 };
                let phi = [x.sin(), -x.cos() * 3.0, 1e-3 * x, bias];
                w.push(1e-3, phi).unwrap();
                let v = nalgebra::Vector4::from(phi);
                expected += v * v.transpose() * 1e-3;
            }
            assert_eq!(w.old_len, 0);
            assert_eq!(w.new.map(f64::to_bits), expected.map(f64::to_bits), "dim {dim}");
        }
    }

    /// The current epoch's sums are checked against its entries to the bit, before and after
    /// the epochs turn over (and with the buffer wrapped); one flipped bit is refused.
    #[test]
    fn a_window_whose_current_sums_disagree_with_its_entries_is_refused() {
        for (steps, dim) in [(3, 3), (700, 4), (2_345, 3)] {
            let mut w = ExcitationWindow::new(1.0, dim);
            for k in 0..steps {
                let x = k as f64 * 0.01;
                w.push(1e-3, [x.sin(), x.cos(), 0.1 * x, if dim == 4 { -1.0 } else { 0.0 }]).unwrap();
            }
            w.check_consistent(1.0, dim).unwrap();
            for (i, j) in [(0, 0), (0, 2), (2, 1)] {
                let mut bad = w.clone();
                bad.new[(i, j)] = f64::from_bits(bad.new[(i, j)].to_bits() ^ 1);
                assert!(bad.check_consistent(1.0, dim).unwrap_err().contains("current epoch"), "{steps} steps, ({i}, {j})");
            }
            let mut bad = w.clone();
            bad.covered_new = f64::from_bits(bad.covered_new.to_bits() ^ 1);
            assert!(bad.check_consistent(1.0, dim).is_err(), "{steps} steps, covered");
        }
    }

    #[test]
    fn refuses_absurd_windows() {
        let mut w = ExcitationWindow::new(1e3, 3);
        assert!(w.push(1e-6, [1.0; 4]).is_err());
        assert!(w.push(1e-3, [1.0; 4]).is_ok());
    }
}
