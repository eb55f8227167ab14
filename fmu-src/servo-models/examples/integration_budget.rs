//! The integration accuracy budget: for each candidate `max_substep`, the plant's position error
//! over a 60 s identification run against a 1 µs reference, and the integrator's cost per 1 ms
//! step.
//!
//! The voltages a closed-loop run applies are recorded once (with 0.1 ms substeps, the default
//! when the budget was first measured) and replayed
//! open loop, so every candidate integrates the same input and the error is the integrator's
//! alone (in closed loop the controller would react to it). Scenarios: the identification run
//! of the paper, the same with the constant disturbance 0.5, and with Coulomb friction 0.5.
//!
//! A second table tries schemes of fewer stages than RK4, at one step per 1 ms communication
//! step (the fewest any integrator can take there, since the input changes at every point):
//! the explicit midpoint rule (2 stages) and Kutta's third-order rule (3 stages). Fewer stages
//! would be cheaper only if the accuracy held.
//!
//! `cargo run --release -p servo-models --example integration_budget` prints the table;
//! `... -- --loop SUBSTEP` runs only the 60 s closed loop with `max_substep = SUBSTEP` on both
//! sides (for `valgrind --tool=callgrind`, whose instruction counts do not depend on the load).

use std::time::Instant;

use servo_models::rk4::{self, ServoCoefficients};
use servo_models::{ClosedLoop, IdentifierParams, Plant, PlantParams};

const STEPS: usize = 60_000;
const H: f64 = 1e-3;
const REFERENCE_SUBSTEP: f64 = 1e-6;
const CANDIDATES: [f64; 5] = [1e-4, 2e-4, 2.5e-4, 5e-4, 1e-3];

struct Scenario {
    name: &'static str,
    d: f64,
    coulomb: f64,
    /// Power of the random-step reference (0.00225 in the identification run).
    ref_power: f64,
}

const SCENARIOS: [Scenario; 4] = [
    Scenario { name: "identify", d: 0.0, coulomb: 0.0, ref_power: 0.00225 },
    Scenario { name: "d = 0.5", d: 0.5, coulomb: 0.0, ref_power: 0.00225 },
    Scenario { name: "coulomb 0.5", d: 0.0, coulomb: 0.5, ref_power: 0.00225 },
    Scenario { name: "fast: 10x the reference's amplitude", d: 0.0, coulomb: 0.0, ref_power: 0.225 },
];

fn plant_params(s: &Scenario, max_substep: f64) -> PlantParams {
    PlantParams { coulomb: s.coulomb, max_substep, ..Default::default() }
}

/// The applied voltages of the 60 s closed-loop run (after the DAC), one per step.
fn record_voltages(s: &Scenario) -> Vec<f64> {
    let ident = IdentifierParams { ref_power: s.ref_power, ..Default::default() };
    let mut cl = ClosedLoop::new(plant_params(s, 1e-4), ident).unwrap();
    cl.d = s.d;
    (0..STEPS)
        .map(|_| {
            cl.step(H).unwrap();
            cl.plant.u_applied()
        })
        .collect()
}

/// Open-loop replay: the true `[x, v]` after every step. `u_applied` is already quantized, so
/// the replay's DAC is off.
fn replay(s: &Scenario, voltages: &[f64], max_substep: f64) -> Vec<[f64; 2]> {
    let mut p = Plant::new(PlantParams { dac_bits: 0, ..plant_params(s, max_substep) }).unwrap();
    p.set_d(s.d);
    voltages
        .iter()
        .map(|&u| {
            p.set_u(u);
            p.step(H).unwrap();
            [p.x_true(), p.v_true()]
        })
        .collect()
}

