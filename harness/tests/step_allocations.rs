//! Nothing allocates per communication step: the models called directly, both FMUs through the
//! importer and the master, the bench's latency loop, and the master with two trivial FMUs
//! each make exactly as many heap allocations in a run of 2 000 steps as in one of 20 000.
//!
//! Every allocation of the process is counted, the FMUs' included: this binary defines
//! `malloc`, `calloc`, `realloc`, `posix_memalign`, `aligned_alloc` and `memalign`, which take
//! precedence over the C library's for every shared object the process loads (the FMUs' Rust
//! code allocates through the C library), count the call and hand it to glibc's own
//! implementation. In a test binary of its own, with one test, so that no other test
//! allocates while it counts.

mod common;

use std::ffi::{c_char, c_void};
use std::sync::atomic::{AtomicU64, Ordering};

use fmi_importer::Fmu;
use harness::bench::{self, direct_loop};
use harness::bench_latency;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe extern "C" {
    fn __libc_malloc(size: usize) -> *mut c_void;
    fn __libc_calloc(n: usize, size: usize) -> *mut c_void;
    fn __libc_realloc(p: *mut c_void, size: usize) -> *mut c_void;
    fn __libc_memalign(align: usize, size: usize) -> *mut c_void;
}

fn counted() {
    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
}

/// # Safety
/// The C library's contract for `malloc`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn malloc(size: usize) -> *mut c_void {
    counted();
    unsafe { __libc_malloc(size) }
}

/// # Safety
/// The C library's contract for `calloc`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn calloc(n: usize, size: usize) -> *mut c_void {
    counted();
    unsafe { __libc_calloc(n, size) }
}

/// # Safety
/// The C library's contract for `realloc`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn realloc(p: *mut c_void, size: usize) -> *mut c_void {
    counted();
    unsafe { __libc_realloc(p, size) }
}

/// # Safety
/// The C library's contract for `memalign`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn memalign(align: usize, size: usize) -> *mut c_void {
    counted();
    unsafe { __libc_memalign(align, size) }
}

/// # Safety
/// The C library's contract for `aligned_alloc`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn aligned_alloc(align: usize, size: usize) -> *mut c_void {
    counted();
    unsafe { __libc_memalign(align, size) }
}

/// # Safety
/// The C library's contract for `posix_memalign`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn posix_memalign(out: *mut *mut c_void, align: usize, size: usize) -> i32 {
    counted();
    if !align.is_power_of_two() || !align.is_multiple_of(size_of::<usize>()) {
        return libc_einval();
    }
    let p = unsafe { __libc_memalign(align, size) };
    if p.is_null() && size != 0 {
        return 12; // ENOMEM
    }
    unsafe { *out = p };
    0
}

fn libc_einval() -> i32 {
    22
}

/// Allocations made by `f`.
fn allocations(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    f();
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

const H: f64 = 1e-3;
const SHORT: u64 = 2_000;
const LONG: u64 = 20_000;

/// `ClosedLoop` built and stepped `steps` times.
fn direct(steps: u64) {
    let mut cl = direct_loop().unwrap();
    for _ in 0..steps {
        cl.step(H).unwrap();
    }
}

/// The identify system through the importer and the master, recording the final values.
fn harness_run(plant: &Fmu, ident: &Fmu, steps: u64) {
    let sys = bench::identify_system(plant, ident, &[]).unwrap();
    bench_latency::run_unrecorded(sys, steps as f64 * H, H).unwrap();
}

/// The same, recording the identify experiment's 15 columns at every step (the recording's
/// room is reserved once, from the run's length; the identifier's batch rides on its `u`).
fn recorded_run(plant: &Fmu, ident: &Fmu, steps: u64) {
    bench::run_harness(plant, ident, steps as f64 * H, H, true).unwrap();
}

fn latency_loop(plant: &Fmu, ident: &Fmu, steps: u64) {
    let p = bench_latency::initialized(plant, "plant", &[("gamma1", 26.0)], &[]).unwrap();
    let i = bench_latency::initialized(ident, "ident", &[], &[("reference", 1)]).unwrap();
    bench_latency::latency_of((p, plant, "x", "u"), (i, ident, "u", "x"), H, steps).unwrap();
}

fn trivial_run(gain: &Fmu, steps: u64) {
    bench_latency::run_unrecorded(bench_latency::trivial_system(gain).unwrap(), steps as f64 * H, H).unwrap();
}

/// Allocations of `run` at the two lengths, after one untimed run (lazy initialization).
fn at_two_lengths(run: impl Fn(u64)) -> (u64, u64) {
    run(SHORT);
    (allocations(|| run(SHORT)), allocations(|| run(LONG)))
}

/// Control for the counter: the allocations of the trivial FMU's `fmi2Instantiate` (one
/// `calloc`, made by the loaded library itself) and `fmi2FreeInstance`, called straight from
/// their symbols, without the importer.
fn allocations_of_direct_instantiate(gain: &Fmu) -> u64 {
    type Instantiate = unsafe extern "C" fn(*const c_char, i32, *const c_char, *const c_char, *const [usize; 5], i32, i32) -> *mut c_void;
    type Free = unsafe extern "C" fn(*mut c_void);
    // SAFETY: the library is already loaded by `Fmu::load`; loading it again only takes a
    // reference, and the symbols have these C signatures (FMI 2.0). The callback struct is all
    // null: the fixture never calls back here.
    unsafe {
        let lib = libloading::Library::new(gain.binary_path()).unwrap();
        let instantiate: libloading::Symbol<Instantiate> = lib.get(b"fmi2Instantiate\0").unwrap();
        let free: libloading::Symbol<Free> = lib.get(b"fmi2FreeInstance\0").unwrap();
        let callbacks = [0usize; 5];
        allocations(|| {
            let c = instantiate(c"g".as_ptr(), 1, c"{gain-test-guid}".as_ptr(), c"file:/tmp".as_ptr(), &callbacks, 0, 0);
            assert!(!c.is_null(), "fmi2Instantiate of the trivial FMU failed");
            free(c);
        })
    }
}

#[test]
fn no_allocation_per_communication_step() {
    let dist = common::servo_fmus();
    let plant = Fmu::load(dist.join("ServoPlant.fmu")).unwrap();
    let ident = Fmu::load(dist.join("ServoIdentifier.fmu")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let gain = Fmu::load(bench_latency::build_gain_fmu(dir.path()).unwrap()).unwrap();

    let in_fmu = allocations_of_direct_instantiate(&gain);
    assert_eq!(in_fmu, 1, "the trivial FMU's fmi2Instantiate (one calloc) was not counted once");

    type Run<'a> = Box<dyn Fn(u64) + 'a>;
    let cases: [(&str, Run); 5] = [
        ("servo_models::ClosedLoop", Box::new(direct)),
        ("both FMUs, importer and master", Box::new(|n| harness_run(&plant, &ident, n))),
        ("the same, 15 columns recorded every step", Box::new(|n| recorded_run(&plant, &ident, n))),
        ("bench latency loop", Box::new(|n| latency_loop(&plant, &ident, n))),
        ("master with two trivial FMUs", Box::new(|n| trivial_run(&gain, n))),
    ];
    for (name, run) in cases {
        let (short, long) = at_two_lengths(run);
        println!("{name}: {short} allocations in {SHORT} steps, {long} in {LONG}");
        assert!(short > 0, "{name}: no allocation counted at all (building the run allocates)");
        assert_eq!(short, long, "{name}: {} more allocations in {} more steps", long - short, LONG - SHORT);
    }
}
