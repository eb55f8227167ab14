//! [`System::run`], phase by phase: check the plan, initialize the units, then at each
//! communication point exchange the connections, record and step; finish, or report what
//! failed together with the rows recorded so far.

use std::time::Duration;

use fmi_importer::{FmiError, StepStatus, Value, VarRef};

use crate::activity::{Activity, Call};
use crate::error::MasterError;
use crate::integrator::Solver;
use crate::model_exchange::{EventHook, MeFailure, MeStop, MeUnit};
use crate::recording::{Recording, RecordingPlan};
use crate::steps::{StepPlan, Stepper};
use crate::system::{Propagation, System};
use crate::watchdog::{HangHandler, Watchdog};
use crate::wiring::{Link, LinkKind, Unit};

/// How to run a built [`System`].
pub struct RunConfig<'a> {
    pub start: f64,
    pub stop: f64,
    pub step: StepPlan,
    /// Passed to every unit's experiment setup, and the relative tolerance of the Model
    /// Exchange units' error-controlled integration (`None`: each FMU's DefaultExperiment's,
    /// else 1e-5).
    pub tolerance: Option<f64>,
    /// How the Model Exchange units are integrated between communication points.
    pub solver: Solver,
    /// How closely the Model Exchange units' state events are located, in seconds (relative
    /// for `|t| > 1 s`; default [`crate::model_exchange::EVENT_TIME_TOLERANCE`]).
    pub event_tolerance: f64,
    /// Called with every event a Model Exchange unit handles.
    pub on_event: Option<EventHook<'a>>,
    /// Record every N-th communication point (1 = all); the last point is always recorded.
    pub record_every: u64,
    /// A single `fmi2DoStep` that takes longer than this is a hang (see [`HangHandler`]).
    pub step_time_limit: Option<Duration>,
    /// Called from a watchdog thread when a step exceeds the limit; the stuck call cannot be
    /// interrupted, so the default handler reports the unit and time and exits the process
    /// with status 124. Result files already written are complete (they are written
    /// atomically).
    pub on_hang: Option<HangHandler>,
    /// Called with the fraction done, about every 1 % of the run.
    pub progress: Option<Box<dyn FnMut(f64) + Send + 'a>>,
    /// Where to publish what is being called (default: a private one, read only by the
    /// watchdog of `step_time_limit`).
    pub activity: Option<&'a Activity>,
    /// Given the recorded columns once the units are initialized, then each recorded row
    /// (`[t, v_1, ..., v_n]`) as soon as it is recorded, so a supervisor has every row even
    /// if the process dies before the run returns. A closure `FnMut(&[f64])` is one.
    pub on_row: Option<Box<dyn RowHook + 'a>>,
}

/// Where [`RunConfig::on_row`] sends the recording as it is made.
pub trait RowHook: Send {
    /// The recorded columns (without `time`), all of them: called once, after
    /// initialization and before the first row. They are [`System::recorded_names`] and the
    /// elements of each array sized by structural parameters, whose sizes only the
    /// initialized units give.
    fn columns(&mut self, names: &[String]) {
        let _ = names;
    }

    /// One recorded row.
    fn row(&mut self, row: &[f64]);
}

impl<F: FnMut(&[f64]) + Send> RowHook for F {
    fn row(&mut self, row: &[f64]) {
        self(row)
    }
}

impl Default for RunConfig<'_> {
    fn default() -> Self {
        RunConfig {
            start: 0.0,
            stop: 1.0,
            step: StepPlan::Fixed(1e-3),
            tolerance: None,
            solver: Solver::default(),
            event_tolerance: crate::model_exchange::EVENT_TIME_TOLERANCE,
            on_event: None,
            record_every: 1,
            step_time_limit: None,
            on_hang: None,
            progress: None,
            activity: None,
            on_row: None,
        }
    }
}

/// Why the stepping loop stopped early.
enum Stop {
    /// An FMI call failed.
    Failed(FmiError),
    /// `fmi2DoStep` of unit `unit` discarded the step of size `h`.
    Discarded { unit: usize, h: f64, last_successful: Option<f64> },
    /// Model Exchange unit `unit` cannot be integrated on from `time`.
    Model { unit: usize, time: f64, reason: MeFailure },
}

/// A Model Exchange unit's stop as the run's.
fn me_stop(unit: usize, e: MeStop) -> Stop {
    match e {
        MeStop::Fmi(e) => Stop::Failed(e),
        MeStop::Failure { time, reason } => Stop::Model { unit, time, reason },
    }
}

impl From<FmiError> for Stop {
    fn from(e: FmiError) -> Self {
        Stop::Failed(e)
    }
}

