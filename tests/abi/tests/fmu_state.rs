//! Serialized FMU states through the C ABI: round trips continue bit for bit; truncated,
//! corrupted, foreign and other-version bytes are refused with a message; and a mutation
//! fuzzer over the decoder (with the checksum repaired, so the decoder itself is reached)
//! never crashes the FMU and never installs a state the model cannot continue from.

use std::ffi::c_char;
use std::time::Instant;

use fmu_abi_tests::*;
use servo_models::rng::SplitMix64;

fn serialize(r: &Raw<'_>) -> Vec<u8> {
    r.serialize_state()
}

/// Deserializes and, when accepted, installs the state; returns the status of each call.
fn restore(r: &Raw<'_>, bytes: &[u8]) -> i32 {
    let a = &r.fmu.api;
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    unsafe {
        let status = (a.fmi2DeSerializeFMUstate)(r.c, bytes.as_ptr() as *const c_char, bytes.len(), &mut state);
        if status != OK {
            assert!(state.is_null(), "a refused state must not be handed out");
            return status;
        }
        let set = (a.fmi2SetFMUstate)(r.c, state);
        assert_eq!((a.fmi2FreeFMUstate)(r.c, &mut state), OK);
        set
    }
}

fn reseal(bytes: &mut [u8]) {
    // The layout's last four bytes are the CRC-32 of everything before them.
    let n = bytes.len() - 4;
    let crc = crc32(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

fn run_loop(l: &mut Loop<'_>, steps: usize) -> Vec<u64> {
    let mut trace = Vec::with_capacity(steps * 3);
    for _ in 0..steps {
        l.step(1e-3);
        trace.push(l.plant.get("x_true").to_bits());
        trace.push(l.ident.get("gamma1_hat").to_bits());
        trace.push(l.ident.get("b_ls").to_bits());
    }
    trace
}

#[test]
fn a_deserialized_state_continues_bit_for_bit() {
    let (p, i) = (Fmu::load("ServoPlant"), Fmu::load("ServoIdentifier"));
    let mut a = Loop::new(&p, &i);
    a.init();
    run_loop(&mut a, 2000);
    let saved = (serialize(&a.plant), serialize(&a.ident));
    let reference = run_loop(&mut a, 2000);

    let mut b = Loop::new(&p, &i);
    b.init();
    assert_eq!(restore(&b.plant, &saved.0), OK);
    assert_eq!(restore(&b.ident, &saved.1), OK);
    b.t = 2.0;
    // The loop's own clock is re-derived the way a master would: from the restored FMU.
    let mut now = 0.0;
    unsafe { (i.api.fmi2GetRealStatus)(b.ident.c, fmi2LastSuccessfulTime, &mut now) };
    b.t = now;
    assert_eq!(run_loop(&mut b, 2000), reference);
}

#[test]
fn truncated_corrupted_foreign_and_other_version_states_are_refused() {
    let (p, i) = (Fmu::load("ServoPlant"), Fmu::load("ServoIdentifier"));
    let mut l = Loop::new(&p, &i);
    l.init();
    run_loop(&mut l, 100);
    let mut cases = 0;
    for (r, other) in [(&l.plant, &l.ident), (&l.ident, &l.plant)] {
        let good = serialize(r);
        let foreign = serialize(other);
        let before = serialize(r);
        for cut in 0..good.len() {
            assert_eq!(restore(r, &good[..cut]), ERROR, "{}: truncated to {cut}", r.fmu.name);
            cases += 1;
        }
        for at in 0..good.len() {
            let mut bad = good.clone();
            bad[at] ^= 1 << (at % 8);
            assert_eq!(restore(r, &bad), ERROR, "{}: bit flipped at {at}", r.fmu.name);
            cases += 1;
        }
        assert_eq!(restore(r, &foreign), ERROR);
        assert!(r.last_error().contains("another FMU"), "{}", r.last_error());
        let mut newer = good.clone();
        newer[10] = newer[10].wrapping_add(1); // the model's state version
        reseal(&mut newer);
        assert_eq!(restore(r, &newer), ERROR);
        assert!(r.last_error().contains("version"), "{}", r.last_error());
        let mut format = good.clone();
        format[8] = 9; // the layer's format version
        reseal(&mut format);
        assert_eq!(restore(r, &format), ERROR);
        assert!(r.last_error().contains("format version"), "{}", r.last_error());
        assert_eq!(restore(r, b"not a state at all, just some text bytes"), ERROR);
        cases += 4;
        assert_eq!(serialize(r), before, "{}: refused states changed the instance", r.fmu.name);
        assert_eq!(restore(r, &good), OK);
    }
    println!("{cases} refused serialized states");
}


/// The fuzzer's deterministic generator: the models' SplitMix64, so a seed names one
/// sequence of cases on every machine.
struct Rng(SplitMix64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Mutates the payload (flips, random bytes, interesting values, cuts, insertions), keeps
/// the header consistent and repairs the checksum, so every case reaches the decoder.
fn mutate(rng: &mut Rng, good: &[u8]) -> Vec<u8> {
    const HEADER: usize = 24;
    let mut payload = good[HEADER..good.len() - 4].to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(payload.len().max(1));
        match rng.below(6) {
            0 => payload[at] ^= 1 << rng.below(8),
            1 => payload[at] = rng.next() as u8,
            2 => payload[at] = [0x00, 0xff, 0x7f, 0x80, 0x01][rng.below(5)],
            3 => payload.truncate(at),
            4 => payload.insert(at, rng.next() as u8),
            _ => {
                // An f64 somewhere replaced by NaN, infinity or a huge value.
                let v = [f64::NAN, f64::INFINITY, -1e308, 1e300, 0.0][rng.below(5)];
                let end = (at + 8).min(payload.len());
                payload[at..end].copy_from_slice(&v.to_le_bytes()[..end - at]);
            }
        }
        if payload.is_empty() {
            break;
        }
    }
    let mut out = good[..HEADER].to_vec();
    out[20..24].copy_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&payload);
    out.extend_from_slice(&[0; 4]);
    reseal(&mut out);
    out
}

#[test]
fn fuzz_the_state_decoder() {
    let iterations: usize = std::env::var("FUZZ_ITERATIONS").ok().and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let (p, i) = (Fmu::load("ServoPlant"), Fmu::load("ServoIdentifier"));
    let mut l = Loop::new(&p, &i);
    l.init();
    run_loop(&mut l, 1500);
    let start = Instant::now();
    let mut rng = Rng(SplitMix64::new(0x5eed));
    for r in [&l.plant, &l.ident] {
        let good = serialize(r);
        let (mut accepted, mut refused) = (0, 0);
        let mut slowest = std::time::Duration::ZERO;
        for _ in 0..iterations {
            let bytes = mutate(&mut rng, &good);
            let case = Instant::now();
            if restore(r, &bytes) == OK {
                accepted += 1;
                // Whatever was accepted must be a state the model can continue from:
                // a step either works or fails cleanly, and outputs can be read.
                let mut now = 0.0;
                unsafe { (r.fmu.api.fmi2GetRealStatus)(r.c, fmi2LastSuccessfulTime, &mut now) };
                r.callbacks.log.clear();
                let _ = r.step(now, 1e-3);
                let (vr, mut v) = (r.fmu.vr("x"), 0.0);
                // Any status is fine (the mutated clock may be in any state); a crash is not.
                let _ = unsafe { (r.fmu.api.fmi2GetReal)(r.c, &vr, 1, &mut v) };
                let panicked = r.callbacks.log.all().into_iter().find(|m| m.2.contains("panic"));
                assert!(panicked.is_none(), "{}: an accepted state made the model panic: {panicked:?}", r.fmu.name);
            } else {
                refused += 1;
            }
            slowest = slowest.max(case.elapsed());
            assert_eq!(restore(r, &good), OK, "the good state still restores");
        }
        // Printed, not asserted: a stall shows here (a restored state must never make the
        // next step slow), without a timing assertion in the test.
        println!(
            "{}: {iterations} mutated states, {accepted} accepted, {refused} refused; slowest case {:.1} ms",
            r.fmu.name,
            slowest.as_secs_f64() * 1e3
        );
        assert!(refused > 0);
    }
    println!("fuzzing took {:.1} s", start.elapsed().as_secs_f64());
}
