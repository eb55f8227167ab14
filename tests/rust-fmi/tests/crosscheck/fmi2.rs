//! The FMI 2.0 side of the fmi crate behind the crosscheck's `Slave`.

use std::path::Path;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, Instance};
use fmi::traits::FmiImport;

use super::{Kind, Scalar, Slave, Variable, Variables};

/// One FMU loaded through the fmi crate's FMI 2.0 import.
pub struct Unit2 {
    _import: Fmi2Import,
    inst: Instance<fmi::CS>,
    vars: Variables,
}

impl Unit2 {
    pub fn load(name: &str, path: &Path) -> Unit2 {
        let import: Fmi2Import = fmi::import::from_path(path).unwrap_or_else(|e| panic!("fmi crate cannot import {}: {e}", path.display()));
        let mut vars = Variables::default();
        for v in import.model_description().get_model_variables() {
            use fmi::schema::fmi2::ScalarVariableElement as E;
            let kind = match v.elem {
                E::Real(_) => Kind::Float,
                E::Integer(_) => Kind::Int,
                E::Boolean(_) => Kind::Bool,
                _ => continue,
            };
            vars.insert(&v.name, v.value_reference, kind);
        }
        let inst = import.instantiate_cs(name, false, false).unwrap_or_else(|e| panic!("instantiate {name}: {e}"));
        Unit2 { _import: import, inst, vars }
    }
}

impl Slave for Unit2 {
    fn variables(&self) -> &Variables {
        &self.vars
    }

    fn read(&mut self, var: Variable) -> Scalar {
        let vr = [var.vr];
        match var.kind {
            Kind::Float => {
                let mut v = [0.0];
                self.inst.get_real(&vr, &mut v).unwrap();
                Scalar::Float(v[0])
            }
            Kind::Int => {
                let mut v = [0];
                self.inst.get_integer(&vr, &mut v).unwrap();
                Scalar::Int(v[0])
            }
            Kind::Bool => {
                let mut v = [0];
                self.inst.get_boolean(&vr, &mut v).unwrap();
                Scalar::Bool(v[0] != 0)
            }
        }
    }

    fn write(&mut self, var: Variable, value: Scalar) {
        let vr = [var.vr];
        let status = match value {
            Scalar::Float(x) => self.inst.set_real(&vr, &[x]).map(|_| ()),
            Scalar::Int(i) => self.inst.set_integer(&vr, &[i]).map(|_| ()),
            Scalar::Bool(b) => self.inst.set_boolean(&vr, &[b as i32]).map(|_| ()),
        };
        status.unwrap_or_else(|e| panic!("set value reference {}: {e}", var.vr));
    }

    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: f64) {
        self.inst.setup_experiment(tolerance, start, Some(stop)).unwrap();
    }

    fn enter_initialization_mode(&mut self) {
        self.inst.enter_initialization_mode().unwrap();
    }

    fn exit_initialization_mode(&mut self) {
        self.inst.exit_initialization_mode().unwrap();
    }

    fn do_step(&mut self, t: f64, h: f64) {
        self.inst.do_step(t, h, true).unwrap();
    }

    fn terminate(&mut self) {
        self.inst.terminate().unwrap();
    }
}
