//! Many instances in many threads, a long run, and many instantiate/free cycles, all
//! through the C ABI of the real binaries.

use std::time::Instant;

use fmu_abi_tests::*;

/// A closed loop with its own seeds, initialized.
fn seeded_loop<'a>(plant: &'a Fmu, ident: &'a Fmu, index: u32) -> Loop<'a> {
    let l = Loop::new(plant, ident);
    assert_eq!(l.plant.set_int("seed", 100 + index as i32), OK);
    assert_eq!(l.plant.set("noise_counts", 0.5), OK);
    assert_eq!(l.ident.set_int("ref_seed", 12121 + index as i32), OK);
    l.init();
    l
}

/// Appends the bits of the loop's estimates, model position, command and plant position.
fn record(l: &Loop<'_>, digest: &mut Vec<u64>) {
    for name in ["gamma1_hat", "gamma2_hat", "b_hat", "gamma1_ls", "gamma2_ls", "b_ls", "xe", "u"] {
        digest.push(l.ident.get(name).to_bits());
    }
    digest.push(l.plant.get("x_true").to_bits());
}

/// Steps the loops alternately (one step of each in turn) for `seconds`; returns the
/// trajectory digest of each.
fn step_alternately(loops: &mut [Loop<'_>], seconds: f64) -> Vec<Vec<u64>> {
    let steps = (seconds / 1e-3).round() as usize;
    let mut digests = vec![Vec::new(); loops.len()];
    for k in 0..steps {
        for (l, digest) in loops.iter_mut().zip(&mut digests) {
            l.step(1e-3);
            if k % 100 == 99 {
                record(l, digest);
            }
        }
    }
    digests
}

/// One closed loop alone; returns the bits of its trajectory digest.
fn run(plant: &Fmu, ident: &Fmu, index: u32, seconds: f64) -> Vec<u64> {
    step_alternately(&mut [seeded_loop(plant, ident, index)], seconds).remove(0)
}

#[test]
fn sixteen_instances_in_eight_threads_equal_the_same_runs_one_after_another() {
    let (plant, ident) = (Fmu::load("ServoPlant"), Fmu::load("ServoIdentifier"));
    const LOOPS: u32 = 16;
    const THREADS: u32 = 8;
    let seconds = 3.0;
    let sequential: Vec<_> = (0..LOOPS).map(|i| run(&plant, &ident, i, seconds)).collect();
    let all_built = std::sync::Barrier::new(THREADS as usize);
    let mut parallel: Vec<(u32, Vec<u64>)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..THREADS)
            .map(|t| {
                let (plant, ident, all_built) = (&plant, &ident, &all_built);
                s.spawn(move || {
                    // Each thread owns two loops and steps them alternately, and no thread
                    // steps before every thread has built its loops: all 16 instances of each
                    // binary are live at once, side by side in one thread and across threads.
                    let mine: Vec<u32> = (0..LOOPS).filter(|i| i % THREADS == t).collect();
                    let mut loops: Vec<Loop> = mine.iter().map(|&i| seeded_loop(plant, ident, i)).collect();
                    all_built.wait();
                    mine.into_iter().zip(step_alternately(&mut loops, seconds)).collect::<Vec<_>>()
                })
            })
            .collect();
        workers.into_iter().flat_map(|w| w.join().unwrap()).collect()
    });
    parallel.sort_by_key(|(i, _)| *i);
    assert_eq!(parallel.len(), LOOPS as usize);
    for (i, digest) in parallel {
        assert_eq!(digest, sequential[i as usize], "loop {i} differs when run in parallel");
    }
    // Different seeds really gave different runs, so the comparison means something.
    assert_ne!(sequential[0], sequential[1]);
    assert_documented("docs/reliability.md", &format!("{LOOPS} instances of each FMU stepped from {THREADS} threads"));
}

