//! The recorded data through the FMUs: the ServoIdentifier replaying the bench's loop, and the
//! identified ServoPlant closed by the identifier's PD loop for the validation fit.

use std::path::Path;

use super::IdentifyError;
use super::data::{ReadOptions, Reader, Sample};
use super::resid::Correlator;
use super::scan::Overview;
use fmi_importer::{Fmu, Instance, RealRef, VarRef};

/// Points kept per curve for the figures.
pub const PLOT_POINTS: usize = 4000;
/// The share of the (last part of the) run over which the estimates are averaged and spread.
pub const TAIL: f64 = 0.2;

/// Sets `name` to the text `value`, converted to the variable's type.
pub fn set_by_name(inst: &mut Instance, fmu: &Fmu, name: &str, value: &str) -> Result<(), IdentifyError> {
    let bad = |ty: &str| IdentifyError::Usage(format!("--set {name}={value}: {value:?} is not a {ty} value"));
    match fmu.var(name)? {
        VarRef::Real(r) => inst.set_real(r, value.parse().map_err(|_| bad("Real"))?)?,
        VarRef::Integer(r) => inst.set_integer(r, value.parse().map_err(|_| bad("Integer"))?)?,
        VarRef::Boolean(r) => inst.set_boolean(
            r,
            match value {
                "true" | "1" => true,
                "false" | "0" => false,
                _ => return Err(bad("Boolean")),
            },
        )?,
        VarRef::String(r) => inst.set_string(r, value)?,
    }
    Ok(())
}

/// An instance set up at `t0` with `sets` applied in initialization mode.
pub fn start(fmu: &Fmu, name: &str, t0: f64, sets: &[(String, String)]) -> Result<Instance, IdentifyError> {
    let mut inst = fmu.instantiate(name)?;
    inst.setup_experiment(None, t0, None)?;
    inst.enter_initialization_mode()?;
    for (n, v) in sets {
        set_by_name(&mut inst, fmu, n, v)?;
    }
    inst.exit_initialization_mode()?;
    Ok(inst)
}

/// The identifier's parameters as the harness sets them: the external reference, then the
/// user's `--set`s.
pub fn identifier_sets(user: &[(String, String)], extra: &[(&str, &str)]) -> Vec<(String, String)> {
    let mut sets = vec![("reference".to_string(), "0".to_string())];
    sets.extend(user.iter().cloned());
    sets.extend(extra.iter().map(|(n, v)| (n.to_string(), v.to_string())));
    sets
}

/// Names of the estimates read at every point: proposed, then LS, then the LS spreads.
pub const ESTIMATES: [&str; 12] = [
    "gamma1_hat",
    "gamma2_hat",
    "b_hat",
    "d_hat",
    "gamma1_ls",
    "gamma2_ls",
    "b_ls",
    "d_ls",
    "gamma1_ls_std",
    "gamma2_ls_std",
    "b_ls_std",
    "d_ls_std",
];

/// Running minimum, maximum and mean of a quantity.
#[derive(Debug, Clone, Copy)]
pub struct Spread {
    pub min: f64,
    pub max: f64,
    pub sum: f64,
    pub n: u64,
}

impl Default for Spread {
    fn default() -> Self {
        Spread { min: f64::INFINITY, max: f64::NEG_INFINITY, sum: 0.0, n: 0 }
    }
}

impl Spread {
    fn push(&mut self, v: f64) {
        self.min = self.min.min(v);
        self.max = self.max.max(v);
        self.sum += v;
        self.n += 1;
    }
    pub fn mean(&self) -> f64 {
        self.sum / self.n as f64
    }
}

/// What the identification pass leaves.
#[derive(Debug, Default)]
pub struct Identification {
    /// Every estimate at the last point.
    pub last: [f64; 12],
    /// The estimates at the end of each part.
    pub part_ends: Vec<[f64; 12]>,
    /// Over the tail of the last part.
    pub tail: Vec<Spread>,
    pub excitation_tail: Spread,
    pub tail_start: f64,
    /// `sum (u_recorded - u)^2`, `sum u_recorded^2` (with a `u` column).
    pub u_error_sq: f64,
    pub u_recorded_sq: f64,
    pub u_max: f64,
    pub dac_bits: i32,
    pub bias: bool,
    /// The identifier's `friction` parameter, and then `fc_hat`, `fc_ls` over the tail and
    /// `fc_ls_std` at the last point.
    pub friction: bool,
    pub fc_tail: [Spread; 2],
    pub fc_ls_std: f64,
    /// Thinned for the figures: time, then the 12 estimates, then excitation.
    pub plot: Vec<[f64; 14]>,
}