/// A value read from an output, held until it is set (Jacobi propagation).
enum Held {
    Real(f64),
    Integer(i32),
    Boolean(bool),
}

impl System {
    /// Runs from `cfg.start` to `cfg.stop` and returns what was recorded.
    pub fn run(mut self, mut cfg: RunConfig<'_>) -> Result<Recording, MasterError> {
        let links = self.check(&cfg)?;
        let own_activity = Activity::default();
        let act: &Activity = cfg.activity.unwrap_or(&own_activity);
        if let Err(stop) = self.initialize(&cfg, act) {
            return Err(match stop {
                Stop::Failed(e) => MasterError::Fmi(e),
                stop => {
                    let names = self.names.clone();
                    self.report(stop, Recording::with_capacity(names, 0), act)
                }
            });
        }
        self.resolve_sizes(act)?;
        if let Some(hook) = cfg.on_row.as_mut() {
            hook.columns(&self.names);
        }
        let names: Vec<(String, bool)> = self.units.iter().map(|u| (u.name.clone(), u.fmu.is_fmi3())).collect();
        let watchdog = Watchdog::new(cfg.step_time_limit, names, cfg.on_hang.clone().unwrap_or_else(crate::watchdog::exit_on_hang));
        let mut run = Loop::new(&mut self, &links, &mut cfg, act);
        let outcome = watchdog.guard(act, || run.communication_points());
        let Loop { recording, mut progress, .. } = run;
        match outcome {
            Ok(()) => {
                self.finish(act)?;
                if let Some(p) = progress.as_mut() {
                    p(1.0);
                }
                Ok(recording)
            }
            Err(stop) => Err(self.report(stop, recording, act)),
        }
    }

    /// Refuses a run that cannot start, and returns the links in the order they are propagated.
    fn check(&mut self, cfg: &RunConfig<'_>) -> Result<Vec<Link>, MasterError> {
        if !(cfg.start.is_finite() && cfg.stop.is_finite() && cfg.stop > cfg.start) {
            return Err(MasterError::BadTimes(format!("start {} and stop {}", cfg.start, cfg.stop)));
        }
        cfg.step.validate()?;
        if cfg.step.is_variable()
            && let Some(u) = self.units.iter().find(|u| !u.fmu.can_handle_variable_step())
        {
            return Err(MasterError::VariableStepUnsupported { unit: u.name.clone() });
        }
        let order = self.order()?;
        let mut slots: Vec<Option<Link>> = std::mem::take(&mut self.links).into_iter().map(Some).collect();
        Ok(order.iter().map(|&i| slots[i].take().expect("each once")).collect())
    }

    /// `fmi2SetupExperiment` on every unit, the start values in the order given, then
    /// initialization mode entered on every unit, then left on every unit; then each Model
    /// Exchange unit through its initial event iteration into continuous-time mode.
    fn initialize(&mut self, cfg: &RunConfig<'_>, act: &Activity) -> Result<(), Stop> {
        act.at(cfg.start);
        for (i, u) in self.units.iter_mut().enumerate() {
            act.calling(i, Call::SetupExperiment);
            u.inst.setup_experiment(cfg.tolerance, cfg.start, Some(cfg.stop))?;
        }
        self.configure(act)?;
        for s in std::mem::take(&mut self.starts) {
            let inst = &mut self.units[s.unit].inst;
            match (s.var, s.value) {
                (VarRef::Real(r), Value::Real(x)) => {
                    act.calling(s.unit, Call::SetReal);
                    inst.set_real(r, x)?
                }
                (VarRef::Integer(r), Value::Integer(i)) => {
                    act.calling(s.unit, Call::SetInteger);
                    inst.set_integer(r, i)?
                }
                (VarRef::Boolean(r), Value::Boolean(b)) => {
                    act.calling(s.unit, Call::SetBoolean);
                    inst.set_boolean(r, b)?
                }
                (VarRef::String(r), Value::String(v)) => {
                    act.calling(s.unit, Call::SetString);
                    inst.set_string(r, &v)?
                }
                _ => unreachable!("checked in set_start"),
            }
        }
        for (i, u) in self.units.iter_mut().enumerate() {
            act.calling(i, Call::EnterInitializationMode);
            u.inst.enter_initialization_mode()?;
        }
        for (i, u) in self.units.iter_mut().enumerate() {
            act.calling(i, Call::ExitInitializationMode);
            u.inst.exit_initialization_mode()?;
        }
        for (i, u) in self.units.iter_mut().enumerate() {
            if u.fmu.interface() == fmi_importer::Interface::ModelExchange {
                act.calling(i, Call::Integrate);
                let mut me = Box::new(MeUnit::new(&u.fmu, cfg.solver, cfg.tolerance, cfg.event_tolerance));
                me.start(&mut u.inst, cfg.start).map_err(|e| me_stop(i, e))?;
                u.me = Some(me);
            }
        }
        Ok(())
    }

