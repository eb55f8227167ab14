//! The parts of a [`System`](crate::System) once its names are resolved: the units, the
//! connections between them, the start values and what is recorded. `system` builds them,
//! `run` and `recording` work on them.

use fmi_importer::*;

use crate::activity::Call;

pub(crate) enum LinkKind {
    Real(RealRef, RealRef),
    Integer(IntegerRef, IntegerRef),
    Boolean(BooleanRef, BooleanRef),
}

impl LinkKind {
    pub(crate) fn get_call(&self) -> Call {
        match self {
            LinkKind::Real(..) => Call::GetReal,
            LinkKind::Integer(..) => Call::GetInteger,
            LinkKind::Boolean(..) => Call::GetBoolean,
        }
    }
    pub(crate) fn set_call(&self) -> Call {
        match self {
            LinkKind::Real(..) => Call::SetReal,
            LinkKind::Integer(..) => Call::SetInteger,
            LinkKind::Boolean(..) => Call::SetBoolean,
        }
    }
}

pub(crate) struct Link {
    pub(crate) from_unit: usize,
    pub(crate) to_unit: usize,
    pub(crate) kind: LinkKind,
    pub(crate) from_index: usize,
    pub(crate) to_index: usize,
    pub(crate) label: String,
}

pub(crate) struct Unit {
    pub(crate) name: String,
    pub(crate) fmu: Fmu,
    pub(crate) inst: Instance,
    /// A Model Exchange unit's integration (made when the run starts).
    pub(crate) me: Option<Box<crate::model_exchange::MeUnit>>,
    /// Where a co-simulation unit asked to end the simulation (`StepStatus::Terminate`): its
    /// last successful time.
    pub(crate) terminated: Option<f64>,
}

pub(crate) struct Start {
    pub(crate) unit: usize,
    pub(crate) var: VarRef,
    pub(crate) value: Value,
}

pub(crate) struct Probe {
    pub(crate) unit: usize,
    pub(crate) var: Probed,
}

/// What a probe reads: one scalar (one column), or every element of an FMI 3.0 `Float64`
/// array (one column each, row-major).
#[derive(Clone, Copy)]
pub(crate) enum Probed {
    Scalar(VarRef),
    RealArray(RealArrayRef),
}

impl Probed {
    /// The number of columns it fills.
    pub(crate) fn columns(self) -> usize {
        match self {
            Probed::Scalar(_) => 1,
            Probed::RealArray(a) => a.len,
        }
    }
}

/// A recorded FMI 3.0 array whose size is the value of structural parameters: its probe is
/// made once the units are initialized (see `System::resolve_sizes`).
pub(crate) struct SizedArray {
    pub(crate) unit: usize,
    /// Where its probe goes among the probes, and its columns among the names.
    pub(crate) probe: usize,
    pub(crate) column: usize,
    pub(crate) port: String,
    pub(crate) shape: RealArrayShape,
}

/// A structural parameter's value from the start values, set in Configuration Mode.
pub(crate) struct StructuralStart {
    pub(crate) unit: usize,
    pub(crate) var: UInt64Ref,
    pub(crate) value: u64,
}

/// Most elements of one recorded array: each is a column of every row, and a model
/// description may declare any size.
pub const MAX_RECORDED_ELEMENTS: usize = 1 << 16;