#[test]
fn interleaved_instances_in_one_thread_do_not_share_state() {
    let (plant, ident) = (Fmu::load("ServoPlant"), Fmu::load("ServoIdentifier"));
    let alone = run(&plant, &ident, 3, 1.0);
    let mut loops: Vec<Loop> = (0..4).map(|_| Loop::new(&plant, &ident)).collect();
    for (k, l) in loops.iter().enumerate() {
        assert_eq!(l.plant.set_int("seed", 100 + if k == 2 { 3 } else { 50 + k as i32 }), OK);
        assert_eq!(l.plant.set("noise_counts", 0.5), OK);
        assert_eq!(l.ident.set_int("ref_seed", 12121 + if k == 2 { 3 } else { 50 + k as i32 }), OK);
        l.init();
    }
    let mut digest = Vec::new();
    for k in 0..1000 {
        for l in loops.iter_mut() {
            l.step(1e-3);
        }
        if k % 100 == 99 {
            record(&loops[2], &mut digest);
        }
    }
    assert_eq!(digest, alone);
}

#[test]
fn one_hour_at_one_millisecond_stays_bounded() {
    let (plant, ident) = (Fmu::load("ServoPlant"), Fmu::load("ServoIdentifier"));
    let mut l = Loop::new(&plant, &ident);
    l.init();
    let start = Instant::now();
    let steps = 3_600_000;
    let names = ["gamma1_hat", "gamma2_hat", "b_hat", "gamma1_ls", "gamma2_ls", "b_ls"];
    let truth = [26.0, 10.0, 3.0, 26.0, 10.0, 3.0];
    let mut worst = [0.0f64; 6];
    let (mut max_xe, mut max_eps) = (0.0f64, 0.0f64);
    for k in 0..steps {
        l.step(1e-3);
        if k % 1000 == 999 && k > 60_000 {
            for (j, name) in names.iter().enumerate() {
                let v = l.ident.get(name);
                assert!(v.is_finite(), "{name} = {v} at step {k}");
                worst[j] = worst[j].max(((v - truth[j]) / truth[j]).abs());
            }
            max_xe = max_xe.max(l.ident.get("xe").abs());
            max_eps = max_eps.max(l.ident.get("eps").abs());
            assert!(l.ident.get("excitation").is_finite());
        }
    }
    let mut now = 0.0;
    unsafe { (ident.api.fmi2GetRealStatus)(l.ident.c, fmi2LastSuccessfulTime, &mut now) };
    println!(
        "1 h simulated in {:.1} s; worst relative error after 60 s: {:?}; max |xe| {max_xe:.3} rad, max |eps| {max_eps:.2e} rad; FMU time {now}",
        start.elapsed().as_secs_f64(),
        worst.map(|w| format!("{:.3}%", 100.0 * w))
    );
    // The FMU's clock follows the master's communication points exactly (the master's own
    // sum of 3.6 million steps of 1 ms carries its round-off, about 3e-7 s here).
    assert_eq!(now, l.t);
    assert!((now - 3600.0).abs() < 1e-6, "time drifted to {now}");
    // Bounded, not drifting: every estimate stays within 10 % of the truth for the whole
    // hour after the first minute, the model stays near the plant, and positions stay in
    // the range the reference spans.
    assert!(worst.iter().all(|w| *w < 0.10), "{worst:?}");
    assert!(max_eps < 0.01, "model drifted from the plant: {max_eps}");
    assert!(max_xe < 1.5, "model position unbounded: {max_xe}");
    // The figures docs/reliability.md gives for this run.
    let worst_of_all = worst.iter().fold(0.0f64, |m, w| m.max(*w));
    for figure in [
        format!("(worst {:.1} %)", 100.0 * worst_of_all),
        format!("(max {max_eps:.1e})"),
        format!("(max {max_xe:.3})"),
        format!("({now:.9} s,"),
    ] {
        assert_documented("docs/reliability.md", &figure);
    }
}