    /// The structural parameters of the start values, per FMI 3.0 unit that has any:
    /// `fmi3EnterConfigurationMode`, `fmi3SetUInt64` in the order given,
    /// `fmi3ExitConfigurationMode` (FMI 3.0 sets structural parameters in Configuration
    /// Mode only, entered from the instantiated state).
    fn configure(&mut self, act: &Activity) -> Result<(), FmiError> {
        let structural = std::mem::take(&mut self.structural);
        for (i, u) in self.units.iter_mut().enumerate() {
            let mut own = structural.iter().filter(|s| s.unit == i).peekable();
            if own.peek().is_none() {
                continue;
            }
            act.calling(i, Call::EnterConfigurationMode);
            u.inst.enter_configuration_mode()?;
            for s in own {
                act.calling(i, Call::SetUInt64);
                u.inst.set_uint64(s.var, s.value)?;
            }
            act.calling(i, Call::ExitConfigurationMode);
            u.inst.exit_configuration_mode()?;
        }
        Ok(())
    }

    /// `fmi2Terminate` on every unit, then each freed.
    fn finish(&mut self, act: &Activity) -> Result<(), FmiError> {
        for (i, u) in self.units.iter_mut().enumerate() {
            act.calling(i, Call::Terminate);
            u.inst.terminate()?;
        }
        self.free(act);
        Ok(())
    }

    /// Frees the units one by one, so that a crash in `fmi2FreeInstance` is attributed.
    fn free(&mut self, act: &Activity) {
        for (i, u) in std::mem::take(&mut self.units).into_iter().enumerate() {
            act.calling(i, Call::FreeInstance);
            drop(u);
        }
    }

    /// The error of a run that stopped early, carrying the rows recorded so far; frees the
    /// units.
    fn report(&mut self, stop: Stop, partial: Recording, act: &Activity) -> MasterError {
        let rows = partial.rows();
        let partial = Box::new(partial);
        let err = match stop {
            Stop::Discarded { unit, h, last_successful } => MasterError::Discarded {
                unit: self.units[unit].name.clone(),
                time: self.units[unit].inst.time(),
                h,
                last_successful,
                rows,
                partial,
            },
            Stop::Failed(source) => MasterError::Failed { source, rows, partial },
            Stop::Model { unit, time, reason } => {
                MasterError::ModelExchange { unit: self.units[unit].name.clone(), time, reason, rows, partial }
            }
        };
        self.free(act);
        err
    }
}

/// The stepping loop of one run and everything it touches, allocated before it starts.
struct Loop<'r, 'c> {
    units: &'r mut [Unit],
    links: &'r [Link],
    propagation: Propagation,
    act: &'r Activity,
    stepper: Stepper,
    start: f64,
    stop: f64,
    /// Which communication points are recorded (every N-th, the first among them).
    record_at: Every,
    plan: RecordingPlan,
    recording: Recording,
    on_row: Option<Box<dyn RowHook + 'c>>,
    progress: Option<Box<dyn FnMut(f64) + Send + 'c>>,
    /// When progress is reported: about every 1 % of the estimated steps.
    progress_at: Every,
    held: Vec<Held>,
    on_event: Option<EventHook<'c>>,
}

/// Every `n`-th of a sequence of points, counted down: no division per point.
struct Every {
    n: u64,
    /// Points to pass before the next one that is due.
    left: u64,
}

impl Every {
    /// Every `n`-th point (`n` ≥ 1), the first due after `skip` points.
    fn new(n: u64, skip: u64) -> Self {
        Every { n, left: skip }
    }

    /// Whether the next point is due; asked once per point.
    #[inline]
    fn due(&mut self) -> bool {
        if self.left == 0 {
            self.left = self.n - 1;
            true
        } else {
            self.left -= 1;
            false
        }
    }
}

