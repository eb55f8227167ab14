//! The commands of `servo-harness`, as library functions so tests can call them.

use std::io::Write;
use std::path::Path;

use cosim_master::experiment::Experiment;
use fmi_description::{Causality, StartValue};

use fmi_importer::Fmu;

use crate::error::CliError;
use crate::progress::progress_bar;

struct StderrLogger {
    level: log::LevelFilter,
}

impl log::Log for StderrLogger {
    fn enabled(&self, m: &log::Metadata<'_>) -> bool {
        // An FMU's error messages come back with the error of the call that failed (the
        // importer keeps each instance's latest messages for it), which is printed at the
        // end: shown live too, they would be printed twice. `-v` shows them as they come.
        let fmu_error = m.target() == "fmu" && m.level() == log::Level::Error && self.level < log::LevelFilter::Info;
        m.level() <= self.level && !fmu_error
    }
    fn log(&self, r: &log::Record<'_>) {
        if self.enabled(r.metadata()) {
            let mut err = std::io::stderr().lock();
            let _ = writeln!(err, "{:<5} {}", r.level(), r.args());
        }
    }
    fn flush(&self) {}
}

/// Log to stderr: warnings and errors by default, FMU info messages with -v, debug with -vv.
pub fn init_logging(verbose: u8) {
    let level = match verbose {
        0 => log::LevelFilter::Warn,
        1 => log::LevelFilter::Info,
        2 => log::LevelFilter::Debug,
        _ => log::LevelFilter::Trace,
    };
    let logger: &'static StderrLogger = Box::leak(Box::new(StderrLogger { level }));
    if log::set_logger(logger).is_ok() {
        log::set_max_level(level);
    }
}

pub fn package(out: &Path, build: bool) -> Result<(), CliError> {
    let files = crate::package::FMUS.iter().flat_map(|(name, _)| [format!("{name}.fmu"), format!("fmi3/{name}.fmu")]);
    let outputs = crate::out_dir::Outputs::new("package", crate::out_dir::Kind::Shared, files);
    crate::out_dir::check(out, &outputs, &[])?;
    let written = crate::package::package(out, build, false)?;
    for p in written {
        let size = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        let checked = if p.parent().is_some_and(|d| d.ends_with("fmi3")) {
            "FMI 3.0, exports all 75 fmi3 functions, loads and resolves the 27 of co-simulation"
        } else {
            "FMI 2.0, loads and resolves all 34 functions"
        };
        println!("wrote {} ({} kB, {checked})", p.display(), size / 1024);
    }
    Ok(())
}

/// The text `info` prints.
pub fn info_text(fmu: &Fmu) -> String {
    // An archive of both interfaces names the one loaded (co-simulation by default), on a
    // line of its own below the binary's.
    let both = fmu.co_simulation().is_some() && fmu.model_exchange().is_some();
    let binary = format!(
        "{} ({n} of {n} functions resolved){}",
        fmu.binary_path().strip_prefix(fmu.extraction_dir()).unwrap_or(fmu.binary_path()).display(),
        if both { format!("\n  loaded for:       {}", fmu.interface()) } else { String::new() },
        n = fmu.resolved_functions()
    );
    describe(fmu.model_description(), fmu.archive_path(), &binary)
}

/// The text of `info` from the model description alone; `binary` says what became of the binary.
pub fn describe(md: &fmi_description::ModelDescription, archive: &Path, binary: &str) -> String {
    if md.co_simulation.is_none() && md.model_exchange.is_none() {
        return format!("{} has neither a CoSimulation nor a ModelExchange element\n", archive.display());
    }
    let mut s = String::new();
    describe_unit(&mut s, md, archive, binary);
    if let Some(cs) = &md.co_simulation {
        describe_capabilities(&mut s, md, cs);
    }
    if let Some(me) = &md.model_exchange {
        describe_model_exchange(&mut s, md, me);
    }
    describe_experiment(&mut s, md);
    describe_variables(&mut s, md);
    s.push_str(&crate::info_units::units_section(md));
    describe_feedthrough(&mut s, md);
    s
}

