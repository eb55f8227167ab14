//! Behaviour of the identifier at its API: compute-on-demand, state round trips, references,
//! freezing, the excitation monitor, parameter checks and defaults.
#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use servo_models::{ClosedLoop, Identifier, IdentifierOutputs, IdentifierParams, Plant, PlantParams};

fn bits(o: &IdentifierOutputs) -> Vec<u64> {
    let v = serde_json::to_value(o).unwrap();
    v.as_object().unwrap().values().map(|x| if let Some(b) = x.as_bool() { b as u64 } else { x.as_f64().unwrap().to_bits() }).collect()
}

fn ls_std(o: &IdentifierOutputs) -> [f64; 4] {
    [o.gamma1_ls_std, o.gamma2_ls_std, o.b_ls_std, o.d_ls_std]
}

fn loop_for(seconds: f64) -> ClosedLoop {
    let mut cl = ClosedLoop::new(PlantParams::default(), IdentifierParams { bias: true, ..Default::default() }).unwrap();
    cl.d = 0.5;
    for _ in 0..(seconds * 1000.0).round() as usize {
        cl.step(1e-3).unwrap();
    }
    cl
}

#[test]
fn postcard_round_trip_continues_bit_for_bit() {
    let mut original = loop_for(3.0);
    // Both with fresh outputs (not dirty) and right after a step (dirty).
    for read_first in [false, true] {
        if read_first {
            original.sample();
            original.ident.excitation();
        }
        let bytes = postcard::to_allocvec(&original).unwrap();
        let mut restored: ClosedLoop = postcard::from_bytes(&bytes).unwrap();
        let mut a = original.clone();
        for _ in 0..3000 {
            let oa = *a.sample();
            let ob = *restored.sample();
            assert_eq!(bits(&oa), bits(&ob));
            assert_eq!(a.ident.excitation().to_bits(), restored.ident.excitation().to_bits());
            assert_eq!(a.plant.x_true().to_bits(), restored.plant.x_true().to_bits());
            a.step(1e-3).unwrap();
            restored.step(1e-3).unwrap();
        }
        assert_eq!(postcard::to_allocvec(&a).unwrap(), postcard::to_allocvec(&restored).unwrap());
    }
    // The identifier alone, with plant noise on (RNG state in the plant).
    let mut plant = Plant::new(PlantParams { noise_counts: 2.0, ..Default::default() }).unwrap();
    let mut ident = Identifier::new(IdentifierParams::default(), 0.0).unwrap();
    for _ in 0..1500 {
        ident.set_x(plant.x_measured());
        plant.set_u(ident.outputs().u);
        plant.step(1e-3).unwrap();
        ident.step(1e-3).unwrap();
    }
    let mut ident2: Identifier = postcard::from_bytes(&postcard::to_allocvec(&ident).unwrap()).unwrap();
    let mut plant2: Plant = postcard::from_bytes(&postcard::to_allocvec(&plant).unwrap()).unwrap();
    for _ in 0..1500 {
        for (p, i) in [(&mut plant, &mut ident), (&mut plant2, &mut ident2)] {
            i.set_x(p.x_measured());
            p.set_u(i.outputs().u);
            p.step(1e-3).unwrap();
            i.step(1e-3).unwrap();
        }
        assert_eq!(plant.x_measured().to_bits(), plant2.x_measured().to_bits());
    }
    assert_eq!(bits(ident.outputs()), bits(ident2.outputs()));
}

#[test]
fn recomputing_with_changed_inputs_does_not_update_twice() {
    // A master may set x, read, set x again and read again at one communication point: only
    // the last input counts, and the RLS update happens once.
    let mut clean = ClosedLoop::new(PlantParams::default(), IdentifierParams::default()).unwrap();
    let mut fiddled = clean.clone();
    for k in 0..5000 {
        clean.step(1e-3).unwrap();
        fiddled.ident.set_x(0.7 + k as f64 * 1e-4);
        fiddled.ident.outputs();
        fiddled.ident.set_x(-0.2);
        fiddled.ident.set_adapt(false);
        fiddled.ident.outputs();
        fiddled.ident.set_adapt(true);
        fiddled.ident.outputs();
        fiddled.step(1e-3).unwrap();
    }
    assert_eq!(bits(clean.sample()), bits(fiddled.sample()));
}