impl<'r, 'c> Loop<'r, 'c> {
    fn new(sys: &'r mut System, links: &'r [Link], cfg: &mut RunConfig<'c>, act: &'r Activity) -> Self {
        let estimated_steps = ((cfg.stop - cfg.start) / cfg.step.nominal_step()).ceil() as u64 + 1;
        let record_every = cfg.record_every.max(1);
        let estimated_rows = (estimated_steps / record_every + 2) as usize;
        let progress_every = (estimated_steps / 100).max(1);
        let names = std::mem::take(&mut sys.names);
        let mut plan = RecordingPlan::new(sys.units.len(), &sys.probes);
        plan.fold_into_links(links);
        Loop {
            plan,
            recording: Recording::with_capacity(names, estimated_rows),
            units: &mut sys.units,
            links,
            propagation: sys.propagation,
            act,
            stepper: Stepper::new(&cfg.step, cfg.start, cfg.stop),
            start: cfg.start,
            stop: cfg.stop,
            record_at: Every::new(record_every, 0),
            on_row: cfg.on_row.take(),
            progress: cfg.progress.take(),
            // Reported after the steps k = n, 2n, ... (the first report after step 1).
            progress_at: Every::new(progress_every, progress_every - 1),
            held: Vec::with_capacity(links.len()),
            on_event: cfg.on_event.take(),
        }
    }

    /// At each communication point `t_k`: exchange, record (every N-th point and the last),
    /// then step every unit to `t_{k+1}`, until the stop time.
    fn communication_points(&mut self) -> Result<(), Stop> {
        let (mut t, mut k) = (self.start, 0u64);
        loop {
            self.act.at(t);
            let last = t >= self.stop;
            if last || self.record_at.due() {
                self.exchange_and_record(t, k)?;
            } else {
                self.exchange(k, None)?;
            }
            if last {
                return Ok(());
            }
            let next = self.stepper.next(k, t);
            let terminated = self.step(t, next - t)?;
            t = next;
            k += 1;
            self.report_progress(t);
            if terminated && let Some((unit, at)) = self.terminated() {
                // The point the units were stepped to is the run's last.
                log::info!("{unit}: terminateSimulation at t = {at}; the run ends at t = {t}");
                self.act.at(t);
                return self.exchange_and_record(t, k).map_err(Stop::from);
            }
        }
    }

    /// The first unit that asked to terminate the simulation, and when.
    fn terminated(&self) -> Option<(&str, f64)> {
        self.units.iter().find_map(|u| u.terminated.or_else(|| u.me.as_ref().and_then(|m| m.terminated)).map(|t| (u.name.as_str(), t)))
    }

    /// Propagates the connections at the `k`-th communication point, as `propagation` says.
    /// With `row` (a recorded point), returns whether the exchange read the Real batches that
    /// ride on link reads into it (see [`RecordingPlan::fold_into_links`]). Inlined into
    /// both of its callers: as a call of its own it cost the unrecorded loop 55 instructions
    /// per point (of 446 with two trivial FMUs).
    #[inline(always)]
    fn exchange(&mut self, k: u64, row: Option<&mut [f64]>) -> Result<bool, FmiError> {
        match (self.propagation, k) {
            (Propagation::JacobiStartValues, 0) => Ok(false),
            (Propagation::Sequential, _) | (Propagation::Jacobi, 0) => self.propagate_in_order(row),
            (Propagation::Jacobi | Propagation::JacobiStartValues, _) => self.propagate_jacobi().map(|()| false),
        }
    }

    /// The exchange and the row of a recorded point `t`, appended to the recording and
    /// handed to the row hook; on an error the recording is left as it was.
    #[inline]
    fn exchange_and_record(&mut self, t: f64, k: u64) -> Result<(), FmiError> {
        let mut data = std::mem::take(&mut self.recording.data);
        let start = self.plan.begin_row(t, &mut data);
        let read = self
            .exchange(k, Some(&mut data[start..]))
            .and_then(|folded| self.plan.finish_row(self.units, self.act, &mut data[start..], folded));
        if read.is_err() {
            data.truncate(start);
        } else if let Some(f) = self.on_row.as_mut() {
            f.row(&data[start..]);
        }
        self.recording.data = data;
        read
    }

