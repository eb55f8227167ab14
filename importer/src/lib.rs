//! An FMI co-simulation importer: loads an `.fmu` archive, checks it, and gives safe access to
//! its instances. Today it imports FMI 2.0 co-simulation units; the names are not tied to a
//! version, so FMI 3.0 units can come beside them.
//!
//! - [`archive`]: extraction into a temporary folder, refusing unsafe names, links, duplicates
//!   and size bombs ([`Limits`]);
//! - [`Fmu`]: the model description parsed and checked by `fmi2-schema`, the binary loaded
//!   with every function resolved up front ([`library`]), variables resolved once by name
//!   into typed handles ([`vars`]);
//! - [`Instance`]: an owning, `Send` instance whose calls return typed errors ([`FmiError`])
//!   carrying the FMU's last log messages, which reach a [`LogSink`] through a small C shim
//!   ([`logger`]).
//!
//! ```no_run
//! use fmi_importer::Fmu;
//!
//! let fmu = Fmu::load("dist/ServoPlant.fmu")?;
//! let x = fmu.real("x_true")?;
//! let mut plant = fmu.instantiate("plant")?;
//! plant.setup_experiment(None, 0.0, Some(1.0))?;
//! plant.enter_initialization_mode()?;
//! plant.exit_initialization_mode()?;
//! plant.do_step(0.0, 1e-3, true)?;
//! println!("x_true after 1 ms: {}", plant.get_real(x)?);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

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