#[test]
fn step_without_reading_outputs_computes_them() {
    let mut read = ClosedLoop::new(PlantParams::default(), IdentifierParams::default()).unwrap();
    let mut plant = read.plant.clone();
    let mut ident = read.ident.clone();
    for _ in 0..2000 {
        read.step(1e-3).unwrap();
        // Feed the plant the same u (from the read loop) but never read this identifier.
        ident.set_x(plant.x_measured());
        plant.set_u(read.plant.u());
        plant.step(1e-3).unwrap();
        ident.step(1e-3).unwrap();
    }
    assert_eq!(
        bits(read.sample()),
        bits({
            ident.set_x(plant.x_measured());
            ident.outputs()
        })
    );
}

#[test]
fn first_instant_initializes_from_the_current_x() {
    // With the default u_delay = 1 nothing was commanded before the first instant.
    let mut delayed = Identifier::new(IdentifierParams::default(), 0.0).unwrap();
    delayed.set_x(0.3);
    assert_eq!(delayed.outputs().u, 0.0);
    let mut ident = Identifier::new(IdentifierParams { u_delay: 0, ..Default::default() }, 0.0).unwrap();
    ident.set_x(0.3);
    let o = *ident.outputs();
    assert_eq!((o.xe, o.eps, o.v), (0.3, 0.0, 0.0));
    ident.set_x(-0.1);
    let o = *ident.outputs();
    assert_eq!((o.xe, o.eps, o.v), (-0.1, 0.0, 0.0));
    // u = kp (xd - x) with xd the first random step.
    assert!((o.u - 20.0 * (o.xd + 0.1)).abs() < 1e-12);
    assert!(o.xd != 0.0 && o.xd.abs() < 1.0);
    assert_eq!(ident.excitation(), 0.0);
    assert_eq!((o.gamma1_ls, o.gamma1_hat, o.b_ls), (13.0, 13.0, 1.5));
}

#[test]
fn external_and_sine_references() {
    let mut ext = Identifier::new(IdentifierParams { reference: 0, u_delay: 0, ..Default::default() }, 0.0).unwrap();
    ext.set_reference_input(0.2, 0.0, 0.0);
    ext.set_x(0.05);
    let o = *ext.outputs();
    assert_eq!(o.xd, 0.2);
    assert!((o.u - 20.0 * 0.15).abs() < 1e-12);
    assert!((o.e - 0.15).abs() < 1e-15);

    let mut sine = Identifier::new(IdentifierParams { reference: 2, ..Default::default() }, 0.0).unwrap();
    for _ in 0..250 {
        sine.step(1e-3).unwrap();
    }
    let o = *sine.outputs();
    assert!((o.xd - 0.25 * (4.0f64 * 0.25).sin()).abs() < 1e-12);
}

#[test]
fn adapt_false_freezes_both_estimators() {
    let mut cl = loop_for(2.0);
    let before = *cl.sample();
    cl.ident.set_adapt(false);
    // The outputs are the estimates from the data up to the previous instant: the same.
    let frozen = *cl.sample();
    assert_eq!(proposed(&frozen), proposed(&before));
    assert_eq!(ls(&frozen), ls(&before));
    // From this instant on nothing adapts: LS loses this instant's update too.
    for _ in 0..2000 {
        cl.step(1e-3).unwrap();
    }
    let after = *cl.sample();
    assert_eq!(proposed(&after), proposed(&before));
    assert_eq!(ls(&after), ls(&before));
    cl.ident.set_adapt(true);
    cl.step(1e-3).unwrap();
    assert_ne!(ls(cl.sample()), ls(&after));
    assert_ne!(proposed(cl.sample()), proposed(&after));
}

