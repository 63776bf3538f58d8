//! Test support shared by the front ends' and the models' tests (never called
//! across the C ABI): [`Panicking`], a model that panics on purpose,
//! [`fast_checks_disagree`] and the tests of a model's table, [`model_table_tests!`].

use std::sync::OnceLock;

use model_description::{Causality::*, Kind, ModelInfo, Variability::*, Variable, units};

use crate::checks::{Access, check_value, settable};
use crate::{Experiment, Logger, MachineState, Model, ModelError, StepError, Value, Values};

const VARIABLES: &[Variable] = &[
    Variable::real(&units::DIMENSIONLESS, Input, Continuous)
        .start(0.0)
        .named("panic_at_step"),
    Variable::real(&units::DIMENSIONLESS, Output, Continuous).named("y"),
];

pub const INFO: ModelInfo = ModelInfo {
    description: "panics in a step when panic_at_step != 0",
    ..ModelInfo::new("Panicking", VARIABLES)
};

/// A model whose step panics while its input `panic_at_step` is not 0: what the
/// front ends' panic guards are tested with.
#[derive(Clone)]
pub struct Panicking {
    steps: f64,
}

/// The instantiation token once computed ([`Model::token`]).
static TOKEN: OnceLock<String> = OnceLock::new();

impl Model for Panicking {
    const INFO: &'static ModelInfo = &INFO;
    const TOKEN: &'static OnceLock<String> = &TOKEN;
    type Saved = f64;

    fn new(_: &Values) -> Self {
        Panicking { steps: 0.0 }
    }

    fn calculate(&mut self, values: &mut Values) -> Result<(), String> {
        values.set_real(1usize, self.steps);
        Ok(())
    }

    fn exit_initialization(
        &mut self,
        _: &mut Values,
        _: &Experiment,
        _: &Logger,
    ) -> Result<(), ModelError> {
        Ok(())
    }

    fn do_step(
        &mut self,
        values: &mut Values,
        _: f64,
        _: f64,
        _: &Logger,
    ) -> Result<(), StepError> {
        if values.real(0usize) != 0.0 {
            panic!("deliberate panic in the model");
        }
        self.steps += 1.0;
        Ok(())
    }

    fn save(&self) -> f64 {
        self.steps
    }

    fn restore(&mut self, steps: f64, _: &Values) -> Result<(), String> {
        self.steps = steps;
        Ok(())
    }
}

/// The unit tests every model's variable table owes, for the model type
/// `$model` and the text of docs/reference.md: the table obeys the FMI rules,
/// the reference shows it as it is, and the compact checks of gets and sets
/// agree with it ([`fast_checks_disagree`], on the model as it starts).
#[macro_export]
macro_rules! model_table_tests {
    ($model:ty, $reference:expr) => {
        $crate::model_description::table_tests!(<$model as $crate::Model>::INFO, $reference);

        #[test]
        fn the_fast_checks_of_gets_and_sets_agree_with_the_table() {
            let info = <$model as $crate::Model>::INFO;
            let model = <$model as $crate::Model>::new(&$crate::Values::start(info.variables));
            assert_eq!($crate::testing::fast_checks_disagree(&model), None);
        }
    };
}

/// The first case, if any, in which the compact check a set makes first
/// disagrees with the table's own (`settable` and `check_value`): each variable
/// of `M`, in each machine state, with values at and beyond its range and the
/// non-finite ones. Enumerations may only be sent to the table: their items are
/// looked up there.
pub fn fast_checks_disagree<M: Model>(model: &M) -> Option<String> {
    let table = Access::table(M::INFO.variables);
    for (vr, (v, access)) in M::INFO.variables.iter().zip(table.iter()).enumerate() {
        for machine in MachineState::ALL {
            for value in probes(v) {
                let fast = access.admits(model, vr, machine, value);
                let slow = settable(machine, v).is_ok() && check_value(model, v, vr, value).is_ok();
                // an enumeration's set the fast check leaves to the table is no disagreement
                let left_to_table = matches!(v.kind, Kind::Enumeration { .. }) && !fast;
                if fast != slow && !left_to_table {
                    return Some(format!(
                        "{} = {value:?} in {machine:?}: the fast check says {fast}, the table {slow}",
                        v.name
                    ));
                }
            }
        }
    }
    None
}

/// Values of `v`'s type at and beyond its range, and the usual suspects.
fn probes(v: &Variable) -> Vec<Value> {
    match v.kind {
        Kind::Real { min, max, .. } => {
            let mut x = vec![0.0, 1.0, -1.0, 1e300, -1e300];
            x.extend([f64::INFINITY, f64::NEG_INFINITY, f64::NAN]);
            for bound in [min, max].into_iter().flatten() {
                x.extend([bound, bound.next_down(), bound.next_up()]);
            }
            x.into_iter().map(Value::Float64).collect()
        }
        Kind::Integer { min, max, .. } => {
            let mut n = vec![0, 1, -1, i32::MIN, i32::MAX];
            for bound in [min, max].into_iter().flatten() {
                n.extend([bound, bound.saturating_sub(1), bound.saturating_add(1)]);
            }
            n.into_iter().map(Value::Int32).collect()
        }
        Kind::Enumeration { .. } => (-1..8).map(Value::Int32).collect(),
        Kind::Boolean { .. } => vec![Value::Boolean(false), Value::Boolean(true)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fast_checks_agree_with_the_table() {
        assert_eq!(fast_checks_disagree(&Panicking { steps: 0.0 }), None);
    }
}
