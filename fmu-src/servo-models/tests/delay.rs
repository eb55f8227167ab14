//! Masters that step first and exchange connections afterwards (Jacobi, as fmpy's SSP runner
//! and ecos do) hand the plant a `u` computed before the new `x` arrived. With `u_delay = 1`
//! the identifier accounts for that one-step delay on both sides of its comparison.

use servo_models::{Identifier, IdentifierParams, Plant, PlantParams};

const TRUTH: [f64; 3] = [26.0, 10.0, 3.0];

#[derive(Clone, Copy, PartialEq)]
enum Order {
    /// Set x, read u, set the plant's u, step both (what the ModelStructure asks for).
    Sequential,
    /// Read every output first, then set every input, then step both.
    Jacobi,
}

/// Runs 60 s at 1 ms; returns the trajectory bits and the means over the last 10 s of the
/// estimates `[proposed g1, g2, b, LS g1, g2, b]`.
fn run(order: Order, u_delay: i32) -> (Vec<u64>, [f64; 6]) {
    let mut plant = Plant::new(PlantParams::default()).unwrap();
    let mut ident = Identifier::new(IdentifierParams { u_delay, ..Default::default() }, 0.0).unwrap();
    let (h, steps) = (1e-3, 60_000);
    let mut trace = Vec::with_capacity(steps);
    let mut sums = [0.0; 6];
    for k in 0..steps {
        let u = match order {
            Order::Sequential => {
                ident.set_x(plant.x_measured());
                ident.outputs().u
            }
            Order::Jacobi => {
                let u = ident.outputs().u; // computed with the previous x
                ident.set_x(plant.x_measured());
                u
            }
        };
        plant.set_u(u);
        plant.step(h).unwrap();
        ident.step(h).unwrap();
        trace.push(plant.x_true().to_bits());
        if k >= 50_000 {
            // Read the estimates at t_{k+1} from a copy, so that the run itself keeps the
            // order under test.
            let mut probe = ident.clone();
            probe.set_x(plant.x_measured());
            let o = *probe.outputs();
            for (sum, v) in sums.iter_mut().zip([o.gamma1_hat, o.gamma2_hat, o.b_hat, o.gamma1_ls, o.gamma2_ls, o.b_ls]) {
                *sum += v / 10_000.0;
            }
        }
    }
    (trace, sums)
}

fn worst_error(means: &[f64; 6]) -> (f64, f64) {
    let rel = |i: usize| ((means[i] - TRUTH[i % 3]) / TRUTH[i % 3]).abs();
    ((0..3).map(rel).fold(0.0, f64::max), (3..6).map(rel).fold(0.0, f64::max))
}

#[test]
fn a_jacobi_master_biases_the_estimates_without_the_delay_option() {
    let (_, means) = run(Order::Jacobi, 0);
    let (proposed, ls) = worst_error(&means);
    println!("Jacobi, u_delay = 0: worst relative error of the 10 s means: proposed {proposed:.4}, LS {ls:.4}");
    assert!(proposed > 0.01, "the delay was expected to bias the proposed estimates: {means:?}");
}

#[test]
fn with_u_delay_1_jacobi_and_sequential_masters_give_the_same_run_and_unbiased_estimates() {
    let (sequential, means_s) = run(Order::Sequential, 1);
    let (jacobi, means_j) = run(Order::Jacobi, 1);
    assert!(sequential == jacobi, "u no longer depends on x at the same instant, so the order must not matter");
    assert_eq!(means_s.map(f64::to_bits), means_j.map(f64::to_bits));
    let (proposed, ls) = worst_error(&means_j);
    println!("Jacobi, u_delay = 1: worst relative error of the 10 s means: proposed {proposed:.4}, LS {ls:.4}; {means_j:.4?}");
    assert!(proposed < 0.005, "{means_j:?}");
    assert!(ls < 0.001, "{means_j:?}");
}
