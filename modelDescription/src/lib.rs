//! The description of an FMI 2.0 FMU, declared once in Rust.
//!
//! Each model declares its variables in one table ([`Variable`], built with
//! `const fn` builders) and its identity in a [`ModelInfo`]. Everything else is
//! derived from that table:
//! - the value reference of a variable is its index in the table;
//! - the FMU runtime (crate `fmi2-export`) takes start values, types,
//!   causalities and variabilities from it to check and serve get/set calls;
//! - [`xml::model_description_xml`] writes `modelDescription.xml` from it, for
//!   FMI 2.0 and FMI 3.0 by one writer;
//! - [`ModelInfo::guid`] hashes it, so the GUID changes whenever the interface
//!   changes and the runtime can check the GUID a master passes in;
//! - [`pack`] zips the XML, the binary and the generated documentation into
//!   the `.fmu`.

pub mod doc;
pub mod pack;
pub mod terminals;
pub mod units;
pub mod xml;

use std::fmt::Write as _;

pub use terminals::Terminal;
pub use units::{BaseUnit, DisplayUnit, RealType, Unit};

/// FMI 2.0 causality of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

impl Causality {
    pub const ALL: [Causality; 6] = [
        Causality::Parameter,
        Causality::CalculatedParameter,
        Causality::Input,
        Causality::Output,
        Causality::Local,
        Causality::Independent,
    ];

    /// Its name in a modelDescription.xml.
    pub fn name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }

    /// The causality of that name in a modelDescription.xml.
    pub fn parse(name: &str) -> Option<Causality> {
        Causality::ALL.into_iter().find(|c| c.name() == name)
    }
}

impl std::fmt::Display for Causality {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// FMI 2.0 variability of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// FMI 2.0 `initial` attribute.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

/// One item of an enumeration type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnumItem {
    pub name: &'static str,
    pub value: i32,
    pub description: &'static str,
}

/// An FMI enumeration type (a `SimpleType` with an `Enumeration` element).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnumType {
    pub name: &'static str,
    pub description: &'static str,
    pub items: &'static [EnumItem],
}

impl EnumType {
    /// The item with this value, if any.
    pub fn item(&self, value: i32) -> Option<&EnumItem> {
        self.items.iter().find(|item| item.value == value)
    }
}

/// The type of a variable with its type-specific attributes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    Real {
        declared_type: &'static RealType,
        start: Option<f64>,
        min: Option<f64>,
        max: Option<f64>,
        /// For a Model Exchange state derivative: the name of the state it differentiates.
        derivative_of: Option<&'static str>,
    },
    Integer {
        start: Option<i32>,
        min: Option<i32>,
        max: Option<i32>,
    },
    Boolean {
        start: Option<bool>,
    },
    Enumeration {
        declared_type: &'static EnumType,
        start: Option<i32>,
    },
}

/// The value type of a variable, as the FMI get/set functions see it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValueType {
    Real,
    /// Integer and Enumeration variables (both are `fmi2Integer` on the C side).
    Integer,
    Boolean,
}

impl ValueType {
    pub fn name(self) -> &'static str {
        match self {
            ValueType::Real => "Real",
            ValueType::Integer => "Integer",
            ValueType::Boolean => "Boolean",
        }
    }
}

