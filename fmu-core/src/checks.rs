//! What may be set: a variable in the current machine state, and a value
//! against its variable's table (range, enumeration items, the model's own
//! check of Reals). A rejected set changes nothing.
//!
//! Every get and set first reads [`Access`], a few bytes per variable taken from
//! the table when the instance is created; only a call that fails those checks
//! goes to the table itself, for its message.

// Numbers in messages: shortest round-trip digits, as in modelDescription.xml.
use model_description::format_real as g;
use model_description::{Causality, Initial, Kind, ValueType, Variability, Variable};

use crate::instance::{MachineState, Mask};
use crate::model::Model;
use crate::values::Value;

/// Whether the variable may be set in the machine state `machine` (FMI 2.0, 3.2.3 and 4.2.4).
pub(crate) fn settable(machine: MachineState, v: &Variable) -> Result<(), &'static str> {
    if machine == MachineState::ContinuousTimeMode
        && !(v.causality == Causality::Input && v.variability == Variability::Continuous)
    {
        return Err("only continuous inputs can be set in continuous-time mode");
    }
    let initial_set = matches!(
        v.effective_initial(),
        Some(Initial::Exact | Initial::Approx)
    );
    match (v.causality, v.variability) {
        (Causality::CalculatedParameter | Causality::Output | Causality::Local, _)
            if !initial_set =>
        {
            Err("it is calculated by the model")
        }
        (Causality::Independent, _) => Err("it is the independent variable"),
        (_, Variability::Constant) => Err("it is a constant"),
        (Causality::Input, _) => Ok(()),
        _ => match machine {
            MachineState::Instantiated | MachineState::InitializationMode => Ok(()),
            _ if v.variability == Variability::Tunable => Ok(()),
            _ => Err("it is a fixed parameter and initialization is over"),
        },
    }
}

/// Whether `value` may be stored in `v` (value reference `vr`): the table's
/// range or enumeration items, and the model's own check of Reals.
pub(crate) fn check_value<M: Model>(
    model: &M,
    v: &Variable,
    vr: usize,
    value: Value,
) -> Result<(), String> {
    match (v.kind, value) {
        (Kind::Real { min, max, .. }, Value::Float64(value)) => {
            model.check_real(vr, value)?;
            if let Some(min) = min
                && value < min
            {
                return Err(format!("{} is below the minimum {}", g(value), g(min)));
            }
            if let Some(max) = max
                && value > max
            {
                return Err(format!("{} is above the maximum {}", g(value), g(max)));
            }
            Ok(())
        }
        (Kind::Integer { min, max, .. }, Value::Int32(value)) => {
            if min.is_some_and(|m| value < m) || max.is_some_and(|m| value > m) {
                Err(format!("{value} is outside [{min:?}, {max:?}]"))
            } else {
                Ok(())
            }
        }
        (Kind::Enumeration { declared_type, .. }, Value::Int32(value)) => {
            match declared_type.item(value) {
                Some(_) => Ok(()),
                None => {
                    let items: Vec<String> = declared_type
                        .items
                        .iter()
                        .map(|i| format!("{} = {}", i.value, i.name))
                        .collect();
                    Err(format!(
                        "{value} is not an item of {} ({})",
                        declared_type.name,
                        items.join(", ")
                    ))
                }
            }
        }
        (Kind::Boolean { .. }, Value::Boolean(_)) => Ok(()),
        (_, value) => Err(format!("{value:?} is not of the variable's type")),
    }
}

/// What a getter or setter checks of one variable, compact: the fast path of every call.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Access {
    pub(crate) ty: ValueType,
    /// No start value: the model computes it, so a read brings it up to date and
    /// refuses it if it is not a finite number.
    pub(crate) calculated: bool,
    /// The machine states in which [`settable`] allows a set.
    settable_in: Mask,
    /// What [`check_value`] asks of a value, the model's own check of Reals apart.
    range: Range,
}

#[derive(Clone, Copy, Debug)]
enum Range {
    /// The table's min and max (infinite where it has none).
    Real {
        min: f64,
        max: f64,
    },
    /// The table's min and max (the type's where it has none).
    Integer {
        min: i32,
        max: i32,
    },
    Boolean,
    /// Enumeration items are looked up in the table.
    Items,
}

impl Access {
    /// The checks of every variable of a table, in value-reference order.
    pub(crate) fn table(variables: &[Variable]) -> Box<[Access]> {
        variables.iter().map(Access::of).collect()
    }

    fn of(v: &Variable) -> Access {
        let range = match v.kind {
            Kind::Real { min, max, .. } => Range::Real {
                min: min.unwrap_or(f64::NEG_INFINITY),
                max: max.unwrap_or(f64::INFINITY),
            },
            Kind::Integer { min, max, .. } => Range::Integer {
                min: min.unwrap_or(i32::MIN),
                max: max.unwrap_or(i32::MAX),
            },
            Kind::Boolean { .. } => Range::Boolean,
            Kind::Enumeration { .. } => Range::Items,
        };
        Access {
            ty: v.value_type(),
            calculated: !v.has_start(),
            settable_in: MachineState::ALL
                .iter()
                .filter(|&&machine| settable(machine, v).is_ok())
                .fold(0, |mask, &machine| mask | machine as Mask),
            range,
        }
    }

    /// Whether a set of `value` in the machine state `machine` passes [`settable`]
    /// and [`check_value`] (false sends the set to them for the reason).
    pub(crate) fn admits<M: Model>(
        &self,
        model: &M,
        vr: usize,
        machine: MachineState,
        value: Value,
    ) -> bool {
        self.settable_in & machine as Mask != 0
            && match (self.range, value) {
                // NaN passes the range here as in check_value: the model's check decides.
                (Range::Real { min, max }, Value::Float64(x)) => {
                    !(x < min || x > max) && model.check_real(vr, x).is_ok()
                }
                (Range::Integer { min, max }, Value::Int32(n)) => (min..=max).contains(&n),
                (Range::Boolean, Value::Boolean(_)) => true,
                _ => false,
            }
    }
}