/// Name, archive, identifiers, binary and documentation.
fn describe_unit(w: &mut String, md: &fmi_description::ModelDescription, archive: &Path, binary: &str) {
    use std::fmt::Write;
    let (cs, me) = (md.co_simulation.as_ref(), md.model_exchange.as_ref());
    let interfaces = match (cs, me) {
        (Some(_), Some(_)) => "co-simulation and Model Exchange",
        (None, Some(_)) => "Model Exchange",
        _ => "co-simulation",
    };
    let _ = writeln!(w, "{} (FMI {}, {interfaces})", md.model_name, md.fmi_version);
    let _ = writeln!(w, "  archive:          {}", archive.display());
    match (cs, me) {
        (Some(cs), Some(me)) if cs.model_identifier != me.model_identifier => {
            let _ = writeln!(w, "  modelIdentifier:  {} (co-simulation), {} (Model Exchange)", cs.model_identifier, me.model_identifier);
        }
        _ => {
            let id = cs.map(|c| &c.model_identifier).or(me.map(|m| &m.model_identifier)).expect("one interface");
            let _ = writeln!(w, "  modelIdentifier:  {id}");
        }
    }
    if md.is_fmi3() {
        let _ = writeln!(w, "  instantiationToken: {}", md.guid);
    } else {
        let _ = writeln!(w, "  guid:             {}", md.guid);
    }
    if let Some(d) = &md.description {
        let _ = writeln!(w, "  description:      {d}");
    }
    if let Some(g) = &md.generation_tool {
        let _ = writeln!(w, "  generationTool:   {g}");
    }
    let _ = writeln!(w, "  binary:           {binary}");
    let _ = writeln!(w, "  documentation:    {}", crate::info_units::documentation_line(archive));
}

/// The co-simulation capability flags.
fn describe_capabilities(w: &mut String, md: &fmi_description::ModelDescription, cs: &fmi_description::CoSimulation) {
    use std::fmt::Write;
    // An FMI 3.0 description's own flags, by their FMI 3.0 names.
    let caps = md.fmi3.as_ref().map_or_else(|| cs.capability_flags().to_vec(), |d| d.capability_flags.clone());
    let yes: Vec<&str> = caps.iter().filter(|c| c.1).map(|c| c.0).collect();
    let no: Vec<&str> = caps.iter().filter(|c| !c.1).map(|c| c.0).collect();
    let _ = writeln!(w, "  capabilities:     {}", if yes.is_empty() { "none".into() } else { yes.join(", ") });
    let _ = writeln!(w, "  not declared:     {}", no.join(", "));
    let _ = writeln!(w, "  maxOutputDerivativeOrder: {}", cs.max_output_derivative_order);
}

/// The Model Exchange element's flags, the continuous states and the event indicators.
fn describe_model_exchange(w: &mut String, md: &fmi_description::ModelDescription, me: &fmi_description::ModelExchange) {
    use std::fmt::Write;
    let flags = md.fmi3.as_ref().map_or_else(|| me.capability_flags().to_vec(), |d| d.model_exchange_flags.clone());
    let yes: Vec<&str> = flags.iter().filter(|c| c.1).map(|c| c.0).collect();
    let no: Vec<&str> = flags.iter().filter(|c| !c.1).map(|c| c.0).collect();
    let _ = writeln!(w, "  Model Exchange:   {}", if yes.is_empty() { "no flags".into() } else { yes.join(", ") });
    let _ = writeln!(w, "    not declared:   {}", no.join(", "));
    let vars = &md.model_variables.variables;
    let states: Vec<&str> = md.continuous_states().iter().map(|s| vars[s.state - 1].name.as_str()).collect();
    let _ = writeln!(w, "    continuous states: {} ({})", states.len(), states.join(", "));
    let _ = writeln!(w, "    event indicators:  {}", md.number_of_event_indicators);
}

/// The default experiment and the log categories.
fn describe_experiment(w: &mut String, md: &fmi_description::ModelDescription) {
    use std::fmt::Write;
    if let Some(d) = &md.default_experiment {
        let f = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_else(|| "-".into());
        let _ = writeln!(
            w,
            "  default experiment: start {}, stop {}, step {}, tolerance {}",
            f(d.start_time),
            f(d.stop_time),
            f(d.step_size),
            f(d.tolerance)
        );
    }
    if let Some(c) = &md.log_categories {
        let names: Vec<&str> = c.categories.iter().map(|c| c.name.as_str()).collect();
        let _ = writeln!(w, "  log categories:   {}", names.join(", "));
    }
}

