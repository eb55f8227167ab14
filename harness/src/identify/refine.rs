//! `identify --refine`: output-error refinement. From the better online estimate, the
//! parameters (`gamma1`, `gamma2`, `b`, `d` with `bias`, `fc` with `friction`) that minimize the simulation error
//! `sum (x - x_sim)^2` of the closed loop over the record, by Levenberg-Marquardt (the
//! `levenberg-marquardt` crate, MINPACK's algorithm on nalgebra).
//!
//! The residual is the validation's simulation run directly on `servo_models`' plant and
//! identifier (the code the two FMUs wrap), without FMI: the same plant start values
//! ([`replay::plant_sets`]), the identifier's PD loop with `adapt = false` and the same
//! settings, the same order of exchange and the same steps, so it gives the validation's
//! `x_sim` (harness/tests/identify.rs checks the sum of squares against the FMU validation's).
//! The record is held in memory (three numbers a sample) since every evaluation replays it.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use rayon::prelude::*;
use serde::Serialize;
use servo_models::{Identifier, IdentifierParams, Plant, PlantParams};

use super::IdentifyError;
use super::data::{ReadOptions, Reader};
use super::replay::PlantEstimate;

/// The recorded samples, and where each part starts.
#[derive(Debug, Default)]
pub struct Record {
    pub t: Vec<f64>,
    pub x: Vec<f64>,
    pub xd: Vec<f64>,
    /// Indices of the first sample of each part.
    pub part_starts: Vec<usize>,
}

impl Record {
    pub fn load(file: &Path, units: &ReadOptions, starts: &[f64]) -> Result<Record, IdentifyError> {
        let mut r = Record::default();
        let mut reader = Reader::open(file, units)?;
        while let Some(s) = reader.next_sample()? {
            if r.part_starts.len() < starts.len() && s.t == starts[r.part_starts.len()] {
                r.part_starts.push(r.t.len());
            }
            r.t.push(s.t);
            r.x.push(s.x);
            r.xd.push(s.xd);
        }
        Ok(r)
    }
}

/// What the closed loop is made of besides the estimate.
#[derive(Debug, Clone)]
pub struct LoopModel {
    pub ident: IdentifierParams,
    pub u_max: f64,
    pub dac_bits: i32,
}

impl LoopModel {
    /// The identifier's parameters with the replay's fixed ones and `sets` (names as in
    /// ServoIdentifier's description, values as `--set` gives them) applied.
    pub fn new(sets: &[(String, String)], u_max: f64, dac_bits: i32) -> Result<LoopModel, IdentifyError> {
        let defaults = serde_json::to_value(IdentifierParams::default()).expect("parameters serialize");
        let serde_json::Value::Object(mut map) = defaults else { unreachable!("a struct serializes to an object") };
        for (name, text) in sets.iter().map(|(n, v)| (n.as_str(), v.as_str())).chain([("reference", "0"), ("track", "0")]) {
            let key = name.to_lowercase();
            let bad = || IdentifyError::Usage(format!("--set {name}={text}: not a value of {name} for the refinement's simulation"));
            let value = match map.get(&key) {
                Some(serde_json::Value::Bool(_)) => serde_json::Value::Bool(matches!(text, "true" | "1")),
                Some(serde_json::Value::Number(n)) if n.is_i64() || n.is_u64() => text.parse::<i64>().map_err(|_| bad())?.into(),
                Some(_) => serde_json::Value::from(text.parse::<f64>().map_err(|_| bad())?),
                // Not a parameter of the loop (an output or a start value the loop does not use).
                None => continue,
            };
            map.insert(key, value);
        }
        let ident = serde_json::from_value(serde_json::Value::Object(map)).map_err(|e| IdentifyError::Output(e.to_string()))?;
        Ok(LoopModel { ident, u_max, dac_bits })
    }

    fn plant(&self, e: &PlantEstimate, x0: f64) -> PlantParams {
        PlantParams {
            gamma1: e.gamma1,
            gamma2: e.gamma2,
            b: e.b,
            x0,
            v0: 0.0,
            counts_per_rev: 0,
            noise_counts: 0.0,
            u_max: self.u_max,
            dac_bits: self.dac_bits,
            coulomb: e.coulomb,
            ..PlantParams::default()
        }
    }

