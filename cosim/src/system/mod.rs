//! A coupled system of FMUs and its run.
//!
//! Three orderings of a communication step from t to t + h, each making the
//! same FMI calls in the same order as the Python master
//! (`scripts/rip/fmpy_master.py`), so both give the same trajectory bit for bit:
//!
//! - [`Ordering::GaussSeidel`]: at each communication point the connections
//!   are evaluated in the order of the connection graph: an FMU's inputs are
//!   set as soon as all their sources are known, its outputs are then read;
//!   when no FMU can go on, the first FMU whose connected outputs depend on
//!   none of its unset inputs (the model structure's direct dependencies) is
//!   read first. Then every FMU steps from t_k = t0 + k h. For a plant and a
//!   controller with direct feedthrough this is the sampled loop without extra
//!   delay: u(t_k) = -K x(t_k).
//! - [`Ordering::Jacobi`]: the scheme of fmpy's SSP master: connector values
//!   start at zero; every FMU in turn gets its inputs from the connector
//!   values, steps and has its outputs read; only then are outputs copied to
//!   the connectors. Time is accumulated (t += h).
//! - [`Ordering::JacobiIvp`]: Jacobi after initial value propagation (as Ecos
//!   and OSP libcosim do): the connectors are first set at t0 as Gauss-Seidel
//!   would set them.
//!
//! Recorded variables are read at every communication point: in Gauss-Seidel
//! after the FMU's inputs of that point are set (a value read before that and
//! not depending directly on those inputs is not read again), in the Jacobi
//! orderings right after its step. Only what the connections and the
//! recording need is read, each FMU's values of one type in one call, into
//! buffers allocated before the first step: record fewer variables
//! ([`RunSettings::record`]) and a step costs less.

mod alone;
mod connections;
mod orderings;
mod plan;
mod results;
mod settings;
mod state;

use std::path::{Path, PathBuf};

use crate::model_description::VarType;
use crate::ssp::{Connection, Experiment, Package};
use crate::{Error, Fmu, Parameter};

pub use alone::Alone;
pub(crate) use connections::Typed;
use connections::{Link, check_connectors, check_ssd_connections, coupling, links};
pub use results::{Failure, Recording, Run};
pub use settings::{Ordering, RunSettings, StepInput};

pub struct Component {
    pub name: String,
    pub fmu: Fmu,
}

pub struct System {
    pub name: String,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
    links: Vec<Link>,
    /// Parameters applied to every run before the run's own (the SSP's bound
    /// parameter sets).
    pub parameters: Vec<Parameter>,
    pub experiment: Experiment,
}

impl System {
    /// Load an SSP 1.0 package: its FMUs are extracted once, here.
    pub fn from_ssp(path: &Path) -> Result<System, Error> {
        crate::log::install();
        let package = Package::open(path)?;
        check_ssd_connections(&package)?;
        let mut components = Vec::new();
        for c in &package.components {
            let file = format!("{}!{}", path.display(), c.source);
            let fmu = Fmu::from_bytes(&c.name, &file, package.fmu_bytes(c)?)?;
            check_connectors(c, &fmu.model_description, &file)?;
            components.push(Component {
                name: c.name.clone(),
                fmu,
            });
        }
        System::new(
            package.name.clone(),
            components,
            package.connections.clone(),
            package.parameters.clone(),
            package.experiment,
        )
    }

    /// A system of FMU files and connections given directly (no SSP).
    pub fn from_fmus(
        name: &str,
        fmus: &[(String, PathBuf)],
        connections: Vec<Connection>,
    ) -> Result<System, Error> {
        crate::log::install();
        let mut components = Vec::new();
        for (component, path) in fmus {
            components.push(Component {
                name: component.clone(),
                fmu: Fmu::from_path(component, path)?,
            });
        }
        System::new(
            name.to_owned(),
            components,
            connections,
            Vec::new(),
            Experiment::default(),
        )
    }

    fn new(
        name: String,
        components: Vec<Component>,
        connections: Vec<Connection>,
        parameters: Vec<Parameter>,
        experiment: Experiment,
    ) -> Result<System, Error> {
        for (i, c) in components.iter().enumerate() {
            if components[..i].iter().any(|d| d.name == c.name) {
                return Err(coupling(
                    format!("component {}", c.name),
                    "the name is used twice",
                ));
            }
        }
        let links = links(&components, &connections)?;
        let system = System {
            name,
            components,
            connections,
            links,
            parameters,
            experiment,
        };
        // Bad bound parameters are reported at load time, not at the first run.
        system.resolve_parameters(&system.parameters)?;
        Ok(system)
    }

    pub fn component(&self, name: &str) -> Option<&Component> {
        self.components.iter().find(|c| c.name == name)
    }

    /// For each recorded column (`component.variable`), whether its variable holds whole
    /// numbers (Integer, Boolean, Enumeration).
    pub fn whole_number_columns(&self, columns: &[String]) -> Vec<bool> {
        columns
            .iter()
            .map(|column| {
                column
                    .split_once('.')
                    .and_then(|(c, v)| self.component(c)?.fmu.model_description.variable(v))
                    .is_some_and(|v| v.var_type != VarType::Real)
            })
            .collect()
    }

    pub(crate) fn locate(&self, name: &str, what: &str) -> Result<(usize, usize), Error> {
        let (component, variable) = name.split_once('.').ok_or_else(|| {
            Error::Settings(format!("{what} {name:?}: must be component.variable"))
        })?;
        let c = self
            .components
            .iter()
            .position(|c| c.name == component)
            .ok_or_else(|| {
                Error::Settings(format!(
                    "{what} {name:?}: there is no component {component}"
                ))
            })?;
        let v = self.components[c]
            .fmu
            .model_description
            .index_of(variable)
            .ok_or_else(|| Error::Parameter {
                component: component.to_owned(),
                variable: variable.to_owned(),
                reason: format!("{} has no such variable", self.components[c].fmu.file),
            })?;
        Ok((c, v))
    }
}

/// The paper's loop as `./scripts/build` packs it, for the unit tests.
#[cfg(test)]
fn paper_loop() -> System {
    let ssp = Path::new(env!("CARGO_MANIFEST_DIR")).join("../dist/RotaryInvertedPendulumLoop.ssp");
    System::from_ssp(&ssp).unwrap_or_else(|e| panic!("{e} (run ./scripts/build first)"))
}