/// The table of variables, one row each, columns as wide as their widest cell.
fn describe_variables(w: &mut String, md: &fmi_description::ModelDescription) {
    use std::fmt::Write;
    let vars = &md.model_variables.variables;
    let _ = writeln!(w, "\n  {} variables:", vars.len());
    // Said because FMI 2.0 descriptions of the same model may number them otherwise (this
    // project's do), and a reader that takes dependencies as positions reads these right.
    if md.is_fmi3() && vars.iter().enumerate().all(|(i, v)| v.value_reference as usize == i + 1) {
        let _ = writeln!(w, "  (value references: each variable's 1-based position in the description)");
    }
    let rows: Vec<[String; 9]> = vars
        .iter()
        .map(|v| {
            let start = match v.start() {
                Some(StartValue::Real(x)) => x.to_string(),
                Some(StartValue::Integer(i)) => i.to_string(),
                Some(StartValue::Boolean(b)) => b.to_string(),
                Some(StartValue::String(s)) => format!("{s:?}"),
                // FMI 3.0 arrays and types beyond FMI 2.0's: as written.
                None => v.fmi3.as_ref().and_then(|d| d.start.clone()).unwrap_or_default(),
            };
            [
                v.name.clone(),
                v.value_reference.to_string(),
                v.type_text(),
                v.causality.name().to_string(),
                v.variability.name().to_string(),
                start,
                md.unit_of(v).unwrap_or("").to_string(),
                crate::info_units::display_unit_cell(md, v),
                v.description.clone().unwrap_or_default(),
            ]
        })
        .collect();
    let head = ["name", "vr", "type", "causality", "variability", "start", "unit", "shown in", "description"];
    let mut widths = head.map(str::len);
    for r in &rows {
        for (i, c) in r.iter().enumerate() {
            widths[i] = widths[i].max(c.len());
        }
    }
    let line = |w: &mut String, cells: &[&str]| {
        let mut l = String::from("  ");
        for (i, c) in cells.iter().enumerate() {
            if i == 1 {
                l.push_str(&format!("{:>width$}  ", c, width = widths[i]));
            } else {
                l.push_str(&format!("{:<width$}  ", c, width = widths[i]));
            }
        }
        let _ = writeln!(w, "{}", l.trim_end());
    };
    line(w, &head);
    for r in &rows {
        let cells: Vec<&str> = r.iter().map(String::as_str).collect();
        line(w, &cells);
    }
}

/// The inputs each output depends on directly, as ModelStructure declares them.
fn describe_feedthrough(w: &mut String, md: &fmi_description::ModelDescription) {
    use std::fmt::Write;
    let vars = &md.model_variables.variables;
    let mut feed = Vec::new();
    for (i, v) in vars.iter().enumerate() {
        if v.causality == Causality::Output {
            let listed = md.model_structure.outputs.iter().flat_map(|o| &o.unknowns).find(|u| u.index == i + 1);
            let deps: Vec<&str> = match listed.and_then(|u| u.dependency_indices()) {
                Some(Ok(d)) => d
                    .iter()
                    .filter(|&&j| vars.get(j - 1).is_some_and(|v| v.causality == Causality::Input))
                    .map(|&j| vars[j - 1].name.as_str())
                    .collect(),
                _ => vec!["(all inputs: not declared)"],
            };
            if !deps.is_empty() {
                feed.push(format!("{} <- {}", v.name, deps.join(", ")));
            }
        }
    }
    let _ = writeln!(w, "\n  direct feedthrough (ModelStructure):");
    if feed.is_empty() {
        let _ = writeln!(w, "    none");
    }
    for f in feed {
        let _ = writeln!(w, "    {f}");
    }
}