/// One scalar variable: the single declaration from which everything else is derived.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable {
    pub name: &'static str,
    pub kind: Kind,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` leaves the FMI default for the causality/variability pair.
    pub initial: Option<Initial>,
    pub description: &'static str,
    /// For outputs: the names of the inputs they depend on directly (ModelStructure).
    pub depends_on: &'static [&'static str],
}

impl Variable {
    const fn new(kind: Kind, causality: Causality, variability: Variability) -> Self {
        Variable {
            name: "",
            kind,
            causality,
            variability,
            initial: None,
            description: "",
            depends_on: &[],
        }
    }

    /// A Real variable of the given declared type.
    pub const fn real(
        declared_type: &'static RealType,
        causality: Causality,
        variability: Variability,
    ) -> Self {
        Self::new(
            Kind::Real {
                declared_type,
                start: None,
                min: None,
                max: None,
                derivative_of: None,
            },
            causality,
            variability,
        )
    }

    pub const fn integer(causality: Causality, variability: Variability) -> Self {
        Self::new(
            Kind::Integer {
                start: None,
                min: None,
                max: None,
            },
            causality,
            variability,
        )
    }

    pub const fn boolean(causality: Causality, variability: Variability) -> Self {
        Self::new(Kind::Boolean { start: None }, causality, variability)
    }

    pub const fn enumeration(
        declared_type: &'static EnumType,
        causality: Causality,
        variability: Variability,
    ) -> Self {
        Self::new(
            Kind::Enumeration {
                declared_type,
                start: None,
            },
            causality,
            variability,
        )
    }

    /// Start value of a Real variable.
    pub const fn start(mut self, value: f64) -> Self {
        if let Kind::Real { start, .. } = &mut self.kind {
            *start = Some(value);
        }
        self
    }

    /// Start value of an Integer or Enumeration variable.
    pub const fn start_integer(mut self, value: i32) -> Self {
        match &mut self.kind {
            Kind::Integer { start, .. } | Kind::Enumeration { start, .. } => *start = Some(value),
            _ => {}
        }
        self
    }

    /// Start value of a Boolean variable.
    pub const fn start_boolean(mut self, value: bool) -> Self {
        if let Kind::Boolean { start } = &mut self.kind {
            *start = Some(value);
        }
        self
    }

    /// Lower bound of a Real variable.
    pub const fn min(mut self, value: f64) -> Self {
        if let Kind::Real { min, .. } = &mut self.kind {
            *min = Some(value);
        }
        self
    }

    /// Upper bound of a Real variable.
    pub const fn max(mut self, value: f64) -> Self {
        if let Kind::Real { max, .. } = &mut self.kind {
            *max = Some(value);
        }
        self
    }

    /// Marks a Real variable as the derivative of the state `state`.
    pub const fn derivative_of(mut self, state: &'static str) -> Self {
        if let Kind::Real { derivative_of, .. } = &mut self.kind {
            *derivative_of = Some(state);
        }
        self
    }

    pub const fn initial(mut self, initial: Initial) -> Self {
        self.initial = Some(initial);
        self
    }

    pub const fn describe(mut self, description: &'static str) -> Self {
        self.description = description;
        self
    }

    pub const fn depends_on(mut self, inputs: &'static [&'static str]) -> Self {
        self.depends_on = inputs;
        self
    }

    /// Sets the name; used by the table macro, which takes names from identifiers.
    pub const fn named(mut self, name: &'static str) -> Self {
        self.name = name;
        self
    }

    pub fn value_type(&self) -> ValueType {
        match self.kind {
            Kind::Real { .. } => ValueType::Real,
            Kind::Integer { .. } | Kind::Enumeration { .. } => ValueType::Integer,
            Kind::Boolean { .. } => ValueType::Boolean,
        }
    }

    /// The `initial` attribute in force: the declared one, or the FMI 2.0 default.
    pub fn effective_initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        match (self.causality, self.variability) {
            (Causality::Input, _) | (Causality::Independent, _) => None,
            (_, Variability::Constant) => Some(Initial::Exact),
            (Causality::Parameter, _) => Some(Initial::Exact),
            (Causality::CalculatedParameter, _) => Some(Initial::Calculated),
            (Causality::Output, _) | (Causality::Local, _) => Some(Initial::Calculated),
        }
    }

    /// Whether the XML carries (and the runtime holds) a start value for it.
    pub fn has_start(&self) -> bool {
        matches!(
            self.kind,
            Kind::Real { start: Some(_), .. }
                | Kind::Integer { start: Some(_), .. }
                | Kind::Boolean { start: Some(_) }
                | Kind::Enumeration { start: Some(_), .. }
        )
    }
}

/// A log category declared in the XML and honoured by fmi2SetDebugLogging.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogCategory {
    pub name: &'static str,
    pub description: &'static str,
}

/// The log categories every FMU of this project declares (the glue uses them by index).
pub const LOG_CATEGORIES: &[LogCategory] = &[
    LogCategory {
        name: "logStatusWarning",
        description: "Messages of calls that return fmi2Warning",
    },
    LogCategory {
        name: "logStatusDiscard",
        description: "Messages of calls that return fmi2Discard",
    },
    LogCategory {
        name: "logStatusError",
        description: "Messages of calls that return fmi2Error (always logged)",
    },
    LogCategory {
        name: "logStatusFatal",
        description: "Messages of calls that return fmi2Fatal (always logged)",
    },
    LogCategory {
        name: "logCalls",
        description: "Every FMI function call with its arguments",
    },
    LogCategory {
        name: "logEvents",
        description: "Model events: design results, sample instants, solver statistics",
    },
];

/// DefaultExperiment of the XML.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub tolerance: Option<f64>,
    pub step_size: f64,
}

impl DefaultExperiment {
    /// From 0 to `stop_time` in steps of `step_size`, at the model's own tolerance.
    pub const fn to(stop_time: f64, step_size: f64) -> DefaultExperiment {
        DefaultExperiment {
            start_time: 0.0,
            stop_time,
            tolerance: None,
            step_size,
        }
    }
}

/// Capability flags of the interfaces (the others are fixed by the glue: no
/// asynchronous steps, no input interpolation, Rust's own allocator).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capabilities {
    /// Model Exchange is offered next to Co-Simulation.
    pub model_exchange: bool,
    pub can_handle_variable_communication_step_size: bool,
    pub can_get_and_set_fmu_state: bool,
    pub can_serialize_fmu_state: bool,
    pub provides_directional_derivative: bool,
}

impl Capabilities {
    /// Co-Simulation with any communication step, FMU states got, set and
    /// serialized; no Model Exchange, no directional derivatives.
    pub const CO_SIMULATION: Capabilities = Capabilities {
        model_exchange: false,
        can_handle_variable_communication_step_size: true,
        can_get_and_set_fmu_state: true,
        can_serialize_fmu_state: true,
        provides_directional_derivative: false,
    };
}

/// Everything about one FMU that is not a variable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelInfo {
    pub model_name: &'static str,
    pub model_identifier: &'static str,
    pub description: &'static str,
    pub version: &'static str,
    pub variables: &'static [Variable],
    pub default_experiment: DefaultExperiment,
    pub capabilities: Capabilities,
    /// FMI 3.0 terminals: groups of variables a tool shows as one connector.
    pub terminals: &'static [Terminal],
    /// HTML fragment with the model's equations, put in documentation/index.html.
    pub documentation: &'static str,
}

/// A flaw in a variable table, found by [`ModelInfo::check`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TableError(pub String);

impl std::fmt::Display for TableError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TableError {}

impl ModelInfo {
    /// A model named `name` (its identifier too) with these variables, version
    /// "1", the default experiment from 0 to 1 s in steps of 0.1 s,
    /// [`Capabilities::CO_SIMULATION`], and no description, terminals or
    /// documentation. A model states what differs from these with
    /// `ModelInfo { field: value, ..ModelInfo::new(name, variables) }`.
    pub const fn new(name: &'static str, variables: &'static [Variable]) -> ModelInfo {
        ModelInfo {
            model_name: name,
            model_identifier: name,
            description: "",
            version: "1",
            variables,
            default_experiment: DefaultExperiment::to(1.0, 0.1),
            capabilities: Capabilities::CO_SIMULATION,
            terminals: &[],
            documentation: "",
        }
    }

    /// Index (= value reference) of the variable with this name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v.name == name)
    }

    /// Deterministic GUID: a SHA-1 of the whole description, shaped as a UUID.
    /// Any change of a name, type, start value, unit or flag changes it.
    pub fn guid(&self) -> String {
        let digest = sha1_smol::Sha1::from(format!("{self:?}")).digest().bytes();
        let mut hex = String::with_capacity(40);
        for byte in digest {
            let _ = write!(hex, "{byte:02x}");
        }
        format!(
            "{{{}-{}-{}-{}-{}}}",
            &hex[0..8],
            &hex[8..12],
            &hex[12..16],
            &hex[16..20],
            &hex[20..32]
        )
    }

    /// The Model Exchange states as (state index, derivative index) pairs, in
    /// the order of ModelStructure/Derivatives (the table order of the derivatives).
    pub fn states(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.variables
            .iter()
            .enumerate()
            .filter_map(|(i, v)| match v.kind {
                Kind::Real {
                    derivative_of: Some(state),
                    ..
                } => self.index_of(state).map(|s| (s, i)),
                _ => None,
            })
    }

    /// Whether the variable at `index` is a continuous state.
    pub fn is_state(&self, index: usize) -> bool {
        self.states().any(|(s, _)| s == index)
    }

    /// The InitialUnknowns of FMI 2.0 (section 2.2.8): outputs with initial
    /// approx or calculated, all calculated parameters, and state derivatives;
    /// indices into the table, ascending.
    pub fn initial_unknowns(&self) -> Vec<usize> {
        self.variables
            .iter()
            .enumerate()
            .filter(|(_, v)| {
                let not_exact = v.effective_initial() != Some(Initial::Exact);
                match v.causality {
                    Causality::Output => not_exact,
                    Causality::CalculatedParameter => true,
                    _ => matches!(
                        v.kind,
                        Kind::Real {
                            derivative_of: Some(_),
                            ..
                        }
                    ),
                }
            })
            .map(|(i, _)| i)
            .collect()
    }

    /// Checks the table against the FMI 2.0 rules it must obey: unique plain
    /// names, legal causality/variability/initial combinations, start values
    /// exactly where required, dependencies that name inputs.
    pub fn check(&self) -> Result<(), TableError> {
        use Causality as C;
        use Variability as V;
        let err = |v: &Variable, why: &str| Err(TableError(format!("variable {}: {why}", v.name)));
        for (i, v) in self.variables.iter().enumerate() {
            if v.name.is_empty()
                || !v
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_')
                || v.name.starts_with(|c: char| c.is_ascii_digit())
            {
                return err(v, "names must be plain identifiers");
            }
            if self.variables[..i].iter().any(|w| w.name == v.name) {
                return err(v, "declared twice");
            }
            let legal = match v.causality {
                C::Parameter | C::CalculatedParameter => {
                    matches!(v.variability, V::Fixed | V::Tunable)
                }
                C::Input | C::Output => matches!(v.variability, V::Discrete | V::Continuous),
                C::Local => true,
                C::Independent => v.variability == V::Continuous,
            };
            if !legal {
                return err(v, "illegal causality/variability combination");
            }
            if v.variability == V::Continuous && v.value_type() != ValueType::Real {
                return err(v, "only Real variables can be continuous");
            }
            let initial = v.effective_initial();
            let initial_ok = match (v.causality, v.initial) {
                (_, None) => true,
                (C::Input | C::Independent, Some(_)) => false,
                (C::Parameter, Some(i)) => i == Initial::Exact,
                (C::CalculatedParameter, Some(i)) => i != Initial::Exact,
                (C::Output | C::Local, Some(_)) => true,
            };
            if !initial_ok {
                return err(v, "illegal initial attribute for its causality");
            }
            let needs_start = v.causality == C::Input
                || matches!(initial, Some(Initial::Exact | Initial::Approx));
            if needs_start != v.has_start() {
                return err(
                    v,
                    if needs_start {
                        "needs a start value"
                    } else {
                        "must not have a start value (initial = calculated)"
                    },
                );
            }
            for dep in v.depends_on {
                match self.index_of(dep) {
                    Some(w) if self.variables[w].causality == C::Input || self.is_state(w) => {}
                    _ => {
                        return err(
                            v,
                            &format!("depends on {dep}, which is neither an input nor a state"),
                        );
                    }
                }
            }
            if let Kind::Real {
                derivative_of: Some(state),
                ..
            } = v.kind
                && self.index_of(state).is_none()
            {
                return err(
                    v,
                    &format!("is the derivative of the unknown variable {state}"),
                );
            }
            if !v.depends_on.is_empty() && v.causality != C::Output {
                return err(v, "only outputs declare dependencies");
            }
            if let Kind::Enumeration {
                declared_type,
                start: Some(start),
            } = v.kind
                && declared_type.item(start).is_none()
            {
                return err(v, "start value is not an item of its enumeration");
            }
        }
        terminals::check(self)
    }
}

/// Declares a model's variable table and an enum of its value references in one place.
///
/// ```
/// use model_description::{declare_variables, units, Causality::*, Variability::*, Variable};
/// declare_variables! {
///     /// Value references of a tiny model.
///     pub enum Vr;
///     u = Variable::real(&units::VOLTAGE, Input, Continuous).start(0.0).describe("input");
///     y = Variable::real(&units::VOLTAGE, Output, Continuous).depends_on(&["u"]);
/// }
/// assert_eq!(Vr::y as usize, 1);
/// assert_eq!(VARIABLES[1].name, "y");
/// ```
#[macro_export]
macro_rules! declare_variables {
    (
        $(#[$meta:meta])*
        $vis:vis enum $enum_name:ident;
        $( $(#[$var_meta:meta])* $name:ident = $def:expr; )*
    ) => {
        $(#[$meta])*
        #[allow(non_camel_case_types)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        #[repr(u32)]
        $vis enum $enum_name {
            $( $(#[$var_meta])* $name, )*
        }

        impl $enum_name {
            /// Index of the variable in the table, which is also its value reference.
            #[inline]
            pub const fn index(self) -> usize {
                self as usize
            }
        }

        impl From<$enum_name> for usize {
            fn from(v: $enum_name) -> usize {
                v.index()
            }
        }

        /// The variable table: value reference = index.
        $vis const VARIABLES: &[$crate::Variable] = &[ $( $def.named(stringify!($name)), )* ];
    };
}

/// Declares a Rust enum and the FMI enumeration type whose values it is, from one
/// list: each item's Rust name, value, FMI name and description. The enum gets
/// `from_value`, the item of an FMI value, and `of_parameter`, the same as a `Result`.
///
/// ```
/// use model_description::declare_enumeration;
/// declare_enumeration! {
///     /// How a tiny model runs.
///     pub enum Speed;
///     pub const SPEED = "Speed", "how fast";
///     Slow = 0, "slow", "one step at a time";
///     Fast = 1, "fast", "two steps at a time";
/// }
/// assert_eq!(Speed::from_value(1), Some(Speed::Fast));
/// assert_eq!(Speed::from_value(2), None);
/// assert_eq!(
///     Speed::of_parameter("speed", 2).unwrap_err(),
///     "parameter speed = 2 is not an item of Speed"
/// );
/// assert_eq!(SPEED.items[1].name, "fast");
/// assert_eq!(SPEED.items[1].value, Speed::Fast as i32);
/// ```
#[macro_export]
macro_rules! declare_enumeration {
    (
        $(#[$meta:meta])*
        $vis:vis enum $enum_name:ident;
        $type_vis:vis const $type_const:ident = $type_name:literal, $type_description:expr;
        $( $(#[$item_meta:meta])* $item:ident = $value:literal, $name:literal, $description:expr; )*
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        $vis enum $enum_name {
            $( $(#[$item_meta])* $item = $value, )*
        }

        impl $enum_name {
            /// The item whose value is `value`, if one.
            pub fn from_value(value: i32) -> Option<$enum_name> {
                [$($enum_name::$item),*].into_iter().find(|item| *item as i32 == value)
            }

            /// The item the parameter `name` holds as `value`, or the refusal naming both (the
            /// setters refuse any other value: this is a model's last line of defence).
            pub fn of_parameter(name: &str, value: i32) -> Result<$enum_name, String> {
                Self::from_value(value).ok_or_else(|| {
                    format!("parameter {name} = {value} is not an item of {}", $type_name)
                })
            }
        }

        #[doc = concat!("The FMI enumeration type `", $type_name, "`: the values of [`", stringify!($enum_name), "`].")]
        $type_vis const $type_const: $crate::EnumType = $crate::EnumType {
            name: $type_name,
            description: $type_description,
            items: &[$(
                $crate::EnumItem { name: $name, value: $value, description: $description },
            )*],
        };
    };
}

/// The tests every model's table gets: it obeys the FMI rules ([`ModelInfo::check`]),
/// and `reference` (the text of docs/reference.md, given as `include_str!(..)` from
/// the calling file) shows it as it is ([`doc::reference_table_is_current`]).
#[macro_export]
macro_rules! table_tests {
    ($info:expr, $reference:expr) => {
        #[test]
        fn the_table_obeys_the_fmi_rules() {
            $info.check().unwrap();
        }

        #[test]
        fn the_reference_shows_the_current_variable_table() {
            $crate::doc::reference_table_is_current($reference, &$info).unwrap();
        }
    };
}

/// Formats a Real for XML (`xs:double`): shortest round-trip digits, `INF`/`-INF`/`NaN`.
pub fn format_real(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        if x > 0.0 { "INF".into() } else { "-INF".into() }
    } else if x == 0.0 || (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

#[cfg(test)]
mod tests;
