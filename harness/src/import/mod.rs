//! An FMI 2.0 co-simulation importer: safe archive extraction, modelDescription parsing via
//! `fmi2-schema`, the binary loaded with every function resolved up front, and instances
//! wrapped in an owning, `Send` API with typed errors.

pub mod archive;
pub mod error;
pub mod fmu;
pub mod instance;
pub mod library;
pub mod logger;
pub mod vars;

pub use archive::Limits;
pub use error::{FmiError, ImportError, ReturnedStatus};
pub use fmu::{Fmu, LoadOptions};
pub use instance::{FmuState, Instance, InstanceOptions, StepStatus};
pub use library::{Functions, PLATFORM};
pub use logger::{LogRecord, LogSink, StdLogSink};
pub use vars::{BooleanRef, IntegerRef, RealRef, StringRef, Value, VarRef};