/// Prints what an FMU declares. When its binary cannot be loaded, the model description is
/// still shown, with the reason, and the command fails.
pub fn info(path: &Path) -> Result<(), CliError> {
    use fmi_importer::ImportError as E;
    match Fmu::load(path) {
        Ok(fmu) => {
            print!("{}", info_text(&fmu));
            Ok(())
        }
        Err(e @ (E::NoBinary { .. } | E::WrongPlatform { .. } | E::Load { .. } | E::MissingSymbol { .. } | E::Version { .. })) => {
            let md = fmi_importer::Fmu::inspect(path, &Default::default())?;
            print!("{}", describe(&md, path, &format!("NOT LOADABLE: {e}")));
            Err(e.into())
        }
        Err(e) => Err(e.into()),
    }
}

/// Options of `run` beyond the experiment file.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RunOptions {
    /// Communication step size [s] (for an .ssp without the harness's step annotation, or to
    /// override the file's fixed step).
    #[arg(long)]
    pub step: Option<f64>,
    /// How connections are propagated at each communication point: `sequential` (dependency
    /// order, the default), `jacobi` (all outputs read before any input is set, as ecos does),
    /// `jacobi-start-values` (as jacobi, nothing propagated at the start time, as fmpy's
    /// simulate_ssp does).
    #[arg(long, default_value = "sequential", value_parser = parse_propagation)]
    pub propagation: Propagation,
    /// Run the FMUs in this process, not in a supervised child process: an FMU that
    /// crashes then takes the harness with it, unreported (see master/README.md).
    #[arg(long)]
    pub in_process: bool,
    /// Start value of a variable: UNIT.NAME=VALUE (repeatable), over the experiment's and the
    /// FMU's; VALUE is a TOML value (26.5, 3, true, or text).
    #[arg(long = "set", value_name = "UNIT.NAME=VALUE")]
    pub sets: Vec<String>,
}

/// A `run --set UNIT.NAME=VALUE`: the unit, the variable and the value.
pub type StartSet = (String, String, toml::Value);

/// Parses `run --set` values.
pub fn parse_start_sets(sets: &[String]) -> Result<Vec<StartSet>, CliError> {
    sets.iter()
        .map(|s| {
            let bad = || CliError::Other(format!("--set {s}: expected UNIT.NAME=VALUE (e.g. plant.gamma1=26.5)"));
            let (port, text) = s.split_once('=').ok_or_else(bad)?;
            let (unit, var) = port.trim().split_once('.').ok_or_else(bad)?;
            if unit.is_empty() || var.is_empty() {
                return Err(bad());
            }
            // A TOML value (number, boolean, quoted text), else the text as it is.
            let value = toml::from_str::<toml::Table>(&format!("v = {}", text.trim()))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(text.trim().to_string()));
            Ok((unit.to_string(), var.to_string(), value))
        })
        .collect()
}

/// Every `run --set` names a variable of its unit's FMU (with the closest name when not).
fn check_start_sets(exp: &Experiment, loaded: &[Fmu], sets: &[StartSet]) -> Result<(), CliError> {
    for (unit, var, value) in sets {
        // Units were checked when the values were set.
        let Some(i) = exp.fmus.iter().position(|f| f.name == *unit) else { continue };
        loaded[i].variable(var).map_err(|e| CliError::Other(format!("--set {unit}.{var}={value}: {e}")))?;
    }
    Ok(())
}

/// Warns when the experiment's start values for `unit` replace different start values of the
/// FMU given for it with `--fmu` (a calibrated plant run with the experiment's parameters),
/// leaving out those that `--set` chooses.
fn warn_replaced_starts(exp: &Experiment, unit: &str, path: &Path, sets: &[StartSet]) {
    let Some(f) = exp.fmus.iter().find(|f| f.name == unit) else { return };
    // An archive that cannot be read is refused, with the reason, when it is loaded.
    let Ok(md) = Fmu::inspect(path, &Default::default()) else { return };
    let mut replaced = Vec::new();
    for (var, value, _) in &f.starts {
        if sets.iter().any(|(u, v, _)| u == unit && v == var) {
            continue;
        }
        let Some(start) = md.model_variables.variables.iter().find(|v| v.name == *var).and_then(|v| v.start()) else { continue };
        let (same, shown) = match (&start, value) {
            (StartValue::Real(a), toml::Value::Float(b)) => (a == b, a.to_string()),
            (StartValue::Real(a), toml::Value::Integer(b)) => (*a == *b as f64, a.to_string()),
            (StartValue::Integer(a), toml::Value::Integer(b)) => (i64::from(*a) == *b, a.to_string()),
            (StartValue::Boolean(a), toml::Value::Boolean(b)) => (a == b, a.to_string()),
            (StartValue::String(a), toml::Value::String(b)) => (a == b, format!("{a:?}")),
            (other, _) => (false, format!("{other:?}")),
        };
        if !same {
            replaced.push(format!("{var} = {value} (the FMU's: {shown})"));
        }
    }
    if replaced.is_empty() {
        return;
    }
    let line = f.starts.iter().find_map(|s| s.2).map(|l| format!(":{l}")).unwrap_or_default();
    log::warn!(
        "{}{line}: the experiment's start values replace those of --fmu {unit}={}: {}; --set {unit}.NAME=VALUE sets one \
         (or leave them out of the experiment to run with the FMU's)",
        exp.file.display(),
        path.display(),
        replaced.join(", ")
    );
}

