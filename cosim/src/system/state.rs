//! The values of a run in buffers allocated before the first step: a step
//! allocates nothing.

use std::ops::{Index, IndexMut, Range};

use crate::Error;
use crate::fmu::Instance;
use crate::model_description::VarType;

use super::connections::Link;
use super::plan::{Fetch, Plan, Push};
use super::results::Recording;

/// The buffers a value travels in: Enumerations as Integers, Booleans as
/// fmi2Boolean.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
    Real,
    Int,
    Bool,
}

/// One of each kind: the per-type parts of a read, a set or a buffer, indexed by [`Kind`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct PerKind<T> {
    pub(super) real: T,
    pub(super) int: T,
    pub(super) bool: T,
}

impl<T> Index<Kind> for PerKind<T> {
    type Output = T;
    fn index(&self, kind: Kind) -> &T {
        match kind {
            Kind::Real => &self.real,
            Kind::Int => &self.int,
            Kind::Bool => &self.bool,
        }
    }
}

impl<T> IndexMut<Kind> for PerKind<T> {
    fn index_mut(&mut self, kind: Kind) -> &mut T {
        match kind {
            Kind::Real => &mut self.real,
            Kind::Int => &mut self.int,
            Kind::Bool => &mut self.bool,
        }
    }
}

impl<T> PerKind<Vec<T>> {
    /// Whether there are no Integers and no Booleans (Reals or nothing).
    pub(super) fn reals_only(&self) -> bool {
        self.int.is_empty() && self.bool.is_empty()
    }
}

/// Slots of a buffer that one set or one recorded row takes its values
/// from: consecutive ones (the usual case, as the reads lay them out) are a
/// slice of the buffer as it is, others are gathered.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) enum Gather {
    Run(Range<usize>),
    Each(Vec<usize>),
}

impl Default for Gather {
    fn default() -> Gather {
        Gather::Each(Vec::new())
    }
}

impl Gather {
    pub(super) fn new(slots: Vec<usize>) -> Gather {
        match slots.first() {
            Some(&first) if slots.windows(2).all(|w| w[1] == w[0] + 1) => {
                Gather::Run(first..first + slots.len())
            }
            _ => Gather::Each(slots),
        }
    }

    /// The slots, in order.
    pub(super) fn slots(&self) -> impl Iterator<Item = usize> + '_ {
        let (run, each) = match self {
            Gather::Run(run) => (run.clone(), &[][..]),
            Gather::Each(each) => (0..0, &each[..]),
        };
        run.chain(each.iter().copied())
    }

    /// Their values in `values`: a slice of it, or gathered in `scratch`.
    fn of<'a, T: Copy>(&self, values: &'a [T], scratch: &'a mut Vec<T>) -> &'a [T] {
        match self {
            Gather::Run(run) => &values[run.clone()],
            Gather::Each(slots) => {
                scratch.clear();
                scratch.extend(slots.iter().map(|&s| values[s]));
                scratch
            }
        }
    }

    /// Their values in `values` appended to `to`.
    fn append_to<T: Copy>(&self, to: &mut Vec<T>, values: &[T]) {
        match self {
            Gather::Run(run) => to.extend_from_slice(&values[run.clone()]),
            Gather::Each(slots) => to.extend(slots.iter().map(|&s| values[s])),
        }
    }
}

pub(super) fn kind_of(t: VarType) -> Option<Kind> {
    match t {
        VarType::Real => Some(Kind::Real),
        VarType::Integer | VarType::Enumeration => Some(Kind::Int),
        VarType::Boolean => Some(Kind::Bool),
        VarType::String => None,
    }
}

/// Connector values, one row of each type per step (and, in Gauss-Seidel,
/// one for the last point), row-major.
#[derive(Clone, Debug, Default)]
pub(crate) struct Inputs {
    pub(super) rows: usize,
    pub(super) real: Vec<f64>,
    pub(super) int: Vec<i32>,
    pub(super) bool: Vec<i32>,
}

