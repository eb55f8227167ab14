//! Instantiate/free cycles do not grow memory. In a test binary of its own, so that no other
//! test allocates in the process while it measures.

use std::ffi::c_char;

use fmu_abi_tests::*;

/// Bytes the process's allocator has handed out and not got back (glibc's `mallinfo2`,
/// every arena, including mmapped blocks): exact to the byte, unlike resident memory, which
/// moves in pages and keeps freed pages.
fn heap_in_use() -> usize {
    // SAFETY: mallinfo2 only reads the allocator's counters.
    let info = unsafe { libc::mallinfo2() };
    info.uordblks + info.hblkhd
}

/// One cycle: instantiate, initialize, 10 steps, a state taken and one deserialized and
/// left for `fmi2FreeInstance` to free; then free the instance, unless `leak`.
fn cycle(fmu: &Fmu, leak: bool) {
    let r = Raw::initialized(fmu);
    for k in 0..10 {
        assert_eq!(r.step(k as f64 * 1e-3, 1e-3), OK);
    }
    let buf = r.serialize_state();
    let mut copy: fmi2FMUstate = std::ptr::null_mut();
    let status = unsafe { (fmu.api.fmi2DeSerializeFMUstate)(r.c, buf.as_ptr() as *const c_char, buf.len(), &mut copy) };
    assert_eq!(status, OK);
    if leak {
        r.forget();
    }
}

/// Heap growth over `n` cycles, after 1000 cycles of warm-up.
fn growth(fmu: &Fmu, n: usize, leak: bool) -> i64 {
    for _ in 0..1000 {
        cycle(fmu, false);
    }
    let before = heap_in_use();
    for _ in 0..n {
        cycle(fmu, leak);
    }
    heap_in_use() as i64 - before as i64
}

#[test]
fn ten_thousand_instantiate_free_cycles_do_not_grow_memory() {
    for name in ["ServoPlant", "ServoIdentifier"] {
        let fmu = Fmu::load(name);
        let heap = growth(&fmu, 10_000, false);
        println!("{name}: heap in use {heap:+} bytes over 10000 cycles");
        assert_eq!(heap, 0, "{name}: the heap grew by {heap} bytes over 10000 cycles");
        // Control: instances that are not freed show in the same measurement, at least the
        // serialized state each keeps.
        let state_size = Raw::initialized(&fmu).serialize_state().len() as i64;
        let leaked = growth(&fmu, 100, true);
        assert!(leaked >= 100 * state_size, "{name}: 100 instances left unfreed grew the heap by only {leaked} bytes");
    }
    assert_documented("docs/reliability.md", "heap in use +0 bytes");
}