pub use cosim_master::Propagation;

/// Parses a `--propagation` value.
pub fn parse_propagation(s: &str) -> Result<Propagation, String> {
    match s {
        "sequential" => Ok(Propagation::Sequential),
        "jacobi" => Ok(Propagation::Jacobi),
        "jacobi-start-values" => Ok(Propagation::JacobiStartValues),
        _ => Err(format!("{s:?}: expected sequential, jacobi or jacobi-start-values")),
    }
}

/// `ssp [FILES] --out DIR`: writes `<out>/<experiment>.ssp` per experiment.
pub fn ssp(experiments: &[std::path::PathBuf], out: &Path, dist: &Path, fmus: &[String]) -> Result<(), CliError> {
    let mut overrides = Vec::new();
    if experiments.is_empty() {
        overrides.push(("plant".to_string(), dist.join("ServoPlant.fmu")));
        overrides.push(("ident".to_string(), dist.join("ServoIdentifier.fmu")));
    }
    for spec in fmus {
        let (name, path) = spec.split_once('=').ok_or_else(|| CliError::Other(format!("--fmu {spec:?}: expected NAME=PATH")))?;
        overrides.push((name.to_string(), std::path::PathBuf::from(path)));
    }
    let exps: Vec<Experiment> = if experiments.is_empty() {
        crate::experiments::parse_all(&crate::experiments::SSP_DEFAULT)?
    } else {
        experiments.iter().map(|f| Experiment::from_file(f)).collect::<Result<_, _>>()?
    };
    ssp_out(out, experiments, &exps, &overrides)?;
    for p in cosim_master::ssp::write_experiments(exps, out, &overrides)? {
        let size = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        println!("wrote {} ({} kB)", p.display(), size / 1024);
    }
    Ok(())
}

/// The checks of `ssp --out` (a folder shared with other files: by default `package`'s):
/// no archive it writes is one it reads.
fn ssp_out(
    out: &Path,
    files: &[std::path::PathBuf],
    exps: &[Experiment],
    overrides: &[(String, std::path::PathBuf)],
) -> Result<(), CliError> {
    use crate::out_dir::{Input, Kind, Outputs};
    let outputs = Outputs::new("ssp", Kind::Shared, exps.iter().map(|e| format!("{}.ssp", e.name)));
    let mut inputs: Vec<Input> = files.iter().map(|f| Input::new("the experiment file", f)).collect();
    for e in exps {
        for f in &e.fmus {
            let path = overrides.iter().find(|(n, _)| *n == f.name).map_or(&f.path, |(_, p)| p);
            inputs.push(Input::new("the FMU", path));
        }
    }
    Ok(crate::out_dir::check(out, &outputs, &inputs).map(|_| ())?)
}

/// `run FILE`: runs one experiment and writes `<out>/<name>.csv`.
pub fn run(experiment: &Path, out: Option<&Path>, fmus: &[String]) -> Result<(), CliError> {
    run_with(experiment, out, fmus, &RunOptions::default())
}