impl Inputs {
    /// The values of the connector `slots` (per kind) in each of the first
    /// `n` rows, row-major: a replay's sets, gathered before it is timed.
    pub(super) fn rows(&self, slots: &PerKind<Gather>, n: usize) -> Rows {
        fn gather<T: Copy>(values: &[T], rows: usize, slots: &Gather, n: usize) -> Vec<T> {
            let width = values.len().checked_div(rows).unwrap_or(0);
            (0..n)
                .flat_map(|k| slots.slots().map(move |s| values[k * width + s]))
                .collect()
        }
        Rows {
            real: gather(&self.real, self.rows, &slots.real, n),
            int: gather(&self.int, self.rows, &slots.int, n),
            bool: gather(&self.bool, self.rows, &slots.bool, n),
        }
    }

    /// The connector value of `link` that step `k` started with, as recorded (f64).
    pub(super) fn value(&self, link: &Link, k: usize) -> f64 {
        fn at<T: Copy + Into<f64>>(values: &[T], rows: usize, k: usize, slot: usize) -> f64 {
            values[k * (values.len() / rows) + slot].into()
        }
        match link.kind {
            Kind::Real => at(&self.real, self.rows, k, link.slot),
            Kind::Int => at(&self.int, self.rows, k, link.slot),
            Kind::Bool => at(&self.bool, self.rows, k, link.slot),
        }
    }
}

/// One FMU's connected inputs, a row per step ([`Inputs::rows`]).
pub(super) struct Rows {
    pub(super) real: Vec<f64>,
    pub(super) int: Vec<i32>,
    pub(super) bool: Vec<i32>,
}

/// The values of a run: what was read (by slot), the connector values (by
/// link slot), the scratch buffers of the sets, and the recording.
pub(super) struct State {
    pub(super) real: Vec<f64>,
    pub(super) int: Vec<i32>,
    pub(super) bool: Vec<i32>,
    pub(super) connector_real: Vec<f64>,
    pub(super) connector_int: Vec<i32>,
    pub(super) connector_bool: Vec<i32>,
    pub(super) scratch_real: Vec<f64>,
    pub(super) scratch_int: Vec<i32>,
    pub(super) scratch_bool: Vec<i32>,
    pub(super) recording: Recording,
    pub(super) inputs: Option<Inputs>,
}

impl State {
    /// Everything allocated up front: a step allocates nothing.
    pub(super) fn new(plan: &Plan, links: &[Link], n_steps: usize) -> State {
        let count = |k: Kind| links.iter().filter(|l| l.kind == k).count();
        let rows = n_steps + 1;
        State {
            real: vec![0.0; plan.slots[Kind::Real]],
            int: vec![0; plan.slots[Kind::Int]],
            bool: vec![0; plan.slots[Kind::Bool]],
            // Connector values start at zero (what plain Jacobi steps with first).
            connector_real: vec![0.0; count(Kind::Real)],
            connector_int: vec![0; count(Kind::Int)],
            connector_bool: vec![0; count(Kind::Bool)],
            scratch_real: Vec::with_capacity(count(Kind::Real)),
            scratch_int: Vec::with_capacity(count(Kind::Int)),
            scratch_bool: Vec::with_capacity(count(Kind::Bool)),
            recording: Recording {
                columns: plan.columns.clone(),
                time: Vec::with_capacity(rows),
                values: Vec::with_capacity(rows * plan.columns.len()),
            },
            inputs: None,
        }
    }

    pub(super) fn fetch(&mut self, f: &Fetch, instance: &mut Instance) -> Result<(), Error> {
        let PerKind { real, int, bool } = &f.vrs;
        if !real.is_empty() {
            let at = f.at[Kind::Real];
            instance.get_real(real, &mut self.real[at..at + real.len()])?;
        }
        if !int.is_empty() {
            let at = f.at[Kind::Int];
            instance.get_integer(int, &mut self.int[at..at + int.len()])?;
        }
        if !bool.is_empty() {
            let at = f.at[Kind::Bool];
            instance.get_boolean(bool, &mut self.bool[at..at + bool.len()])?;
        }
        Ok(())
    }

    /// Sets the inputs of `p` from the connector values.
    pub(super) fn push(&mut self, p: &Push, instance: &mut Instance) -> Result<(), Error> {
        self.push_from::<false>(p, instance)
    }

    /// Sets the inputs of `p` straight from the values read (a Gauss-Seidel point).
    pub(super) fn push_reads(&mut self, p: &Push, instance: &mut Instance) -> Result<(), Error> {
        self.push_from::<true>(p, instance)
    }

