//! The Model Exchange calls of an [`Instance`], FMI 2.0 and FMI 3.0 behind one API, with the
//! checks of the co-simulation calls: the fatal guard, the status checked (an error carries
//! the function, the time and the FMU's last messages), and vectors whose length is not the
//! FMU's refused before the call. FMI 2.0 reports an event update in an `fmi2EventInfo`,
//! FMI 3.0 in out-arguments; both come back as [`DiscreteStates`].

use fmi2_types::*;

use super::Instance;
use crate::error::FmiError;
use crate::library::InterfaceApi;

/// What `fmi2NewDiscreteStates` / `fmi3UpdateDiscreteStates` reported.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DiscreteStates {
    /// FMI 2.0 `newDiscreteStatesNeeded`, FMI 3.0 `discreteStatesNeedUpdate`: call again.
    pub needs_update: bool,
    pub terminate: bool,
    pub nominals_changed: bool,
    pub values_changed: bool,
    /// The next time event, when the FMU defines one.
    pub next_event_time: Option<f64>,
}

/// What `fmi2CompletedIntegratorStep` / `fmi3CompletedIntegratorStep` reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct IntegratorStep {
    /// A step event: the FMU asks for event mode now.
    pub enter_event_mode: bool,
    pub terminate: bool,
}

/// Which vector a Model Exchange getter or setter passes.
#[derive(Clone, Copy)]
enum Vector {
    States,
    EventIndicators,
}

impl Instance {
    /// The error of a Model Exchange call on a co-simulation instance.
    #[cold]
    #[inline(never)]
    fn not_model_exchange(&self) -> FmiError {
        self.unsupported("Model Exchange calls (the instance was made for co-simulation)")
    }

    /// Refuses a vector whose length is not the FMU's.
    #[inline]
    fn vector(&self, function: &'static str, which: Vector, values: usize) -> Result<(), FmiError> {
        let (expected, what) = match which {
            Vector::States => (self.nx, "continuous states"),
            Vector::EventIndicators => (self.nz, "event indicators"),
        };
        if values == expected {
            Ok(())
        } else {
            Err(FmiError::VectorLength { instance: self.name.clone(), function, what, expected, values })
        }
    }

    /// `fmi2SetTime` / `fmi3SetTime`; the time errors then report.
    pub fn set_time(&mut self, t: f64) -> Result<(), FmiError> {
        self.time = t;
        match self.iface {
            InterfaceApi::Me2(f) => call!(self, "fmi2SetTime", f.set_time(t)),
            InterfaceApi::Me3(f) => call!(self, "fmi3SetTime", f.set_time(t)),
            _ => return Err(self.not_model_exchange()),
        }
        .map(drop)
    }