/// `run FILE` with options; `FILE` is an experiment file or an SSP archive (`.ssp`).
pub fn run_with(experiment: &Path, out: Option<&Path>, fmus: &[String], opts: &RunOptions) -> Result<(), CliError> {
    // In `run`'s supervised worker process, the run is published to the supervisor
    // (cosim_master::supervise), and the end says whether the worker reported by itself.
    let worker = cosim_master::supervise::Worker::from_env();
    let result = run_body(experiment, out, fmus, opts, worker.as_ref());
    if let Some(w) = &worker {
        w.finish(result.is_ok());
    }
    result
}

fn run_body(
    experiment: &Path,
    out: Option<&Path>,
    fmus: &[String],
    opts: &RunOptions,
    worker: Option<&cosim_master::supervise::Worker>,
) -> Result<(), CliError> {
    use cosim_master::experiment::FmuCache;
    // The SSP's extraction folder lives until the FMUs are loaded (they are extracted again).
    let (exp, _ssp_dir) = read_experiment(experiment, fmus, opts)?;
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| Path::new("results").join(&exp.name));
    run_out(&out, experiment, &exp)?;
    let mut cache = FmuCache::new();
    let loaded = exp.load_fmus(&mut cache)?;
    check_start_sets(&exp, &loaded, &parse_start_sets(&opts.sets)?)?;
    let mut sys = exp.build(&loaded)?;
    sys.set_propagation(opts.propagation);
    let mut cfg = exp.run_config();
    std::fs::create_dir_all(&out).map_err(|e| CliError::Other(format!("{}: {e}", out.display())))?;
    if let Some(w) = worker {
        let units = exp.fmus.iter().zip(&loaded).map(|(f, fmu)| (f.name.clone(), f.path.clone(), fmu.is_fmi3())).collect();
        // The columns of arrays sized by structural parameters follow once the units are
        // initialized (the sink's `RowHook::columns`).
        let rows = w.begin(&out.join(format!("{}.partial.csv", exp.name)), units, sys.recorded_names());
        cfg.activity = Some(w.activity());
        cfg.on_row = Some(Box::new(rows));
        cfg.on_hang = Some(w.hang_handler());
    }
    let bar = progress_bar(1000, &exp.name);
    let b = bar.clone();
    cfg.progress = Some(Box::new(move |f| b.set_position((f * 1000.0) as u64)));
    let t0 = std::time::Instant::now();
    let result = sys.run(cfg);
    let wall = t0.elapsed();
    bar.finish_and_clear();
    let rec = result.inspect_err(|e| write_partial(e, &out.join(format!("{}.partial.csv", exp.name))))?;
    let csv = out.join(format!("{}.csv", exp.name));
    rec.write_csv(&csv).map_err(|e| CliError::Other(format!("{}: {e}", csv.display())))?;
    print_run(&exp, &rec, wall, &csv);
    Ok(())
}

/// The checks of `run --out` (a folder shared with other files).
fn run_out(out: &Path, experiment: &Path, exp: &Experiment) -> Result<(), CliError> {
    use crate::out_dir::{Input, Kind, Outputs};
    let outputs = Outputs::new("run", Kind::Shared, [format!("{}.csv", exp.name), format!("{}.partial.csv", exp.name)]);
    let mut inputs = vec![Input::new("the experiment file", experiment)];
    inputs.extend(exp.fmus.iter().map(|f| Input::new("the FMU", &f.path)));
    Ok(crate::out_dir::check(out, &outputs, &inputs).map(|_| ())?)
}

/// The experiment file or SSP archive, with `--step` and `--fmu` applied; for an SSP also the
/// folder it was extracted to, which must live until its FMUs are loaded.
fn read_experiment(experiment: &Path, fmus: &[String], opts: &RunOptions) -> Result<(Experiment, Option<tempfile::TempDir>), CliError> {
    let (mut exp, dir) = if cosim_master::ssp::is_ssp(experiment) {
        let s = cosim_master::ssp::read_ssp(experiment, opts.step)?;
        (s.experiment, Some(s.dir))
    } else {
        (Experiment::from_file(experiment)?, None)
    };
    if let Some(h) = opts.step {
        exp.step = cosim_master::StepPlan::Fixed(h);
    }
    let sets = parse_start_sets(&opts.sets)?;
    for spec in fmus {
        let (name, path) = spec.split_once('=').ok_or_else(|| CliError::Other(format!("--fmu {spec:?}: expected NAME=PATH")))?;
        exp.set_fmu_path(name, path.into())?;
        warn_replaced_starts(&exp, name, Path::new(path), &sets);
    }
    for (unit, var, value) in sets {
        if !exp.fmus.iter().any(|f| f.name == unit) {
            let units: Vec<&str> = exp.fmus.iter().map(|f| f.name.as_str()).collect();
            let why = format!("--set {unit}.{var}={value}: the experiment has no unit {unit:?} (its units: {})", units.join(", "));
            return Err(CliError::Other(why));
        }
        exp.set_start(&unit, &var, value)?;
    }
    Ok((exp, dir))
}