#[test]
fn excitation_monitor() {
    let mut cl = ClosedLoop::new(PlantParams::default(), IdentifierParams::default()).unwrap();
    assert_eq!(cl.ident.excitation(), 0.0);
    for _ in 0..5000 {
        cl.step(1e-3).unwrap();
    }
    let e = cl.ident.excitation();
    println!("excitation after 5 s of random steps: {e:.4e}");
    assert!(e > 1e-4, "{e}");
    assert_eq!(cl.ident.excitation(), e); // cached

    // No excitation: a constant zero reference leaves the loop at rest.
    let still = IdentifierParams { ref_power: 0.0, ..Default::default() };
    let mut cl = ClosedLoop::new(PlantParams::default(), still).unwrap();
    for _ in 0..2000 {
        cl.step(1e-3).unwrap();
    }
    assert!(cl.ident.excitation().abs() < 1e-12);
}

#[test]
fn parameter_validation() {
    let bad = [
        IdentifierParams { u_max: 0.0, ..Default::default() },
        IdentifierParams { dac_bits: 32, ..Default::default() },
        IdentifierParams { filter_a0: 0.0, ..Default::default() },
        IdentifierParams { ls_lambda: 1.5, ..Default::default() },
        IdentifierParams { ls_lambda: 0.0, ..Default::default() },
        IdentifierParams { reference: 3, ..Default::default() },
        IdentifierParams { track: 4, ..Default::default() },
        IdentifierParams { track: 1, b_min: 0.0, ..Default::default() },
        IdentifierParams { track: 3, track_b: 0.0, ..Default::default() },
        IdentifierParams { ref_ts: 0.0, ..Default::default() },
        IdentifierParams { pe_window: -1.0, ..Default::default() },
        IdentifierParams { max_substep: 0.0, ..Default::default() },
        IdentifierParams { gamma_gamma1: -1.0, ..Default::default() },
        IdentifierParams { kp: f64::INFINITY, ..Default::default() },
    ];
    for p in bad {
        assert!(Identifier::new(p.clone(), 0.0).is_err(), "{p:?}");
    }
    assert!(Identifier::new(IdentifierParams::default(), f64::NAN).is_err());
    let mut ok = Identifier::new(IdentifierParams::default(), 0.0).unwrap();
    assert!(ok.step(0.0).is_err());
    assert!(ok.step(f64::NAN).is_err());
    assert!(ok.step(1.0e6).is_err()); // 1e9 substeps
    assert_eq!(ok.time(), 0.0);
    assert!(ok.step(1e-3).is_ok());
}

/// Start values of the parameters in a modelDescription, by a plain scan of the XML.
fn xml_parameters(file: &str) -> Vec<(String, String)> {
    let path = format!("{}/../../modelDescription/{file}", env!("CARGO_MANIFEST_DIR"));
    let xml = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut out = Vec::new();
    for block in xml.split("<ScalarVariable").skip(1) {
        let block = block.split("</ScalarVariable>").next().unwrap();
        if !block.contains("causality=\"parameter\"") {
            continue;
        }
        let attr = |name: &str| {
            let key = format!("{name}=\"");
            let start = block.find(&key).unwrap() + key.len();
            block[start..start + block[start..].find('"').unwrap()].to_string()
        };
        out.push((attr("name"), attr("start")));
    }
    out
}

fn check_defaults<T: serde::Serialize>(defaults: &T, file: &str) {
    let value = serde_json::to_value(defaults).unwrap();
    let fields = value.as_object().unwrap();
    let params = xml_parameters(file);
    assert_eq!(params.len(), fields.len(), "{file}: parameter count");
    for (name, start) in params {
        // Gamma_gamma1 -> gamma_gamma1
        let key = name.replacen("Gamma_", "gamma_", 1);
        let field = fields.get(&key).unwrap_or_else(|| panic!("{file}: no field {key}"));
        let matches = match field {
            serde_json::Value::Bool(b) => start == b.to_string(),
            other => other.as_f64().unwrap() == start.parse::<f64>().unwrap(),
        };
        assert!(matches, "{file}: {name} start {start} vs default {field}");
    }
}

