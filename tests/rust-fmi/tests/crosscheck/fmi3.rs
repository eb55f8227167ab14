//! The FMI 3.0 side of the fmi crate behind the crosscheck's `Slave`.

use std::collections::HashMap;
use std::path::Path;

use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS;
use fmi::fmi3::schema::{AbstractVariableTrait, ArrayableVariableTrait, Dimension, Variable as Declared};
use fmi::fmi3::{CoSimulation, Common, Fmi3Model, GetSet};
use fmi::traits::FmiImport;

use super::{Kind, Scalar, Slave, Variable, Variables};

/// One FMU loaded through the fmi crate's FMI 3.0 import.
pub struct Unit3 {
    _import: Fmi3Import,
    inst: InstanceCS,
    vars: Variables,
    /// `Float64` arrays of fixed size: value reference and number of elements.
    arrays: HashMap<String, (u32, usize)>,
    /// What `setup_experiment` was given: FMI 3.0 passes it to fmi3EnterInitializationMode.
    experiment: (Option<f64>, f64, f64),
}

impl Unit3 {
    pub fn load(name: &str, path: &Path) -> Unit3 {
        let import = import_with(path, FMI_SCHEMA_0_8_GAPS).unwrap_or_else(|e| panic!("fmi crate cannot import {}: {e}", path.display()));
        let mut vars = Variables::default();
        let mut arrays = HashMap::new();
        for declared in &import.model_description().model_variables.variables {
            let (var, kind, dims): (&dyn AbstractVariableTrait, Kind, &[Dimension]) = match declared {
                Declared::Float64(v) => (v, Kind::Float, v.dimensions()),
                Declared::Int32(v) => (v, Kind::Int, v.dimensions()),
                Declared::Boolean(v) => (v, Kind::Bool, v.dimensions()),
                _ => continue,
            };
            if dims.is_empty() {
                vars.insert(var.name(), var.value_reference(), kind);
            } else {
                let len =
                    dims.iter().map(|d| d.as_fixed().unwrap_or_else(|| panic!("{}: variable dimension", var.name())) as usize).product();
                arrays.insert(var.name().to_string(), (var.value_reference(), len));
            }
        }
        let inst = import.instantiate_cs(name, false, false, false, false, &[]).unwrap_or_else(|e| panic!("instantiate {name}: {e}"));
        Unit3 { _import: import, inst, vars, arrays, experiment: (None, 0.0, 0.0) }
    }

    /// The FMI version the instance reports (fmi3GetVersion).
    pub fn version(&self) -> String {
        self.inst.get_version().to_string()
    }

    /// All elements of a `Float64` array, in one fmi3GetFloat64 call.
    pub fn array(&mut self, name: &str) -> Vec<f64> {
        let (vr, len) = *self.arrays.get(name).unwrap_or_else(|| panic!("no array {name}"));
        let mut values = vec![f64::NAN; len];
        self.inst.get_float64(&[vr], &mut values).unwrap_or_else(|e| panic!("get {name}: {e}"));
        values
    }
}

/// The archive extracted and its description read by the fmi crate, as `fmi::import::from_path`
/// does, but with the description as `for_fmi_schema_0_8` rewrites it for `gaps`.
pub fn import_with(path: &Path, gaps: &[(&str, &str, Option<&str>)]) -> Result<Fmi3Import, Box<dyn std::error::Error>> {
    let dir = tempfile::Builder::new().prefix("fmi3-crosscheck").tempdir()?;
    zip::ZipArchive::new(std::fs::File::open(path)?)?.extract(dir.path())?;
    let xml = std::fs::read_to_string(dir.path().join("modelDescription.xml"))?;
    Ok(Fmi3Import::new(dir, &for_fmi_schema_0_8(&xml, gaps))?)
}

