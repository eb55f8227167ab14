//! Plant and identifier wired together without FMI, in the order an FMI master uses:
//! set the identifier's `x`, read `u`, set the plant's `u` and `d`, step both.
//! Used by the tests and as the "direct" limit the FMI path is benchmarked against.

use serde::{Deserialize, Serialize};

use crate::identifier::{Identifier, IdentifierOutputs, IdentifierParams};
use crate::plant::{Plant, PlantParams};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ClosedLoop {
    pub plant: Plant,
    pub ident: Identifier,
    /// Disturbance acceleration applied to the plant.
    pub d: f64,
}

impl ClosedLoop {
    /// Both units start at t = 0 with no disturbance.
    pub fn new(plant: PlantParams, ident: IdentifierParams) -> Result<ClosedLoop, String> {
        Ok(ClosedLoop { plant: Plant::new(plant)?, ident: Identifier::new(ident, 0.0)?, d: 0.0 })
    }

    /// Feed the current measurement to the identifier and return its outputs at the current
    /// time (what a master would read at this communication point).
    pub fn sample(&mut self) -> &IdentifierOutputs {
        self.ident.set_x(self.plant.x_measured());
        self.ident.outputs()
    }

    /// One communication step of length `h`.
    pub fn step(&mut self, h: f64) -> Result<(), String> {
        self.ident.set_x(self.plant.x_measured());
        let u = self.ident.outputs().u;
        self.plant.set_u(u);
        self.plant.set_d(self.d);
        self.plant.step(h)?;
        self.ident.step(h)
    }

    pub fn time(&self) -> f64 {
        self.ident.time()
    }
}