    /// The simulated `x` at every sample: each part from the measured position at rest, the
    /// plant and the identifier's PD loop exchanged as the validation's master does.
    pub fn simulate(&self, rec: &Record, e: &PlantEstimate) -> Result<Vec<f64>, String> {
        let mut out = Vec::with_capacity(rec.t.len());
        for (p, &first) in rec.part_starts.iter().enumerate() {
            let end = rec.part_starts.get(p + 1).copied().unwrap_or(rec.t.len());
            let mut plant = Plant::new(self.plant(e, rec.x[first]))?;
            plant.set_d(e.d);
            let mut ident = Identifier::new(self.ident.clone(), rec.t[first])?;
            ident.set_adapt(false);
            for k in first..end {
                if k > first {
                    let h = rec.t[k] - rec.t[k - 1];
                    plant.step(h)?;
                    ident.step(h)?;
                }
                let x = plant.x_measured();
                ident.set_x(x);
                ident.set_reference_input(rec.xd[k], 0.0, 0.0);
                plant.set_u(ident.outputs().u);
                out.push(x);
            }
        }
        Ok(out)
    }
}

/// A fit of a simulated position to the measured one (in `summary.json`'s `fit` objects).
#[derive(Debug, Clone, Serialize)]
pub struct FitSummary {
    /// `100 (1 - |x - x_sim| / |x - mean x|)`.
    pub percent: f64,
    /// RMS of `x - x_sim` [rad].
    pub rms: f64,
}

/// The refinement's result.
#[derive(Debug, Clone, Serialize)]
pub struct Refined {
    pub gamma1: f64,
    pub gamma2: f64,
    pub b: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub d: Option<f64>,
    /// With the identifier's `friction`: the plant's Coulomb friction [rad/s2], refined from
    /// the starting estimate's (its magnitude: the plant's friction cannot be negative).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fc: Option<f64>,
    /// Standard errors from the Jacobian at the optimum, `sqrt(diag(s^2 (J^T J)^-1))` with
    /// `s^2 = SSE / (n - p)`: those of white residuals.
    pub std: RefinedStd,
    /// The validation fit (filled in by the validation, the same simulation through the FMUs).
    pub fit: Option<FitSummary>,
    /// The fit on `--validate`'s log (`null` without it).
    pub validation_fit: Option<FitSummary>,
    /// The estimate it started from (`ls` or `proposed`); the iterations (Jacobians), the
    /// closed-loop simulations of the record, the time [s] and why it stopped.
    pub start: String,
    pub iterations: usize,
    pub simulations: usize,
    pub seconds: f64,
    pub termination: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct RefinedStd {
    pub gamma1: f64,
    pub gamma2: f64,
    pub b: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub d: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fc: Option<f64>,
}

/// Which parameters besides `gamma1`, `gamma2`, `b` are refined: the identifier's `bias` (the
/// disturbance `d`) and `friction` (the Coulomb friction `fc`), in that order after them.
#[derive(Debug, Clone, Copy, Default)]
pub struct Free {
    pub bias: bool,
    pub friction: bool,
}

impl Free {
    fn d(&self) -> Option<usize> {
        self.bias.then_some(3)
    }

    fn fc(&self) -> Option<usize> {
        self.friction.then_some(3 + self.bias as usize)
    }
}

struct Problem<'a> {
    model: &'a LoopModel,
    rec: &'a Record,
    free: Free,
    params: DVector<f64>,
    residuals: Option<DVector<f64>>,
    simulations: AtomicUsize,
    jacobians: AtomicUsize,
}

impl Problem<'_> {
    fn estimate(&self, p: &DVector<f64>) -> PlantEstimate {
        let at = |i: Option<usize>| i.map_or(0.0, |i| p[i]);
        // |fc|: a step of the optimizer below zero simulates the friction of the same size
        // (the objective is even in fc), not a refusal of the plant.
        PlantEstimate { gamma1: p[0], gamma2: p[1], b: p[2], d: at(self.free.d()), coulomb: at(self.free.fc()).abs() }
    }

    fn residuals_at(&self, p: &DVector<f64>) -> Option<DVector<f64>> {
        self.simulations.fetch_add(1, Ordering::Relaxed);
        let x_sim = self.model.simulate(self.rec, &self.estimate(p)).ok()?;
        let r = DVector::from_iterator(x_sim.len(), self.rec.x.iter().zip(&x_sim).map(|(x, s)| x - s));
        r.iter().all(|v| v.is_finite()).then_some(r)
    }
}

