//! The typed value of every variable of an instance.

use model_description::{Kind, Variable};
use serde::{Deserialize, Serialize};

/// One variable's value, in the type the variable is declared with.
///
/// FMI 2.0 knows Real (`Float64`), Integer and Enumeration (`Int32`) and
/// Boolean; the other variants are FMI 3.0's types, so a front end for it
/// stores them without conversion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Value {
    Float64(f64),
    Float32(f32),
    Int32(i32),
    Int64(i64),
    UInt64(u64),
    Boolean(bool),
}

impl Value {
    /// The start value of a variable (zero where it has none: calculated ones).
    pub fn start_of(v: &Variable) -> Value {
        match v.kind {
            Kind::Real { start, .. } => Value::Float64(start.unwrap_or(0.0)),
            Kind::Integer { start, .. } | Kind::Enumeration { start, .. } => {
                Value::Int32(start.unwrap_or(0))
            }
            Kind::Boolean { start } => Value::Boolean(start.unwrap_or(false)),
        }
    }

    /// Whether `self` has the type that `v` is declared with.
    pub fn fits(&self, v: &Variable) -> bool {
        matches!(
            (self, v.kind),
            (Value::Float64(_), Kind::Real { .. })
                | (
                    Value::Int32(_),
                    Kind::Integer { .. } | Kind::Enumeration { .. }
                )
                | (Value::Boolean(_), Kind::Boolean { .. })
        )
    }

    /// False for an infinite or NaN float; integers and booleans always are finite.
    #[inline]
    pub fn is_finite(self) -> bool {
        match self {
            Value::Float64(x) => x.is_finite(),
            Value::Float32(x) => x.is_finite(),
            _ => true,
        }
    }
}

/// The value of every variable of an instance, indexed by value reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Values {
    data: Vec<Value>,
}

impl Values {
    /// The start values of the table.
    pub fn start(variables: &[Variable]) -> Self {
        Values {
            data: variables.iter().map(Value::start_of).collect(),
        }
    }

    /// The value of `vr`.
    #[inline]
    pub fn get(&self, vr: impl Into<usize>) -> Value {
        self.data[vr.into()]
    }

    /// Stores `value` at `vr` (the caller has checked its type).
    #[inline]
    pub fn set(&mut self, vr: impl Into<usize>, value: Value) {
        self.data[vr.into()] = value;
    }

    /// A Real (Float64) variable; NaN if `vr` holds another type (a table error).
    #[inline]
    pub fn real(&self, vr: impl Into<usize>) -> f64 {
        match self.data[vr.into()] {
            Value::Float64(x) => x,
            _ => f64::NAN,
        }
    }

    #[inline]
    pub fn set_real(&mut self, vr: impl Into<usize>, value: f64) {
        self.data[vr.into()] = Value::Float64(value);
    }

    /// An Integer or Enumeration (Int32) variable; 0 if `vr` holds another type.
    #[inline]
    pub fn integer(&self, vr: impl Into<usize>) -> i32 {
        match self.data[vr.into()] {
            Value::Int32(x) => x,
            _ => 0,
        }
    }

    #[inline]
    pub fn set_integer(&mut self, vr: impl Into<usize>, value: i32) {
        self.data[vr.into()] = Value::Int32(value);
    }

    /// A Boolean variable; false if `vr` holds another type.
    #[inline]
    pub fn boolean(&self, vr: impl Into<usize>) -> bool {
        matches!(self.data[vr.into()], Value::Boolean(true))
    }

    #[inline]
    pub fn set_boolean(&mut self, vr: impl Into<usize>, value: bool) {
        self.data[vr.into()] = Value::Boolean(value);
    }

    pub fn as_slice(&self) -> &[Value] {
        &self.data
    }

    pub fn len(&self) -> usize {
        self.data.len()
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
}
