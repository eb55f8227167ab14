//! The FMU's logger callback, routed to a [`LogSink`] (by default the `log` crate).
//!
//! FMI 2.0 declares the logger C-variadic; `csrc/logger_shim.c` formats the message with
//! `vsnprintf` and calls `sink_trampoline` through the function pointer stored first in
//! `LogEnv`, which is what the importer passes as `componentEnvironment`. FMI 3.0's
//! `fmi3LogMessageCallback` takes the finished text, so `fmi3_log_message` is Rust and
//! gets the same `LogEnv` as `instanceEnvironment`.

use std::collections::VecDeque;
use std::ffi::{CStr, c_char, c_int, c_void};
use std::sync::{Arc, Mutex};

use fmi2_types::fmi2Status;

/// One message from an FMU, already formatted.
#[derive(Debug, Clone, Copy)]
pub struct LogRecord<'a> {
    /// The importer's name for the instance (for example `plant`).
    pub instance: &'a str,
    /// The instance name the FMU passed back.
    pub fmu_instance: &'a str,
    /// `None` if the FMU passed a status outside the enum. FMI 3.0's statuses come under
    /// the FMI 2.0 names: `fmi3OK` .. `fmi3Fatal` have the numbers of `fmi2OK` .. `fmi2Fatal`.
    pub status: Option<fmi2Status>,
    pub category: &'a str,
    pub message: &'a str,
}

/// Where FMU log messages go. Implementations must be cheap and must not panic.
pub trait LogSink: Send + Sync {
    fn log(&self, record: &LogRecord<'_>);
}

/// Forwards FMU messages to the `log` crate (target `fmu`), with the level from the status.
#[derive(Debug, Default, Clone, Copy)]
pub struct StdLogSink;

impl LogSink for StdLogSink {
    fn log(&self, r: &LogRecord<'_>) {
        let level = match r.status {
            Some(fmi2Status::fmi2OK) => log::Level::Info,
            Some(fmi2Status::fmi2Warning | fmi2Status::fmi2Discard | fmi2Status::fmi2Pending) => log::Level::Warn,
            Some(fmi2Status::fmi2Error | fmi2Status::fmi2Fatal) | None => log::Level::Error,
        };
        log::log!(target: "fmu", level, "[{}] {}: {}", r.instance, r.category, r.message);
    }
}

/// How many recent messages an instance keeps for error reports.
pub const RECENT_MESSAGES: usize = 16;

type SinkFn = unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// The `componentEnvironment` of one instance. `#[repr(C)]` with the trampoline first: the
/// C shim reads only that field.
#[repr(C)]
pub(crate) struct LogEnv {
    sink_fn: SinkFn,
    instance: String,
    /// Statuses are named `fmi3...` and `fmi2Pending` (5) is not one.
    fmi3: bool,
    sink: Arc<dyn LogSink>,
    recent: Mutex<VecDeque<String>>,
}

impl LogEnv {
    pub(crate) fn new(instance: String, sink: Arc<dyn LogSink>, fmi3: bool) -> Box<Self> {
        let recent = Mutex::new(VecDeque::with_capacity(RECENT_MESSAGES));
        Box::new(LogEnv { sink_fn: sink_trampoline, instance, fmi3, sink, recent })
    }

    /// The most recent messages (at most [`RECENT_MESSAGES`]), oldest first.
    pub(crate) fn recent(&self) -> Vec<String> {
        match self.recent.lock() {
            Ok(q) => q.iter().cloned().collect(),
            Err(p) => p.into_inner().iter().cloned().collect(),
        }
    }

    pub(crate) fn clear_recent(&self) {
        if let Ok(mut q) = self.recent.lock() {
            q.clear();
        }
    }

    fn record(&self, fmu_instance: &str, status: c_int, category: &str, message: &str) {
        let status = fmi2Status::from_raw(status).filter(|s| !(self.fmi3 && *s == fmi2Status::fmi2Pending));
        self.sink.log(&LogRecord { instance: &self.instance, fmu_instance, status, category, message });
        let name = match status {
            Some(s) if self.fmi3 => s.name().replacen("fmi2", "fmi3", 1),
            Some(s) => s.name().to_string(),
            None => "invalid status".to_string(),
        };
        let line = format!("{name} [{category}] {message}");
        let mut q = match self.recent.lock() {
            Ok(q) => q,
            Err(p) => p.into_inner(),
        };
        if q.len() == RECENT_MESSAGES {
            q.pop_front();
        }
        q.push_back(line);
    }
}

unsafe extern "C" {
    /// Defined in `csrc/logger_shim.c`; has the FMI 2.0 logger signature.
    pub(crate) fn fmi_importer_fmi2_logger(
        env: *mut c_void,
        instance: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    );
}

/// # Safety
/// `p` is null or a NUL-terminated string valid for the duration of the call.
unsafe fn text<'a>(p: *const c_char) -> std::borrow::Cow<'a, str> {
    if p.is_null() {
        std::borrow::Cow::Borrowed("")
    } else {
        // SAFETY: per the function contract.
        unsafe { CStr::from_ptr(p) }.to_string_lossy()
    }
}

/// Called by the C shim with the formatted text.
unsafe extern "C" fn sink_trampoline(
    env: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // A panic must not cross the C boundary; a lost log line is the lesser harm.
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        // SAFETY: env is the `LogEnv` this importer passed to fmi2Instantiate; it outlives the
        // instance. The strings come from the shim and the FMU and are valid during the call.
        let env = unsafe { &*(env as *const LogEnv) };
        let (inst, cat, msg) = unsafe { (text(instance), text(category), text(message)) };
        env.record(&inst, status, &cat, &msg);
    }));
}

/// The `fmi3LogMessageCallback` this importer passes to `fmi3InstantiateCoSimulation`
/// (the status as the `int` it is, as `fmi3-types` declares it).
pub(crate) unsafe extern "C" fn fmi3_log_message(env: *mut c_void, status: c_int, category: *const c_char, message: *const c_char) {
    if env.is_null() {
        return;
    }
    // A panic must not cross the C boundary; a lost log line is the lesser harm.
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        // SAFETY: env is the `LogEnv` this importer passed as instanceEnvironment; it outlives
        // the instance. The strings are the FMU's, valid during the call.
        let env = unsafe { &*(env as *const LogEnv) };
        let (cat, msg) = unsafe { (text(category), text(message)) };
        env.record(&env.instance, status, &cat, &msg);
    }));
}