struct IdentifierRefs {
    x: RealRef,
    xd_in: RealRef,
    u: RealRef,
    excitation: RealRef,
    estimates: Vec<RealRef>,
    /// `fc_hat`, `fc_ls`, `fc_ls_std`.
    friction: [RealRef; 3],
}

impl IdentifierRefs {
    fn new(fmu: &Fmu) -> Result<Self, IdentifyError> {
        let estimates = ESTIMATES.iter().map(|n| fmu.real(n)).collect::<Result<_, _>>()?;
        Ok(IdentifierRefs {
            x: fmu.real("x")?,
            xd_in: fmu.real("xd_in")?,
            u: fmu.real("u")?,
            excitation: fmu.real("excitation")?,
            estimates,
            friction: [fmu.real("fc_hat")?, fmu.real("fc_ls")?, fmu.real("fc_ls_std")?],
        })
    }
}

/// Steps `inst` from the previous sample's time to this one's (no step at the first).
fn step_to(inst: &mut Instance, previous: Option<f64>, t: f64) -> Result<(), IdentifyError> {
    if let Some(before) = previous {
        inst.do_step(before, t - before, true)?;
    }
    Ok(())
}

/// The identification pass: the data through the ServoIdentifier, restarted (`reset`) at the
/// start of every part.
pub fn identify(
    file: &Path,
    units: &ReadOptions,
    overview: &Overview,
    starts: &[f64],
    fmu: &Fmu,
    sets: &[(String, String)],
) -> Result<Identification, IdentifyError> {
    let mut inst = start(fmu, "identifier", overview.t_first, sets)?;
    let refs = IdentifierRefs::new(fmu)?;
    let reset = fmu.boolean("reset")?;
    let last_start = *starts.last().expect("at least the first part");
    let mut out = Identification {
        tail: vec![Spread::default(); 12],
        tail_start: last_start + (1.0 - TAIL) * (overview.t_last - last_start),
        u_max: inst.get_real(fmu.real("u_max")?)?,
        dac_bits: inst.get_integer(fmu.integer("dac_bits")?)?,
        bias: inst.get_boolean(fmu.boolean("bias")?)?,
        friction: inst.get_boolean(fmu.boolean("friction")?)?,
        ..Default::default()
    };
    let thin = overview.rows.div_ceil(PLOT_POINTS as u64).max(1);
    let mut reader = Reader::open(file, units)?;
    let (mut previous, mut next_part, mut k) = (None, 1usize, 0u64);
    let mut values = [0.0; 12];
    while let Some(s) = reader.next_sample()? {
        step_to(&mut inst, previous, s.t)?;
        inst.set_reals(&[refs.x, refs.xd_in], &[s.x, s.xd])?;
        let restart = next_part < starts.len() && s.t == starts[next_part];
        if restart {
            out.part_ends.push(values);
            inst.set_boolean(reset, true)?;
            next_part += 1;
        }
        inst.get_reals(&refs.estimates, &mut values)?;
        let u = inst.get_real(refs.u)?;
        if restart {
            inst.set_boolean(reset, false)?;
        }
        let excitation = inst.get_real(refs.excitation)?;
        if out.friction {
            record_friction(&mut out, &mut inst, &refs, s.t)?;
        }
        record_point(&mut out, &s, &values, u, excitation, k % thin == 0);
        previous = Some(s.t);
        k += 1;
    }
    out.last = values;
    out.part_ends.push(values);
    inst.terminate()?;
    Ok(out)
}

/// `fc_hat` and `fc_ls` into their tails, and the last `fc_ls_std`.
fn record_friction(out: &mut Identification, inst: &mut Instance, refs: &IdentifierRefs, t: f64) -> Result<(), IdentifyError> {
    let mut fc = [0.0; 3];
    inst.get_reals(&refs.friction, &mut fc)?;
    if t >= out.tail_start {
        out.fc_tail[0].push(fc[0]);
        out.fc_tail[1].push(fc[1]);
    }
    out.fc_ls_std = fc[2];
    Ok(())
}

fn record_point(out: &mut Identification, s: &Sample, values: &[f64; 12], u: f64, excitation: f64, plot: bool) {
    if s.t >= out.tail_start {
        for (spread, v) in out.tail.iter_mut().zip(values) {
            spread.push(*v);
        }
        out.excitation_tail.push(excitation);
    }
    if let Some(recorded) = s.u {
        let applied = u.clamp(-out.u_max, out.u_max);
        out.u_error_sq += (recorded - applied).powi(2);
        out.u_recorded_sq += recorded * recorded;
    }
    if plot {
        let mut row = [0.0; 14];
        row[0] = s.t;
        row[1..13].copy_from_slice(values);
        row[13] = excitation;
        out.plot.push(row);
    }
}