    /// Sets the inputs of `p` from the values read (`READS`) or the connector values.
    fn push_from<const READS: bool>(
        &mut self,
        p: &Push,
        instance: &mut Instance,
    ) -> Result<(), Error> {
        let PerKind { real, int, bool } = &p.vrs;
        let slots = &p.from;
        let (reals, ints, bools) = if READS {
            (&self.real, &self.int, &self.bool)
        } else {
            (
                &self.connector_real,
                &self.connector_int,
                &self.connector_bool,
            )
        };
        let s = &mut self.scratch_real;
        push(s, reals, &slots[Kind::Real], real, |v, x| {
            instance.set_real(v, x)
        })?;
        let s = &mut self.scratch_int;
        push(s, ints, &slots[Kind::Int], int, |v, x| {
            instance.set_integer(v, x)
        })?;
        let s = &mut self.scratch_bool;
        push(s, bools, &slots[Kind::Bool], bool, |v, x| {
            instance.set_boolean(v, x)
        })
    }

    /// Keeps the connector values this step starts with, or the last point
    /// has (a capturing run).
    pub(super) fn capture(&mut self) {
        if let Some(inputs) = &mut self.inputs {
            inputs.rows += 1;
            inputs.real.extend_from_slice(&self.connector_real);
            inputs.int.extend_from_slice(&self.connector_int);
            inputs.bool.extend_from_slice(&self.connector_bool);
        }
    }

    /// A read value as recorded (f64).
    pub(super) fn value(&self, column: (Kind, usize)) -> f64 {
        recorded(&self.real, &self.int, &self.bool, column)
    }

    /// The connector value of `link` from the read value in `source`.
    pub(super) fn connect(&mut self, link: &Link, source: usize) {
        match link.kind {
            Kind::Real => self.connector_real[link.slot] = self.real[source],
            Kind::Int => self.connector_int[link.slot] = self.int[source],
            Kind::Bool => self.connector_bool[link.slot] = self.bool[source],
        }
    }

    pub(super) fn record(&mut self, plan: &Plan, t: f64) {
        let State {
            real,
            int,
            bool,
            recording,
            ..
        } = self;
        recording.time.push(t);
        match &plan.record_reals {
            Some(slots) => slots.append_to(&mut recording.values, real),
            None => {
                let row = plan.record.iter().map(|&c| recorded(real, int, bool, c));
                recording.values.extend(row);
            }
        }
    }
}

/// The read value in `(kind, slot)` as recorded (f64).
fn recorded(real: &[f64], int: &[i32], bool: &[i32], (kind, slot): (Kind, usize)) -> f64 {
    match kind {
        Kind::Real => real[slot],
        Kind::Int => f64::from(int[slot]),
        Kind::Bool => f64::from(bool[slot]),
    }
}

/// Sets the variables `vrs` of one kind (none: no call) to the `values` of
/// `slots` (gathered in `scratch` unless they are consecutive).
fn push<T: Copy>(
    scratch: &mut Vec<T>,
    values: &[T],
    slots: &Gather,
    vrs: &[u32],
    set: impl FnOnce(&[u32], &[T]) -> Result<(), Error>,
) -> Result<(), Error> {
    if vrs.is_empty() {
        return Ok(());
    }
    set(vrs, slots.of(values, scratch))
}

#[cfg(test)]
mod tests {
    use super::Gather;

    /// Consecutive slots are a slice of the buffer, any others a gather:
    /// either way a set or a row takes the values of its slots, in order.
    #[test]
    fn a_gather_takes_the_values_of_its_slots_in_order() {
        let values = [10.0, 11.0, 12.0, 13.0, 14.0];
        let cases: [(&[usize], bool); 5] = [
            (&[1, 2, 3], true),
            (&[4], true),
            (&[3, 1], false),
            (&[0, 2], false),
            (&[], false),
        ];
        for (slots, run) in cases {
            let gather = Gather::new(slots.to_vec());
            assert_eq!(matches!(gather, Gather::Run(_)), run, "{slots:?}");
            let expected: Vec<f64> = slots.iter().map(|&s| values[s]).collect();
            assert_eq!(gather.slots().collect::<Vec<_>>(), slots);
            let mut scratch = Vec::new();
            assert_eq!(gather.of(&values, &mut scratch), expected);
            let mut row = vec![0.5];
            gather.append_to(&mut row, &values);
            assert_eq!(row[1..], expected);
        }
    }
}
