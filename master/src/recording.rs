//! What a run records: the [`Recording`] it returns, and the plan by which each row is read.

use fmi_importer::{BooleanRef, FmiError, Instance, IntegerRef, RealRef, VarRef};

use crate::activity::{Activity, Call};
use crate::system::{Probe, Unit};

/// What was recorded: one row per recorded communication point, `time` first.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Column names without `time`, as given (`unit.variable`).
    pub names: Vec<String>,
    /// Row-major: `[t, v_1, ..., v_n]` per row.
    pub data: Vec<f64>,
}

impl Recording {
    /// An empty recording of `names` with room for `rows` rows (at most 2 GiB reserved).
    pub fn with_capacity(names: Vec<String>, rows: usize) -> Self {
        let width = names.len() + 1;
        Recording { names, data: Vec::with_capacity(rows.saturating_mul(width).min(1 << 28)) }
    }

    pub fn width(&self) -> usize {
        self.names.len() + 1
    }

    pub fn rows(&self) -> usize {
        self.data.len() / self.width()
    }

    pub fn row(&self, i: usize) -> &[f64] {
        let w = self.width();
        &self.data[i * w..(i + 1) * w]
    }

    pub fn time(&self) -> Vec<f64> {
        self.data.chunks_exact(self.width()).map(|r| r[0]).collect()
    }

    pub fn index(&self, name: &str) -> Option<usize> {
        if name == "time" {
            return Some(0);
        }
        self.names.iter().position(|n| n == name).map(|i| i + 1)
    }

    /// A copy of one column (`time` or a recorded name).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.index(name)?;
        Some(self.data.chunks_exact(self.width()).map(|r| r[i]).collect())
    }

    /// Writes `time,<names...>` and one line per row, each number in its shortest form that
    /// reads back to the same f64 (`NaN`, `inf`, `-inf` for the non-finite). Atomic: a reader never sees a half-written file.
    pub fn write_csv(&self, path: &std::path::Path) -> std::io::Result<()> {
        use std::io::Write;
        let header = std::iter::once("time").chain(self.names.iter().map(String::as_str));
        crate::table::write_csv(path, header, |w| {
            let mut buf = ryu::Buffer::new();
            let mut line = Vec::with_capacity(32 * self.width());
            for row in self.data.chunks_exact(self.width()) {
                line.clear();
                crate::table::push_numbers(&mut line, &mut buf, row);
                w.write_all(&line)?;
            }
            Ok(())
        })
    }
}

/// One batched get of one type from one unit: the handles, and the row columns their values
/// go to.
struct Batch<R> {
    refs: Vec<R>,
    columns: Vec<usize>,
}

impl<R> Default for Batch<R> {
    fn default() -> Self {
        Batch { refs: Vec::new(), columns: Vec::new() }
    }
}

impl<R: Copy> Batch<R> {
    fn push(&mut self, handle: R, column: usize) {
        self.refs.push(handle);
        self.columns.push(column);
    }

    /// The first column when the batch's columns follow one another (the values can then be
    /// read straight into the row, as the probes of one unit usually are).
    fn consecutive_from(&self) -> Option<usize> {
        let first = *self.columns.first()?;
        self.columns.iter().enumerate().all(|(i, &c)| c == first + i).then_some(first)
    }
}

/// Per unit, one batched call per type; `reals_at` is the first column of the Real batch
/// when its columns follow one another.
#[derive(Default)]
struct UnitBatches {
    reals: Batch<RealRef>,
    reals_at: Option<usize>,
    integers: Batch<IntegerRef>,
    booleans: Batch<BooleanRef>,
}

/// How a row is read at a recorded communication point: per unit one `fmi2GetReal`,
/// `fmi2GetInteger` and `fmi2GetBoolean` for all its recorded variables. Real values whose
/// columns follow one another are read straight into the row, the others into a buffer and
/// scattered. The buffers are allocated once, so sampling allocates nothing.
pub(crate) struct RecordingPlan {
    units: Vec<UnitBatches>,
    width: usize,
    reals: Vec<f64>,
    integers: Vec<i32>,
    booleans: Vec<bool>,
}

impl RecordingPlan {
    /// The plan for `probes` (column `c + 1` is probe `c`, column 0 the time) over `units`
    /// units.
    pub(crate) fn new(units: usize, probes: &[Probe]) -> Self {
        let mut batches: Vec<UnitBatches> = (0..units).map(|_| UnitBatches::default()).collect();
        for (c, p) in probes.iter().enumerate() {
            let unit = &mut batches[p.unit];
            match p.var {
                VarRef::Real(r) => unit.reals.push(r, c + 1),
                VarRef::Integer(r) => unit.integers.push(r, c + 1),
                VarRef::Boolean(r) => unit.booleans.push(r, c + 1),
                VarRef::String(_) => unreachable!("refused in System::record"),
            }
        }
        for b in &mut batches {
            b.reals_at = b.reals.consecutive_from();
        }
        let most = batches.iter().map(|b| b.reals.refs.len().max(b.integers.refs.len()).max(b.booleans.refs.len())).max().unwrap_or(0);
        RecordingPlan {
            units: batches,
            width: probes.len() + 1,
            reals: vec![0.0; most],
            integers: vec![0; most],
            booleans: vec![false; most],
        }
    }

    /// Appends the row of communication point `t`, read from `units`, to `data`; on an error
    /// `data` is left as it was.
    #[inline]
    pub(crate) fn sample(&mut self, t: f64, units: &mut [Unit], act: &Activity, data: &mut Vec<f64>) -> Result<(), FmiError> {
        let start = data.len();
        data.resize(start + self.width, 0.0);
        let row = &mut data[start..];
        row[0] = t;
        let read = self.units.iter().zip(units.iter_mut()).enumerate().try_for_each(|(u, (plan, unit))| {
            Self::read_unit(plan, u, &mut unit.inst, act, row, (&mut self.reals, &mut self.integers, &mut self.booleans))
        });
        if read.is_err() {
            data.truncate(start);
        }
        read
    }

    /// Reads one unit's recorded values into `row`, through the buffers where needed.
    #[inline]
    fn read_unit(
        plan: &UnitBatches,
        u: usize,
        inst: &mut Instance,
        act: &Activity,
        row: &mut [f64],
        (reals, integers, booleans): (&mut [f64], &mut [i32], &mut [bool]),
    ) -> Result<(), FmiError> {
        let n = plan.reals.refs.len();
        if n > 0 {
            act.calling(u, Call::GetReal);
            match plan.reals_at {
                Some(first) => inst.get_reals(&plan.reals.refs, &mut row[first..first + n])?,
                None => {
                    inst.get_reals(&plan.reals.refs, &mut reals[..n])?;
                    for (c, v) in plan.reals.columns.iter().zip(&reals[..n]) {
                        row[*c] = *v;
                    }
                }
            }
        }
        let n = plan.integers.refs.len();
        if n > 0 {
            act.calling(u, Call::GetInteger);
            inst.get_integers(&plan.integers.refs, &mut integers[..n])?;
            for (c, v) in plan.integers.columns.iter().zip(&integers[..n]) {
                row[*c] = *v as f64;
            }
        }
        let n = plan.booleans.refs.len();
        if n > 0 {
            act.calling(u, Call::GetBoolean);
            inst.get_booleans(&plan.booleans.refs, &mut booleans[..n])?;
            for (c, v) in plan.booleans.columns.iter().zip(&booleans[..n]) {
                row[*c] = if *v { 1.0 } else { 0.0 };
            }
        }
        Ok(())
    }
}