/// Parameters of one identified plant: `gamma1`, `gamma2`, `b`, the constant disturbance and
/// the Coulomb friction (0 unless the identifier's `friction`; the plant's `coulomb`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantEstimate {
    pub gamma1: f64,
    pub gamma2: f64,
    pub b: f64,
    pub d: f64,
    pub coulomb: f64,
}

/// The ServoPlant start values of an identified plant: ideal sensing (the recorded `x` is
/// already what the encoder gave), the identifier's voltage limit and DAC.
pub fn plant_sets(e: &PlantEstimate, x0: f64, u_max: f64, dac_bits: i32) -> Vec<(String, String)> {
    [
        ("gamma1", e.gamma1.to_string()),
        ("gamma2", e.gamma2.to_string()),
        ("b", e.b.to_string()),
        ("x0", x0.to_string()),
        ("v0", "0".to_string()),
        ("counts_per_rev", "0".to_string()),
        ("noise_counts", "0".to_string()),
        ("u_max", u_max.to_string()),
        ("dac_bits", dac_bits.to_string()),
        ("coulomb", e.coulomb.to_string()),
    ]
    .into_iter()
    .map(|(n, v)| (n.to_string(), v))
    .collect()
}

/// The validation fit of one estimate.
#[derive(Debug, Clone, Default)]
pub struct Fit {
    pub error_sq: f64,
    pub n: u64,
    /// Thinned `(t, x measured, x simulated)` for the figure.
    pub plot: Vec<[f64; 3]>,
    /// The residual's correlations (with the recorded `u`, or the simulated command without a
    /// `u` column).
    pub correlator: Correlator,
    /// Every sample of the stretch where the residual is largest, for the zoomed figure.
    pub zoom: Zoom,
}

/// The length of the zoomed window of validation.png [s].
pub const ZOOM_SECONDS: f64 = 2.0;

/// The stretch of about [`ZOOM_SECONDS`] around the largest `|x - x_sim|`, kept while
/// streaming: the samples in blocks of a third of the window, the window being the block
/// holding the largest residual with the blocks before and after it. At most four blocks are
/// held (a few thousand samples at 1 kHz), and each sample is copied at most three times.
#[derive(Debug, Clone, Default)]
pub struct Zoom {
    block: usize,
    previous: Vec<[f64; 3]>,
    current: Vec<[f64; 3]>,
    current_peak: f64,
    /// `(t, x, x_sim)` of the window.
    pub window: Vec<[f64; 3]>,
    /// The largest `|x - x_sim|`.
    pub peak: f64,
    /// The block after the window's is still to come.
    pending: bool,
}

impl Zoom {
    pub fn new(median_step: f64, rows: u64) -> Zoom {
        let block = ((ZOOM_SECONDS / 3.0 / median_step).ceil() as u64).clamp(1, (rows / 3).max(1)) as usize;
        Zoom { block, ..Default::default() }
    }

    pub fn push(&mut self, sample: [f64; 3]) {
        self.current_peak = self.current_peak.max((sample[1] - sample[2]).abs());
        self.current.push(sample);
        if self.current.len() >= self.block {
            self.end_block();
        }
    }

    fn end_block(&mut self) {
        if self.pending {
            self.window.extend_from_slice(&self.current);
            self.pending = false;
        }
        if self.current_peak > self.peak || self.window.is_empty() {
            self.peak = self.current_peak;
            self.window.clear();
            self.window.extend_from_slice(&self.previous);
            self.window.extend_from_slice(&self.current);
            self.pending = true;
        }
        std::mem::swap(&mut self.previous, &mut self.current);
        self.current.clear();
        self.current_peak = 0.0;
    }

    /// The end of the log: the last, partial block counts.
    pub fn finish(&mut self) {
        if !self.current.is_empty() {
            self.end_block();
        }
    }
}

/// One identified plant in closed loop with the identifier's PD loop (adapt = false).
struct Loop {
    plant: Instance,
    controller: Instance,
    plant_x: RealRef,
    plant_u: RealRef,
    refs: IdentifierRefs,
}

/// What a validation run needs besides the data.
pub struct ValidationSetup<'a> {
    pub plant_fmu: &'a Fmu,
    pub ident_fmu: &'a Fmu,
    pub ident_sets: &'a [(String, String)],
    pub u_max: f64,
    pub dac_bits: i32,
}

impl Loop {
    fn start(setup: &ValidationSetup<'_>, estimate: &PlantEstimate, t0: f64, x0: f64) -> Result<Loop, IdentifyError> {
        let mut plant = start(setup.plant_fmu, "plant", t0, &plant_sets(estimate, x0, setup.u_max, setup.dac_bits))?;
        plant.set_real(setup.plant_fmu.real("d")?, estimate.d)?;
        let controller = start(setup.ident_fmu, "controller", t0, &identifier_sets(setup.ident_sets, &[("adapt", "false")]))?;
        let plant_x = setup.plant_fmu.real("x")?;
        let plant_u = setup.plant_fmu.real("u")?;
        Ok(Loop { plant, controller, plant_x, plant_u, refs: IdentifierRefs::new(setup.ident_fmu)? })
    }

