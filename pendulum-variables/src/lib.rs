//! The pendulum's physical parameters as FMU variables, declared once.
//!
//! Every FMU that carries the parameters of [`pendulum::Params`] (the plant,
//! the design model of a controller) takes its variables from [`PARAMETERS`]:
//! the name, unit, start value (the paper's) and the bound `min = 0` come from
//! here, and [`ParamRefs`] reads the `Params` value back from an instance's
//! values. Bounds are enforced twice in every FMU: the setter refuses a value
//! below `min` (the table), and [`Params::validate`] refuses the rest (zero
//! where a parameter must be positive) at the end of initialization.

use fmu_core::Values;
use model_description::{
    Causality::Parameter, Kind, RealType, Variability::Fixed, Variable, units::*,
};
use pendulum::Params;

const P: Params = Params::PAPER;

/// One physical parameter of the pendulum.
#[derive(Clone, Copy, Debug)]
pub struct PhysicalParameter {
    /// The FMU variable name (as [`pendulum::ParamError::name`] uses it).
    pub name: &'static str,
    pub unit: &'static RealType,
    /// The start value: the paper's.
    pub start: f64,
    /// What the parameter is, in the plant.
    pub description: &'static str,
    /// What it is in a controller's design model.
    pub design_description: &'static str,
}

impl PhysicalParameter {
    const fn base(&self) -> Variable {
        Variable::real(self.unit, Parameter, Fixed)
            .start(self.start)
            .min(0.0)
    }

    /// The variable of the plant (which integrates with it).
    pub const fn variable(&self) -> Variable {
        self.base().describe(self.description)
    }

    /// The variable of a controller's design model.
    pub const fn design_variable(&self) -> Variable {
        self.base().describe(self.design_description)
    }
}

const fn parameter(
    name: &'static str,
    unit: &'static RealType,
    start: f64,
    description: &'static str,
    design_description: &'static str,
) -> PhysicalParameter {
    PhysicalParameter {
        name,
        unit,
        start,
        description,
        design_description,
    }
}

/// The parameters in the order of the fields of [`Params`].
pub const PARAMETERS: [PhysicalParameter; 13] = [
    parameter(
        "l1",
        &LENGTH,
        P.l1,
        "arm length, pivot to pendulum joint",
        "design model: arm length",
    ),
    parameter(
        "J1",
        &INERTIA,
        P.j1,
        "arm inertia about the motor axis",
        "design model: arm inertia",
    ),
    parameter(
        "m2",
        &MASS,
        P.m2,
        "pendulum mass",
        "design model: pendulum mass",
    ),
    parameter(
        "c2",
        &LENGTH,
        P.c2,
        "pendulum centre of mass distance from its joint",
        "design model: pendulum centre of mass distance",
    ),
    parameter(
        "J2",
        &INERTIA,
        P.j2,
        "pendulum inertia about its centre of mass",
        "design model: pendulum inertia about its centre of mass",
    ),
    parameter(
        "Rm",
        &RESISTANCE,
        P.rm,
        "armature resistance",
        "design model: armature resistance",
    ),
    parameter(
        "Kb",
        &BACK_EMF_CONSTANT,
        P.kb,
        "back-emf constant",
        "design model: back-emf constant",
    ),
    parameter(
        "Kt",
        &TORQUE_CONSTANT,
        P.kt,
        "torque constant",
        "design model: torque constant",
    ),
    parameter("g", &ACCELERATION, P.g, "gravity", "design model: gravity"),
    parameter(
        "b1",
        &ROTATIONAL_DAMPING,
        P.b1,
        "viscous friction of the arm joint",
        "design model: arm joint friction",
    ),
    parameter(
        "b2",
        &ROTATIONAL_DAMPING,
        P.b2,
        "viscous friction of the pendulum joint",
        "design model: pendulum joint friction",
    ),
    parameter(
        "J2_long",
        &INERTIA,
        P.j2_long,
        "pendulum inertia about its centre of mass, about its long axis (0: the paper's model)",
        "design model: pendulum inertia about its long axis",
    ),
    parameter(
        "J2_cross",
        &INERTIA,
        P.j2_cross,
        "pendulum inertia about its centre of mass, about the axis across its long axis and its swing axis (0: the paper's model)",
        "design model: pendulum inertia about its cross axis",
    ),
];

const fn same_name(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// The parameter called `name` (for the tables: `l1 = parameter_named("l1").variable();`
/// would repeat the name, so the tables use [`L1`] ... [`J2_CROSS`]).
const fn at(i: usize) -> &'static PhysicalParameter {
    &PARAMETERS[i]
}

pub const L1: &PhysicalParameter = at(0);
pub const J1: &PhysicalParameter = at(1);
pub const M2: &PhysicalParameter = at(2);
pub const C2: &PhysicalParameter = at(3);
pub const J2: &PhysicalParameter = at(4);
pub const RM: &PhysicalParameter = at(5);
pub const KB: &PhysicalParameter = at(6);
pub const KT: &PhysicalParameter = at(7);
pub const G: &PhysicalParameter = at(8);
pub const B1: &PhysicalParameter = at(9);
pub const B2: &PhysicalParameter = at(10);
pub const J2_LONG: &PhysicalParameter = at(11);
pub const J2_CROSS: &PhysicalParameter = at(12);

/// The value references of the parameters in one FMU's table, in the order of [`PARAMETERS`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamRefs([usize; 13]);

impl ParamRefs {
    /// Finds every parameter in `variables` by name. Use it in a `const`, so a
    /// table that lacks a parameter, or declares one with another unit, start
    /// value or bound than [`PARAMETERS`], does not compile.
    pub const fn find(variables: &[Variable]) -> ParamRefs {
        let mut refs = [0; 13];
        let mut p = 0;
        while p < PARAMETERS.len() {
            let wanted = &PARAMETERS[p];
            let mut vr = 0;
            let mut found = false;
            while vr < variables.len() {
                let v = &variables[vr];
                if same_name(v.name, wanted.name) {
                    match v.kind {
                        Kind::Real {
                            declared_type,
                            start: Some(start),
                            min: Some(min),
                            ..
                        } if same_name(declared_type.name, wanted.unit.name)
                            && start == wanted.start
                            && min == 0.0 =>
                        {
                            refs[p] = vr;
                            found = true;
                        }
                        _ => panic!("a pendulum parameter is not declared as in PARAMETERS"),
                    }
                }
                vr += 1;
            }
            assert!(found, "the table lacks a pendulum parameter");
            p += 1;
        }
        ParamRefs(refs)
    }

    /// The physical parameters as the `pendulum` crate takes them.
    pub fn params(&self, v: &Values) -> Params {
        Params::from_array(self.0.map(|vr| v.real(vr)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_start_values_are_the_papers_parameters() {
        let refs = ParamRefs([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
        let variables: Vec<Variable> = PARAMETERS
            .iter()
            .map(|p| p.variable().named(p.name))
            .collect();
        assert_eq!(ParamRefs::find(&variables), refs);
        assert_eq!(refs.params(&Values::start(&variables)), Params::PAPER);
    }

    #[test]
    fn the_names_are_those_of_the_physics_errors() {
        assert_eq!(PARAMETERS.map(|p| p.name), Params::NAMES);
        let mut p = Params::PAPER;
        p.j2 = -1.0;
        assert_eq!(p.validate().unwrap_err().name, J2.name);
        let mut p = Params::PAPER;
        p.rm = 0.0;
        assert_eq!(p.validate().unwrap_err().name, RM.name);
    }
}