/// What fmi-schema 0.8.0, the fmi crate's parser, does not read as fmi3ModelDescription.xsd
/// and fmi3Unit.xsd spell it: (element, attribute, the crate's name for it or `None` where
/// the crate has no field for it). Every struct of the crate refuses unknown attributes, so
/// each of these alone makes it refuse our FMI 3.0 descriptions (`each_schema_gap_alone_is_refused`);
/// its import and instances read none of them (they read the instantiation token, the model
/// identifier and the variables' value references and types).
pub const FMI_SCHEMA_0_8_GAPS: &[(&str, &str, Option<&str>)] = &[
    // The crate's FMI 2.0 BaseUnit reads `A`; its FMI 3.0 one `a` (and `k` for `K`, which
    // our units do not use).
    ("BaseUnit", "A", Some("a")),
    // The crate's Float32/Float64 have min and max but no unit, displayUnit, quantity, ...
    ("Float64", "unit", None),
    ("Float64", "displayUnit", None),
];

/// `xml` with the attributes of `gaps` renamed or dropped, and nothing else changed.
pub fn for_fmi_schema_0_8(xml: &str, gaps: &[(&str, &str, Option<&str>)]) -> String {
    use quick_xml::events::{BytesStart, Event};
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut writer = quick_xml::Writer::new(Vec::new());
    loop {
        let event = reader.read_event().expect("our modelDescription.xml is well-formed");
        let rewritten = match &event {
            Event::Eof => break,
            Event::Start(tag) | Event::Empty(tag) => {
                let element = String::from_utf8_lossy(tag.name().as_ref()).into_owned();
                let mut out = BytesStart::new(element.clone());
                for attr in tag.attributes() {
                    let attr = attr.expect("well-formed attribute");
                    let name = String::from_utf8_lossy(attr.key.as_ref()).into_owned();
                    match gaps.iter().find(|(e, a, _)| *e == element && *a == name) {
                        Some((_, _, None)) => {}
                        Some((_, _, Some(renamed))) => out.push_attribute((renamed.as_bytes(), attr.value.as_ref())),
                        None => out.push_attribute(attr),
                    }
                }
                Some(if matches!(event, Event::Start(_)) { Event::Start(out) } else { Event::Empty(out) })
            }
            _ => None,
        };
        writer.write_event(rewritten.unwrap_or(event)).unwrap();
    }
    String::from_utf8(writer.into_inner()).unwrap()
}

impl Slave for Unit3 {
    fn variables(&self) -> &Variables {
        &self.vars
    }

    fn read(&mut self, var: Variable) -> Scalar {
        let vr = [var.vr];
        match var.kind {
            Kind::Float => {
                let mut v = [0.0];
                self.inst.get_float64(&vr, &mut v).unwrap();
                Scalar::Float(v[0])
            }
            Kind::Int => {
                let mut v = [0];
                self.inst.get_int32(&vr, &mut v).unwrap();
                Scalar::Int(v[0])
            }
            Kind::Bool => {
                let mut v = [false];
                self.inst.get_boolean(&vr, &mut v).unwrap();
                Scalar::Bool(v[0])
            }
        }
    }

    fn write(&mut self, var: Variable, value: Scalar) {
        let vr = [var.vr];
        let status = match value {
            Scalar::Float(x) => self.inst.set_float64(&vr, &[x]),
            Scalar::Int(i) => self.inst.set_int32(&vr, &[i]),
            Scalar::Bool(b) => self.inst.set_boolean(&vr, &[b]),
        };
        status.unwrap_or_else(|e| panic!("set value reference {}: {e}", var.vr));
    }

    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: f64) {
        self.experiment = (tolerance, start, stop);
    }

    fn enter_initialization_mode(&mut self) {
        let (tolerance, start, stop) = self.experiment;
        self.inst.enter_initialization_mode(tolerance, start, Some(stop)).unwrap();
    }

    fn exit_initialization_mode(&mut self) {
        self.inst.exit_initialization_mode().unwrap();
    }

    fn do_step(&mut self, t: f64, h: f64) {
        let (mut event_handling_needed, mut terminate, mut early_return, mut reached) = (false, false, false, f64::NAN);
        self.inst.do_step(t, h, true, &mut event_handling_needed, &mut terminate, &mut early_return, &mut reached).unwrap();
        // Without event mode or early return allowed, a completed step must say so.
        assert!(!event_handling_needed && !terminate && !early_return, "fmi3DoStep at t = {t}: event/terminate/early-return set");
        assert_eq!(reached.to_bits(), (t + h).to_bits(), "fmi3DoStep at t = {t}: lastSuccessfulTime {reached}");
    }

    fn terminate(&mut self) {
        self.inst.terminate().unwrap();
    }
}