/// After a failed or discarded step, the rows recorded before it, to `path`.
fn write_partial(e: &cosim_master::MasterError, path: &Path) {
    let partial = match e {
        cosim_master::MasterError::Failed { partial, .. }
        | cosim_master::MasterError::Discarded { partial, .. }
        | cosim_master::MasterError::ModelExchange { partial, .. } => partial,
        _ => return,
    };
    if partial.write_csv(path).is_ok() {
        eprintln!("wrote the {} rows recorded before the failure to {}", partial.rows(), path.display());
    }
}

/// Most final values `run` prints: a recorded array may add thousands of columns.
const MAX_FINAL_VALUES: usize = 64;

/// What a finished run prints: its time, rows and file, and the final values (the first
/// [`MAX_FINAL_VALUES`] of them).
fn print_run(exp: &Experiment, rec: &cosim_master::Recording, wall: std::time::Duration, csv: &Path) {
    // A unit that asked to end the simulation ended the run before the stop time.
    let end = if rec.rows() > 0 { rec.row(rec.rows() - 1)[0] } else { exp.stop };
    let ended_early = if end < exp.stop { format!(", ended at t = {end} at a unit's request") } else { String::new() };
    let steps = ((end - exp.start)
        / match &exp.step {
            cosim_master::StepPlan::Fixed(h) | cosim_master::StepPlan::Jitter { h, .. } => *h,
            cosim_master::StepPlan::Schedule(s) => s[0].1,
        })
    .round();
    println!(
        "{}: {} s simulated{ended_early} in {:.1} ms wall ({} rows, about {:.0} steps), wrote {}",
        exp.name,
        end - exp.start,
        wall.as_secs_f64() * 1e3,
        rec.rows(),
        steps,
        csv.display()
    );
    if rec.rows() > 0 {
        let last = rec.row(rec.rows() - 1);
        println!("final values at t = {}:", last[0]);
        for (n, v) in rec.names.iter().zip(&last[1..]).take(MAX_FINAL_VALUES) {
            println!("  {n:<22} {}", shortest(*v));
        }
        if rec.names.len() > MAX_FINAL_VALUES {
            println!("  ... and {} more columns (all in the CSV)", rec.names.len() - MAX_FINAL_VALUES);
        }
    }
}

/// A value as `{}` prints it (the shortest text that reads back as the same number), in
/// exponent form where that would spell out more than a few zeros (a ball at rest on the
/// floor at 2.2e-308 m printed 310 characters).
fn shortest(v: f64) -> String {
    let magnitude = v.abs();
    if magnitude != 0.0 && !(1e-5..1e16).contains(&magnitude) { format!("{v:e}") } else { v.to_string() }
}

pub fn paper(out: &Path, dist: &Path, build: bool, threads: Option<usize>) -> Result<(), CliError> {
    crate::paper::run_paper(out, dist, build, threads)
}

#[cfg(test)]
mod tests {
    /// Short, and read back to the same bits; ordinary values as before.
    #[test]
    fn final_values_print_short_and_exact() {
        for v in [0.0, 1.0, 25.972457929893526, -3.22265625, 2.2250738585072014e-308, 1e20, -4.2e-7, 0.00001] {
            let s = super::shortest(v);
            assert!(s.len() <= 24, "{s}");
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{s}");
        }
        assert_eq!(super::shortest(25.972457929893526), "25.972457929893526");
        assert_eq!(super::shortest(2.2250738585072014e-308), "2.2250738585072014e-308");
    }
}