    /// `fmi2SetContinuousStates` / `fmi3SetContinuousStates`.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), FmiError> {
        let (p, n) = (x.as_ptr(), x.len());
        match self.iface {
            InterfaceApi::Me2(f) => {
                self.vector("fmi2SetContinuousStates", Vector::States, n)?;
                if n == 0 {
                    return Ok(());
                }
                call!(self, "fmi2SetContinuousStates", f.set_continuous_states(p, n))
            }
            InterfaceApi::Me3(f) => {
                self.vector("fmi3SetContinuousStates", Vector::States, n)?;
                if n == 0 {
                    return Ok(());
                }
                call!(self, "fmi3SetContinuousStates", f.set_continuous_states(p, n))
            }
            _ => return Err(self.not_model_exchange()),
        }
        .map(drop)
    }

    /// One of the four getters of a vector: FMI 2.0's function `names.0` or FMI 3.0's `names.1`.
    /// An empty vector is not asked for (nor set by `set_continuous_states`): there is nothing
    /// to transfer, fmpy makes no such call either, and FMUs without states answer it with an
    /// error (the Reference FMUs' `fmi3GetContinuousStates` built without states does).
    fn get_vector(&mut self, which: Vector, names: (&'static str, &'static str), out: &mut [f64], pick: Pick) -> Result<(), FmiError> {
        let (p, n) = (out.as_mut_ptr(), out.len());
        match self.iface {
            InterfaceApi::Me2(f) => {
                self.vector(names.0, which, n)?;
                if n == 0 {
                    return Ok(());
                }
                let get = match pick {
                    Pick::Derivatives => f.get_derivatives,
                    Pick::EventIndicators => f.get_event_indicators,
                    Pick::States => f.get_continuous_states,
                    Pick::Nominals => f.get_nominals_of_continuous_states,
                };
                self.guard()?;
                // SAFETY: live component; `out` has room for the `n` values passed.
                let raw = unsafe { get(self.comp, p, n) };
                self.check(names.0, raw)
            }
            InterfaceApi::Me3(f) => {
                self.vector(names.1, which, n)?;
                if n == 0 {
                    return Ok(());
                }
                let get = match pick {
                    Pick::Derivatives => f.get_continuous_state_derivatives,
                    Pick::EventIndicators => f.get_event_indicators,
                    Pick::States => f.get_continuous_states,
                    Pick::Nominals => f.get_nominals_of_continuous_states,
                };
                self.guard()?;
                // SAFETY: as above.
                let raw = unsafe { get(self.comp, p, n) };
                self.check(names.1, raw)
            }
            _ => return Err(self.not_model_exchange()),
        }
        .map(drop)
    }

    /// `fmi2GetDerivatives` / `fmi3GetContinuousStateDerivatives`, in the order of the states.
    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<(), FmiError> {
        self.get_vector(Vector::States, ("fmi2GetDerivatives", "fmi3GetContinuousStateDerivatives"), dx, Pick::Derivatives)
    }

    /// `fmi2GetEventIndicators` / `fmi3GetEventIndicators`.
    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<(), FmiError> {
        self.get_vector(Vector::EventIndicators, ("fmi2GetEventIndicators", "fmi3GetEventIndicators"), z, Pick::EventIndicators)
    }

    /// `fmi2GetContinuousStates` / `fmi3GetContinuousStates`.
    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<(), FmiError> {
        self.get_vector(Vector::States, ("fmi2GetContinuousStates", "fmi3GetContinuousStates"), x, Pick::States)
    }

    /// `fmi2GetNominalsOfContinuousStates` / `fmi3GetNominalsOfContinuousStates`.
    pub fn get_nominals_of_continuous_states(&mut self, nominals: &mut [f64]) -> Result<(), FmiError> {
        let names = ("fmi2GetNominalsOfContinuousStates", "fmi3GetNominalsOfContinuousStates");
        self.get_vector(Vector::States, names, nominals, Pick::Nominals)
    }

    /// `fmi2CompletedIntegratorStep` / `fmi3CompletedIntegratorStep`: whether the FMU asks for
    /// event mode (a step event) or for the end of the simulation.
    pub fn completed_integrator_step(&mut self, no_set_prior: bool) -> Result<IntegratorStep, FmiError> {
        match self.iface {
            InterfaceApi::Me2(f) => {
                let (mut event, mut terminate): (fmi2Boolean, fmi2Boolean) = (0, 0);
                let prior = no_set_prior as fmi2Boolean;
                call!(self, "fmi2CompletedIntegratorStep", f.completed_integrator_step(prior, &mut event, &mut terminate))?;
                Ok(IntegratorStep { enter_event_mode: event != fmi2False, terminate: terminate != fmi2False })
            }
            InterfaceApi::Me3(f) => {
                let (mut event, mut terminate) = (0u8, 0u8);
                let prior = no_set_prior as u8;
                call!(self, "fmi3CompletedIntegratorStep", f.completed_integrator_step(prior, &mut event, &mut terminate))?;
                Ok(IntegratorStep { enter_event_mode: event != 0, terminate: terminate != 0 })
            }
            _ => Err(self.not_model_exchange()),
        }
    }

    /// `fmi2EnterEventMode` / `fmi3EnterEventMode`.
    pub fn enter_event_mode(&mut self) -> Result<(), FmiError> {
        match self.iface {
            InterfaceApi::Me2(f) => call!(self, "fmi2EnterEventMode", f.enter_event_mode()),
            InterfaceApi::Me3(f) => call!(self, "fmi3EnterEventMode", f.enter_event_mode()),
            _ => return Err(self.not_model_exchange()),
        }
        .map(drop)
    }

    /// One step of the event iteration: `fmi2NewDiscreteStates` / `fmi3UpdateDiscreteStates`.
    pub fn update_discrete_states(&mut self) -> Result<DiscreteStates, FmiError> {
        match self.iface {
            InterfaceApi::Me2(f) => {
                let mut info = fmi2EventInfo::default();
                call!(self, "fmi2NewDiscreteStates", f.new_discrete_states(&mut info))?;
                let b = |v: fmi2Boolean| v != fmi2False;
                Ok(DiscreteStates {
                    needs_update: b(info.newDiscreteStatesNeeded),
                    terminate: b(info.terminateSimulation),
                    nominals_changed: b(info.nominalsOfContinuousStatesChanged),
                    values_changed: b(info.valuesOfContinuousStatesChanged),
                    next_event_time: b(info.nextEventTimeDefined).then_some(info.nextEventTime),
                })
            }
            InterfaceApi::Me3(f) => {
                let mut flags = [0u8; 5];
                let mut next = 0.0;
                let [a, b, c, d, e] = &mut flags;
                call!(self, "fmi3UpdateDiscreteStates", f.update_discrete_states(a, b, c, d, e, &mut next))?;
                let [needs, terminate, nominals, values, defined] = flags.map(|v| v != 0);
                Ok(DiscreteStates {
                    needs_update: needs,
                    terminate,
                    nominals_changed: nominals,
                    values_changed: values,
                    next_event_time: defined.then_some(next),
                })
            }
            _ => Err(self.not_model_exchange()),
        }
    }

    /// `fmi2EnterContinuousTimeMode` / `fmi3EnterContinuousTimeMode`.
    pub fn enter_continuous_time_mode(&mut self) -> Result<(), FmiError> {
        match self.iface {
            InterfaceApi::Me2(f) => call!(self, "fmi2EnterContinuousTimeMode", f.enter_continuous_time_mode()),
            InterfaceApi::Me3(f) => call!(self, "fmi3EnterContinuousTimeMode", f.enter_continuous_time_mode()),
            _ => return Err(self.not_model_exchange()),
        }
        .map(drop)
    }

    /// The number of continuous states: FMI 3.0 asks the FMU (`fmi3GetNumberOfContinuousStates`),
    /// and the vectors passed afterwards must have that length; FMI 2.0 has no such call and
    /// answers the description's count.
    pub fn number_of_continuous_states(&mut self) -> Result<usize, FmiError> {
        match self.iface {
            InterfaceApi::Me2(_) => Ok(self.nx),
            InterfaceApi::Me3(f) => {
                let mut n = 0usize;
                call!(self, "fmi3GetNumberOfContinuousStates", f.get_number_of_continuous_states(&mut n))?;
                self.nx = n;
                Ok(n)
            }
            _ => Err(self.not_model_exchange()),
        }
    }

    /// The number of event indicators, as [`Instance::number_of_continuous_states`]
    /// (`fmi3GetNumberOfEventIndicators`; FMI 2.0's `numberOfEventIndicators`).
    pub fn number_of_event_indicators(&mut self) -> Result<usize, FmiError> {
        match self.iface {
            InterfaceApi::Me2(_) => Ok(self.nz),
            InterfaceApi::Me3(f) => {
                let mut n = 0usize;
                call!(self, "fmi3GetNumberOfEventIndicators", f.get_number_of_event_indicators(&mut n))?;
                self.nz = n;
                Ok(n)
            }
            _ => Err(self.not_model_exchange()),
        }
    }
}

/// Which of the four vector getters [`Instance::get_vector`] calls.
#[derive(Clone, Copy)]
enum Pick {
    Derivatives,
    EventIndicators,
    States,
    Nominals,
}