    /// Each connection in dependency order: get the output, set the input. Returns whether
    /// `row` got the Real batches that ride on link reads.
    #[inline(always)]
    fn propagate_in_order(&mut self, mut row: Option<&mut [f64]>) -> Result<bool, FmiError> {
        let (units, act) = (&mut *self.units, self.act);
        for (i, l) in self.links.iter().enumerate() {
            match l.kind {
                LinkKind::Real(a, b) => {
                    act.calling(l.from_unit, Call::GetReal);
                    let inst = &mut units[l.from_unit].inst;
                    let v = match row.as_deref_mut() {
                        None => inst.get_real(a)?,
                        Some(row) => self.plan.link_read(i, l.from_unit, a, inst, row)?,
                    };
                    act.calling(l.to_unit, Call::SetReal);
                    units[l.to_unit].inst.set_real(b, v)?;
                }
                LinkKind::Integer(a, b) => {
                    act.calling(l.from_unit, Call::GetInteger);
                    let v = units[l.from_unit].inst.get_integer(a)?;
                    act.calling(l.to_unit, Call::SetInteger);
                    units[l.to_unit].inst.set_integer(b, v)?;
                }
                LinkKind::Boolean(a, b) => {
                    act.calling(l.from_unit, Call::GetBoolean);
                    let v = units[l.from_unit].inst.get_boolean(a)?;
                    act.calling(l.to_unit, Call::SetBoolean);
                    units[l.to_unit].inst.set_boolean(b, v)?;
                }
            }
        }
        Ok(row.is_some())
    }

    /// Every connected output read first, then every input set (see [`Propagation::Jacobi`]).
    fn propagate_jacobi(&mut self) -> Result<(), FmiError> {
        let (units, act) = (&mut *self.units, self.act);
        self.held.clear();
        for l in self.links {
            let inst = &mut units[l.from_unit].inst;
            act.calling(l.from_unit, l.kind.get_call());
            self.held.push(match l.kind {
                LinkKind::Real(a, _) => Held::Real(inst.get_real(a)?),
                LinkKind::Integer(a, _) => Held::Integer(inst.get_integer(a)?),
                LinkKind::Boolean(a, _) => Held::Boolean(inst.get_boolean(a)?),
            });
        }
        for (l, v) in self.links.iter().zip(&self.held) {
            let inst = &mut units[l.to_unit].inst;
            act.calling(l.to_unit, l.kind.set_call());
            match (&l.kind, v) {
                (LinkKind::Real(_, b), Held::Real(v)) => inst.set_real(*b, *v),
                (LinkKind::Integer(_, b), Held::Integer(v)) => inst.set_integer(*b, *v),
                (LinkKind::Boolean(_, b), Held::Boolean(v)) => inst.set_boolean(*b, *v),
                _ => unreachable!("held in link order"),
            }?;
        }
        Ok(())
    }

    /// `fmi2DoStep(t, h, fmi2True)` on every unit in the order they were added (a Model
    /// Exchange unit integrated over the step instead); whether a unit asked to terminate the
    /// simulation (a flag, so that the co-simulation loop does not search the units for it at
    /// every step). The other units still take the step, as they do when a Model Exchange
    /// unit terminates inside it: the point stepped to is the run's last.
    #[inline]
    fn step(&mut self, t: f64, h: f64) -> Result<bool, Stop> {
        let mut terminated = false;
        for (i, u) in self.units.iter_mut().enumerate() {
            if let Some(me) = u.me.as_mut() {
                self.act.calling(i, Call::Integrate);
                me.advance(&mut u.inst, t, t + h, &mut self.on_event, i).map_err(|e| me_stop(i, e))?;
                self.act.step_returned();
                terminated |= me.terminated.is_some();
                continue;
            }
            self.act.calling(i, Call::DoStep);
            let status = u.inst.do_step(t, h, true)?;
            self.act.step_returned();
            if status != StepStatus::Ok && status != StepStatus::Warning {
                let last_successful = u.inst.last_successful_time().ok().filter(|t| !t.is_nan());
                if status == StepStatus::Discard {
                    return Err(Stop::Discarded { unit: i, h, last_successful });
                }
                u.terminated = Some(last_successful.unwrap_or(t + h));
                terminated = true;
            }
        }
        Ok(terminated)
    }

    #[inline]
    fn report_progress(&mut self, t: f64) {
        if let Some(p) = self.progress.as_mut()
            && self.progress_at.due()
        {
            p(((t - self.start) / (self.stop - self.start)).min(1.0));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Every;

    /// The countdown gives the points the divisions gave: recording at k = 0, n, 2n, ...,
    /// progress after the steps k = n, 2n, ... (k counted from 1).
    #[test]
    fn every_is_due_where_the_division_was() {
        for n in 1..=7u64 {
            let mut record = Every::new(n, 0);
            let recorded: Vec<u64> = (0..40).filter(|_| record.due()).collect();
            assert_eq!(recorded, (0..40).filter(|k| k % n == 0).collect::<Vec<_>>(), "record every {n}");
            let mut progress = Every::new(n, n - 1);
            let reported: Vec<u64> = (1..40).filter(|_| progress.due()).collect();
            assert_eq!(reported, (1..40).filter(|k| k % n == 0).collect::<Vec<_>>(), "progress every {n}");
        }
    }
}