/// Median wall time of `rk4::integrate` per 1 ms step over the recorded voltages, from rest,
/// over interleaved repeats (the caller interleaves candidates).
fn integrate_ns(c: &ServoCoefficients, d: f64, voltages: &[f64], n: u64) -> f64 {
    let start = Instant::now();
    let mut state = [0.0, 0.0];
    for &u in voltages {
        state = rk4::integrate(c, std::hint::black_box(state), u, d, H, n);
    }
    std::hint::black_box(state);
    start.elapsed().as_nanos() as f64 / voltages.len() as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Explicit Runge–Kutta schemes with fewer stages than RK4, written out plainly (each stage
/// evaluates `sin`): only their accuracy is in question.
#[derive(Clone, Copy)]
enum FewerStages {
    /// The explicit midpoint rule, second order.
    Midpoint,
    /// Kutta's third-order rule.
    Kutta3,
}

impl FewerStages {
    fn name(self) -> &'static str {
        match self {
            FewerStages::Midpoint => "midpoint (2 stages, order 2)",
            FewerStages::Kutta3 => "Kutta (3 stages, order 3)",
        }
    }

    /// One step of `h` from `[x, v]` with `u` and `d` held.
    fn step(self, c: &ServoCoefficients, [x, v]: [f64; 2], u: f64, d: f64, h: f64) -> [f64; 2] {
        let f = |x: f64, v: f64| [v, c.acceleration(x, v, u, d)];
        let k1 = f(x, v);
        let k2 = f(x + 0.5 * h * k1[0], v + 0.5 * h * k1[1]);
        match self {
            FewerStages::Midpoint => [x + h * k2[0], v + h * k2[1]],
            FewerStages::Kutta3 => {
                let k3 = f(x + h * (2.0 * k2[0] - k1[0]), v + h * (2.0 * k2[1] - k1[1]));
                [x + h / 6.0 * (k1[0] + 4.0 * k2[0] + k3[0]), v + h / 6.0 * (k1[1] + 4.0 * k2[1] + k3[1])]
            }
        }
    }
}

/// The largest position and velocity errors of a run against the reference.
fn max_errors(run: impl Iterator<Item = [f64; 2]>, reference: &[[f64; 2]]) -> (f64, f64) {
    run.zip(reference).fold((0.0f64, 0.0f64), |(ex, ev), (a, r)| (ex.max((a[0] - r[0]).abs()), ev.max((a[1] - r[1]).abs())))
}

fn fewer_stages_table() {
    println!("\nSchemes with fewer stages, one step per 1 ms communication step");
    println!("\n| scenario | scheme | max |x - x_ref| (rad) | max |v - v_ref| (rad/s) |");
    println!("|---|---|---|---|");
    for s in &SCENARIOS {
        let voltages = record_voltages(s);
        let reference = replay(s, &voltages, REFERENCE_SUBSTEP);
        let c = plant_params(s, H).coefficients();
        for scheme in [FewerStages::Midpoint, FewerStages::Kutta3] {
            let mut state = [0.0, 0.0];
            let run = voltages.iter().map(|&u| {
                state = scheme.step(&c, state, u, s.d, H);
                state
            });
            let (ex, ev) = max_errors(run, &reference);
            println!("| {} | {} | {ex:.2e} | {ev:.2e} |", s.name, scheme.name());
        }
    }
}

fn accuracy_table() {
    println!("| scenario | max_substep | max |x - x_ref| (rad) | max |v - v_ref| (rad/s) | max |v| |");
    println!("|---|---|---|---|---|");
    for s in &SCENARIOS {
        let voltages = record_voltages(s);
        let reference = replay(s, &voltages, REFERENCE_SUBSTEP);
        let v_max = reference.iter().fold(0.0f64, |m, r| m.max(r[1].abs()));
        for &m in &CANDIDATES {
            let (ex, ev) = max_errors(replay(s, &voltages, m).into_iter(), &reference);
            println!("| {} | {m:e} | {ex:.2e} | {ev:.2e} | {v_max:.2} |", s.name);
        }
    }
}

fn cost_table(s: &Scenario, repeats: usize) {
    let voltages = record_voltages(s);
    let c = plant_params(s, 1e-4).coefficients();
    let counts: Vec<u64> = CANDIDATES.iter().map(|&m| rk4::substep_count(H, m).unwrap()).collect();
    let mut samples = vec![Vec::new(); counts.len()];
    for _ in 0..repeats {
        for (i, &n) in counts.iter().enumerate() {
            samples[i].push(integrate_ns(&c, s.d, &voltages, n));
        }
    }
    println!("\n{}: `rk4::integrate` from rest over the run's voltages", s.name);
    println!("\n| max_substep | substeps per 1 ms | ns per step (median of {repeats}; min - max) |");
    println!("|---|---|---|");
    for ((m, n), v) in CANDIDATES.iter().zip(&counts).zip(samples) {
        let (lo, hi) = (v.iter().cloned().fold(f64::MAX, f64::min), v.iter().cloned().fold(0.0, f64::max));
        println!("| {m:e} | {n} | {:.1} ({lo:.1} - {hi:.1}) |", median(v));
    }
}

/// The 60 s closed loop of the identification run with `max_substep` on both sides.
fn closed_loop(max_substep: f64) {
    let ident = IdentifierParams { max_substep, ..Default::default() };
    let mut cl = ClosedLoop::new(PlantParams { max_substep, ..Default::default() }, ident).unwrap();
    for _ in 0..STEPS {
        cl.step(H).unwrap();
    }
    println!("x_true at 60 s: {:e}, gamma1_hat {}", cl.plant.x_true(), cl.ident.theta_hat()[0]);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.as_slice() {
        [flag, m] if flag == "--loop" => closed_loop(m.parse().expect("--loop SUBSTEP")),
        [] => {
            accuracy_table();
            fewer_stages_table();
            cost_table(&SCENARIOS[0], 7);
            cost_table(&SCENARIOS[3], 7);
        }
        _ => panic!("usage: integration_budget [--loop SUBSTEP]"),
    }
}