/// The forward-difference step of parameter `p`: large enough that the 12-bit DAC's
/// quantization of the command does not make the difference quotient noise.
fn step_of(p: f64) -> f64 {
    1e-5 * p.abs().max(1e-2)
}

/// The Coulomb friction's step is a thousand times larger: the simulated position depends on
/// `fc` through where the shaft sticks and slips, so the sum of squares is rough at small
/// scales (on unmodelled.csv it rises from fc 2.7113 to 2.7114 while it falls 15 % from 2.7
/// to 2.8); a step of 1e-5 would follow that roughness and stall at the start.
fn friction_step_of(fc: f64) -> f64 {
    1e-2 * fc.abs().max(1e-1)
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, p: &DVector<f64>) {
        self.params = p.clone();
        self.residuals = self.residuals_at(p);
    }

    fn params(&self) -> DVector<f64> {
        self.params.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.residuals.clone()
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let r0 = self.residuals.as_ref()?;
        self.jacobians.fetch_add(1, Ordering::Relaxed);
        // One simulation per parameter, in parallel.
        let columns: Vec<Option<DVector<f64>>> = (0..self.params.len())
            .into_par_iter()
            .map(|i| {
                let h = if Some(i) == self.free.fc() { friction_step_of(self.params[i]) } else { step_of(self.params[i]) };
                let mut p = self.params.clone();
                p[i] += h;
                self.residuals_at(&p).map(|r| (r - r0) / h)
            })
            .collect();
        let columns: Option<Vec<_>> = columns.into_iter().collect();
        Some(DMatrix::from_columns(&columns?))
    }
}

/// Refines `start` (named `label`) on the record; why not when the simulation fails.
pub fn refine(model: &LoopModel, rec: &Record, start: &PlantEstimate, label: &str, free: Free) -> Result<Refined, String> {
    let clock = Instant::now();
    let mut initial = vec![start.gamma1, start.gamma2, start.b];
    if free.bias {
        initial.push(start.d);
    }
    if free.friction {
        initial.push(start.coulomb);
    }
    let mut problem = Problem {
        model,
        rec,
        free,
        params: DVector::zeros(0),
        residuals: None,
        simulations: AtomicUsize::new(0),
        jacobians: AtomicUsize::new(0),
    };
    problem.set_params(&DVector::from_vec(initial));
    if problem.residuals.is_none() {
        return Err(format!("the closed-loop simulation of the {label} estimate does not run to the end of the record"));
    }
    // Relative tolerances of 1e-5 on the sum of squares and the parameters: below the standard
    // errors (1e-4 of the values and more). At 1e-6 the rough objective in fc kept a 60 000-row
    // log with friction iterating 26 times (11.8 s) for changes under one standard error; at 1e-5
    // it stops after 8 (4.6 s). MINPACK's default (1.5e-8) chases digits the data does not hold.
    let (problem, report) = LevenbergMarquardt::new().with_ftol(1e-5).with_xtol(1e-5).minimize(problem);
    let p = problem.params.clone();
    let iterations = problem.jacobians.load(Ordering::Relaxed);
    let r = problem.residuals.clone().ok_or("the refinement ended where the simulation fails")?;
    let j = problem.jacobian().ok_or("no Jacobian at the refined parameters")?;
    let dof = (r.len() as f64 - p.len() as f64).max(1.0);
    let s2 = r.norm_squared() / dof;
    let cov = (j.transpose() * &j).try_inverse().ok_or("the Jacobian at the refined parameters is singular")? * s2;
    let se = |i: usize| cov[(i, i)].max(0.0).sqrt();
    Ok(Refined {
        gamma1: p[0],
        gamma2: p[1],
        b: p[2],
        d: free.d().map(|i| p[i]),
        fc: free.fc().map(|i| p[i].abs()),
        std: RefinedStd { gamma1: se(0), gamma2: se(1), b: se(2), d: free.d().map(se), fc: free.fc().map(se) },
        fit: None,
        validation_fit: None,
        start: label.to_string(),
        iterations,
        simulations: problem.simulations.load(Ordering::Relaxed),
        seconds: clock.elapsed().as_secs_f64(),
        termination: format!("{:?}", report.termination),
    })
}

impl Refined {
    pub fn estimate(&self) -> PlantEstimate {
        PlantEstimate { gamma1: self.gamma1, gamma2: self.gamma2, b: self.b, d: self.d.unwrap_or(0.0), coulomb: self.fc.unwrap_or(0.0) }
    }
}