    /// Advances to the sample's time, closes the loop there and returns the simulated `x` and
    /// the command computed from it.
    fn advance(&mut self, previous: Option<f64>, s: &Sample) -> Result<(f64, f64), IdentifyError> {
        step_to(&mut self.plant, previous, s.t)?;
        step_to(&mut self.controller, previous, s.t)?;
        let x = self.plant.get_real(self.plant_x)?;
        self.controller.set_reals(&[self.refs.x, self.refs.xd_in], &[x, s.xd])?;
        let u = self.controller.get_real(self.refs.u)?;
        self.plant.set_real(self.plant_u, u)?;
        Ok((x, u))
    }

    fn finish(mut self) -> Result<(), IdentifyError> {
        self.plant.terminate()?;
        self.controller.terminate()?;
        Ok(())
    }
}

/// Simulates each estimate in closed loop with the recorded reference, at the recorded
/// instants, and compares with the measured `x`. Every part starts again from the measured
/// position at rest.
pub fn validate(
    file: &Path,
    units: &ReadOptions,
    overview: &Overview,
    starts: &[f64],
    setup: &ValidationSetup<'_>,
    estimates: &[PlantEstimate],
) -> Result<Vec<Fit>, IdentifyError> {
    let fit = Fit { zoom: Zoom::new(overview.median_step, overview.rows), ..Default::default() };
    let mut fits = vec![fit; estimates.len()];
    let mut loops: Vec<Loop> = Vec::new();
    let thin = overview.rows.div_ceil(PLOT_POINTS as u64).max(1);
    let mut reader = Reader::open(file, units)?;
    let (mut previous, mut next_part, mut k) = (None, 0usize, 0u64);
    while let Some(s) = reader.next_sample()? {
        if next_part < starts.len() && s.t == starts[next_part] {
            for l in loops.drain(..) {
                l.finish()?;
            }
            loops = estimates.iter().map(|e| Loop::start(setup, e, s.t, s.x)).collect::<Result<_, _>>()?;
            fits.iter_mut().for_each(|f| f.correlator.new_part());
            previous = None;
            next_part += 1;
        }
        for (l, fit) in loops.iter_mut().zip(fits.iter_mut()) {
            let (x_sim, u_sim) = l.advance(previous, &s)?;
            fit.error_sq += (s.x - x_sim).powi(2);
            fit.n += 1;
            fit.correlator.push(s.x - x_sim, s.u.unwrap_or(u_sim));
            fit.zoom.push([s.t, s.x, x_sim]);
            if k % thin == 0 {
                fit.plot.push([s.t, s.x, x_sim]);
            }
        }
        previous = Some(s.t);
        k += 1;
    }
    for l in loops {
        l.finish()?;
    }
    fits.iter_mut().for_each(|f| f.zoom.finish());
    Ok(fits)
}

/// The fit percentage `100 (1 - |x - x_sim| / |x - mean x|)` and the RMS of `x - x_sim`.
pub fn fit_numbers(fit: &Fit, overview: &Overview) -> (f64, f64) {
    let percent = 100.0 * (1.0 - (fit.error_sq / overview.x_sum_sq).sqrt());
    (percent, (fit.error_sq / fit.n as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::Zoom;

    #[test]
    fn the_zoom_holds_the_blocks_around_the_largest_residual() {
        // 1 ms steps: blocks of 667 samples, a window of three.
        let mut zoom = Zoom::new(1e-3, 10_000);
        let peak_at = 5_000;
        for k in 0..10_000 {
            let e = if k == peak_at {
                1.0
            } else if k == 9_000 {
                0.5
            } else {
                1e-3 * ((k % 7) as f64)
            };
            zoom.push([k as f64, e, 0.0]);
        }
        zoom.finish();
        let (first, last) = (zoom.window[0][0] as usize, zoom.window.last().unwrap()[0] as usize);
        assert_eq!(zoom.peak, 1.0);
        assert!(first < peak_at && peak_at < last, "{first}..{last}");
        assert_eq!(zoom.window.len(), 3 * 667);
        assert!(zoom.window.windows(2).all(|w| w[1][0] == w[0][0] + 1.0), "every sample, in order");
        // The control: a peak in the last, partial block is found too.
        let mut late = Zoom::new(1e-3, 10_000);
        for k in 0..10_000 {
            late.push([k as f64, if k == 9_990 { 2.0 } else { 0.0 }, 0.0]);
        }
        late.finish();
        assert!(late.window.iter().any(|s| s[0] == 9_990.0) && late.peak == 2.0);
    }
}