#[test]
fn defaults_are_the_model_description_start_values() {
    check_defaults(&IdentifierParams::default(), "ServoIdentifier.xml");
    check_defaults(&PlantParams::default(), "ServoPlant.xml");
}

#[test]
fn reset_restarts_as_a_new_instance_would() {
    let params = IdentifierParams { bias: true, ..Default::default() };
    let mut cl = loop_for(3.0);
    let initial = *Identifier::new(params.clone(), 0.0).unwrap().outputs();
    assert_ne!(ls(cl.sample()), ls(&initial), "the run has moved the estimates");
    let x = cl.plant.x_measured();
    cl.ident.set_x(x);
    cl.ident.set_reset(true);
    let restarted = *cl.ident.outputs();
    // Both estimators back at their initial values, bit for bit, the spread of LS at zero.
    for (a, b) in [(ls(&restarted), ls(&initial)), (proposed(&restarted), proposed(&initial))] {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
    assert_eq!(ls_std(&restarted), [0.0; 4]);

    // From here on, the same as a new instance started now and fed the same measurements.
    let mut fresh = Identifier::new(params, cl.time()).unwrap();
    fresh.set_x(x);
    assert_eq!(bits(fresh.outputs()), bits(&restarted));
    for k in 0..3000 {
        // Holding reset true has no further effect; falling and rising again restarts anew.
        let x = cl.plant.x_measured();
        cl.ident.set_x(x);
        fresh.set_x(x);
        assert_eq!(bits(cl.ident.outputs()), bits(fresh.outputs()), "step {k}");
        assert_eq!(cl.ident.excitation().to_bits(), fresh.excitation().to_bits(), "step {k}");
        cl.plant.set_u(cl.ident.outputs().u);
        cl.plant.step(1e-3).unwrap();
        cl.ident.step(1e-3).unwrap();
        fresh.step(1e-3).unwrap();
    }
    // The falling edge changes nothing: the whole state is then the new instance's.
    cl.ident.set_reset(false);
    let x = cl.plant.x_measured();
    for ident in [&mut cl.ident, &mut fresh] {
        ident.set_x(x);
        ident.outputs();
    }
    assert_ne!(ls(cl.ident.outputs()), ls(&initial), "the estimators adapt again after the reset");
    assert!(postcard::to_allocvec(&cl.ident).unwrap() == postcard::to_allocvec(&fresh).unwrap(), "states differ");
    cl.ident.set_reset(true);
    assert_eq!(ls(cl.ident.outputs()).map(f64::to_bits), ls(&initial).map(f64::to_bits));
}

#[test]
fn ls_standard_deviations_shrink_over_the_identification_run() {
    let mut cl = ClosedLoop::new(PlantParams::default(), IdentifierParams::default()).unwrap();
    let mut at = Vec::new();
    for k in 1..=20_000 {
        cl.step(1e-3).unwrap();
        if k == 500 || k == 20_000 {
            at.push(ls_std(cl.sample()));
        }
    }
    for i in 0..3 {
        assert!(at[1][i] > 0.0 && at[1][i] < at[0][i], "std[{i}]: {} at 0.5 s, {} at 20 s", at[0][i], at[1][i]);
    }
    assert_eq!(at[1][3], 0.0, "no bias parameter, no spread");
    // The truth lies within a few standard deviations (encoder and DAC noise only).
    let o = *cl.sample();
    for (i, (est, truth)) in ls(&o).iter().zip(TRUTH).enumerate() {
        let std = ls_std(&o)[i];
        assert!((est - truth).abs() < 10.0 * std + 1e-3 * truth, "{i}: {est} +- {std}");
    }
}
