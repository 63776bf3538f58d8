//! A coupled system of FMUs and its run.
//!
//! Three orderings of a communication step from t to t + h, each making the
//! same FMI calls in the same order as the Python master
//! (`scripts/rip/master.py`), so both give the same trajectory bit for bit:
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

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::fmu::Instance;
use crate::model_description::{ModelDescription, VarType};
use crate::ssp::{Connection, Experiment, Package};
use crate::{Error, Fmu, LogMessage, Parameter, Value};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ordering {
    GaussSeidel,
    Jacobi,
    JacobiIvp,
}

impl Ordering {
    pub const ALL: [Ordering; 3] = [Ordering::GaussSeidel, Ordering::Jacobi, Ordering::JacobiIvp];

    pub fn name(self) -> &'static str {
        match self {
            Ordering::GaussSeidel => "gauss-seidel",
            Ordering::Jacobi => "jacobi",
            Ordering::JacobiIvp => "jacobi-ivp",
        }
    }
}

impl FromStr for Ordering {
    type Err = Error;
    fn from_str(s: &str) -> Result<Ordering, Error> {
        Ordering::ALL
            .into_iter()
            .find(|o| o.name() == s)
            .ok_or_else(|| {
                Error::Settings(format!(
                    "ordering {s:?}: must be one of gauss-seidel, jacobi, jacobi-ivp"
                ))
            })
    }
}

impl std::fmt::Display for Ordering {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

pub struct Component {
    pub name: String,
    pub fmu: Fmu,
}

/// The buffers a value travels in: Enumerations as Integers, Booleans as
/// fmi2Boolean.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Real,
    Int,
    Bool,
}

fn kind_of(t: VarType) -> Option<Kind> {
    match t {
        VarType::Real => Some(Kind::Real),
        VarType::Integer | VarType::Enumeration => Some(Kind::Int),
        VarType::Boolean => Some(Kind::Bool),
        VarType::String => None,
    }
}

/// A connection resolved to component and variable indices.
#[derive(Clone, Debug)]
struct Link {
    src: usize,
    src_var: usize,
    dst: usize,
    dst_var: usize,
    kind: Kind,
    /// Position among the links of its kind: its connector value's slot.
    slot: usize,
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

fn coupling(context: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::Coupling {
        context: context.into(),
        reason: reason.into(),
    }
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
        let mut links: Vec<Link> = Vec::new();
        let mut slots = [0usize; 3];
        for conn in &connections {
            let context = describe(conn);
            let find = |element: &str, connector: &str, causality: &str| {
                let c = components
                    .iter()
                    .position(|c| c.name == element)
                    .ok_or_else(|| {
                        coupling(&context, format!("there is no component {element}"))
                    })?;
                let md = &components[c].fmu.model_description;
                let v = md.index_of(connector).ok_or_else(|| {
                    coupling(
                        &context,
                        format!(
                            "{element} ({}) has no variable {connector}",
                            components[c].fmu.file
                        ),
                    )
                })?;
                if md.variables[v].causality != causality {
                    return Err(coupling(
                        &context,
                        format!(
                            "{element}.{connector} is a {}, not an {causality}",
                            md.variables[v].causality
                        ),
                    ));
                }
                Ok((c, v))
            };
            let (src, src_var) = find(&conn.start_element, &conn.start_connector, "output")?;
            let (dst, dst_var) = find(&conn.end_element, &conn.end_connector, "input")?;
            let src_type = components[src].fmu.model_description.variables[src_var].var_type;
            let dst_type = components[dst].fmu.model_description.variables[dst_var].var_type;
            if src_type != dst_type {
                return Err(coupling(
                    &context,
                    format!(
                        "type mismatch: {}.{} is {src_type}, {}.{} is {dst_type}",
                        conn.start_element,
                        conn.start_connector,
                        conn.end_element,
                        conn.end_connector
                    ),
                ));
            }
            let kind = kind_of(src_type)
                .ok_or_else(|| coupling(&context, "String connections are not supported"))?;
            if let Some(other) = links
                .iter()
                .position(|l| l.dst == dst && l.dst_var == dst_var)
            {
                return Err(coupling(
                    &context,
                    format!(
                        "the input is already connected by {}",
                        describe(&connections[other])
                    ),
                ));
            }
            let slot = &mut slots[kind as usize];
            links.push(Link {
                src,
                src_var,
                dst,
                dst_var,
                kind,
                slot: *slot,
            });
            *slot += 1;
        }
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

    /// Each step input checked: a Real input of its FMU that no connection
    /// drives, set once.
    fn resolve_step_inputs(&self, steps: &[StepInput]) -> Result<Vec<Drive>, Error> {
        let mut drives: Vec<Drive> = Vec::new();
        for step in steps {
            let (c, v) = self.locate(&step.variable, "step input")?;
            let md = &self.components[c].fmu.model_description;
            let var = &md.variables[v];
            let (component, variable) = step.variable.split_once('.').expect("located");
            let error = |reason: String| Error::Parameter {
                component: component.to_owned(),
                variable: variable.to_owned(),
                reason,
            };
            if var.causality != "input" || var.var_type != VarType::Real {
                return Err(error(format!(
                    "a step input must be a Real input; it is a {} {}",
                    var.var_type, var.causality
                )));
            }
            if let Some(l) = self.links.iter().position(|l| l.dst == c && l.dst_var == v) {
                return Err(error(format!(
                    "a step input cannot also be connected ({})",
                    describe(&self.connections[l])
                )));
            }
            if drives
                .iter()
                .any(|d| d.comp == c && d.vr == var.value_reference)
            {
                return Err(error("is given two step inputs".into()));
            }
            if ![step.before, step.after, step.at]
                .iter()
                .all(|x| x.is_finite())
            {
                return Err(error(format!(
                    "step input {} -> {} at {}: the values and the time must be finite",
                    crate::short(step.before),
                    crate::short(step.after),
                    crate::short(step.at)
                )));
            }
            drives.push(Drive {
                comp: c,
                vr: var.value_reference,
                before: step.before,
                after: step.after,
                at: step.at,
            });
        }
        Ok(drives)
    }

    /// Each parameter checked against its FMU variable and converted to the
    /// variable's type.
    pub(crate) fn resolve_parameters(
        &self,
        parameters: &[Parameter],
    ) -> Result<Vec<(usize, u32, Typed)>, Error> {
        parameters
            .iter()
            .map(|p| {
                let (c, v) =
                    self.locate(&format!("{}.{}", p.component, p.variable), "parameter")?;
                let md = &self.components[c].fmu.model_description;
                let var = &md.variables[v];
                let error = |reason: String| Error::Parameter {
                    component: p.component.clone(),
                    variable: p.variable.clone(),
                    reason,
                };
                if var.causality != "parameter" && var.causality != "input" {
                    return Err(error(format!(
                        "is a {}, not a parameter or input",
                        var.causality
                    )));
                }
                Ok((
                    c,
                    var.value_reference,
                    typed(md, var, &p.value).map_err(error)?,
                ))
            })
            .collect()
    }

    /// Run once. The FMUs are instantiated afresh (the extracted files are
    /// reused), so a System runs any number of times, from any thread.
    pub fn run(&self, settings: &RunSettings) -> Result<Run, Failure> {
        self.run_capturing(settings, false)
    }

    /// A run that also keeps, when `capture`, the connector values each step
    /// starts with (for [`System::fmus_alone`]).
    fn run_capturing(&self, settings: &RunSettings, capture: bool) -> Result<Run, Failure> {
        let n_steps = settings.steps()?;
        let mut parameters = self.resolve_parameters(&self.parameters)?;
        parameters.extend(self.resolve_parameters(&settings.parameters)?);
        let plan = self.plan(settings)?;
        let _ = crate::log::take(); // messages of earlier calls on this thread are not this run's
        let mut instances: Vec<Instance> = Vec::with_capacity(self.components.len());
        let result = self.run_with(
            settings,
            n_steps,
            &parameters,
            &plan,
            &mut instances,
            capture,
        );
        for instance in &mut instances {
            // As the Python master: an instance in the error state may refuse; free it anyway.
            let _ = instance.terminate();
        }
        drop(instances);
        let log = crate::log::take();
        match result {
            Ok(mut run) => {
                run.log = log;
                Ok(run)
            }
            Err(mut failure) => {
                if let Some(run) = &mut failure.partial {
                    run.log = log;
                }
                Err(failure)
            }
        }
    }

    /// Component `c` instantiated, its parameters set and initialized.
    pub(crate) fn start(
        &self,
        c: usize,
        settings: &RunSettings,
        parameters: &[(usize, u32, Typed)],
    ) -> Result<Instance, Error> {
        let component = &self.components[c];
        let md = &component.fmu.model_description;
        let mut instance = component.fmu.instantiate(&component.name)?;
        // Warnings and discards are logged only in enabled categories (errors always are).
        let wanted: Vec<&str> = md
            .log_categories
            .iter()
            .map(String::as_str)
            .filter(|c| *c == "logStatusWarning" || *c == "logStatusDiscard")
            .collect();
        if !wanted.is_empty() {
            instance.set_debug_logging(&wanted)?;
        }
        instance.setup_experiment(settings.start_time)?;
        for (_, vr, value) in parameters.iter().filter(|(pc, ..)| *pc == c) {
            match *value {
                Typed::Real(x) => instance.set_real(&[*vr], &[x])?,
                Typed::Int(i) => instance.set_integer(&[*vr], &[i])?,
                Typed::Bool(b) => instance.set_boolean(&[*vr], &[i32::from(b)])?,
            }
        }
        instance.enter_initialization_mode()?;
        instance.exit_initialization_mode()?;
        Ok(instance)
    }

    /// What the FMUs cost on their own, without a master: the coupled run,
    /// then each FMU instantiated and initialized again and stepped alone
    /// through the same communication points, its connected inputs set before
    /// each step to the values the coupled run gave it (one fmi2Set call per
    /// type, then fmi2DoStep; nothing read). Each component's time covers
    /// that loop only; its recorded variables are read once at the end, and
    /// equal the coupled run's last row bit for bit (the FMU did the same
    /// work). With `read`, each FMU also has what the coupled run reads of it
    /// (its connected and recorded variables) read after each step, in the
    /// same calls: what a master's reads cost inside the FMU.
    pub fn fmus_alone(
        &self,
        settings: &RunSettings,
        read: bool,
    ) -> Result<(Run, Vec<Alone>), Failure> {
        let n_steps = settings.steps()?;
        let mut parameters = self.resolve_parameters(&self.parameters)?;
        parameters.extend(self.resolve_parameters(&settings.parameters)?);
        let plan = self.plan(settings)?;
        let mut run = self.run_capturing(settings, true)?;
        let inputs = run.inputs.take().expect("a capturing run keeps its inputs");
        let mut alone = Vec::new();
        for c in 0..self.components.len() {
            let _ = crate::log::take();
            let mut instance = self.start(c, settings, &parameters)?;
            let mut state = State::new(&plan, &self.links, 0);
            let (t0, h) = (settings.start_time, settings.step);
            let mut t = t0;
            let started = crate::cpu_time();
            for k in 0..n_steps {
                state.load_connectors(&inputs, k);
                state.push(&plan.pushes[c], &mut instance)?;
                drive(&plan, c, &mut instance, t, h)?;
                instance.do_step(t, h)?;
                if read {
                    state.fetch(&plan.final_fetch[c], &mut instance)?;
                }
                // the coupled run's clock: t0 + k h, or accumulated
                t = match settings.ordering {
                    Ordering::GaussSeidel => t0 + (k + 1) as f64 * h,
                    Ordering::Jacobi | Ordering::JacobiIvp => t + h,
                };
            }
            let seconds = crate::cpu_time() - started;
            if inputs.rows > n_steps {
                // Gauss-Seidel records the last point with its inputs set.
                state.load_connectors(&inputs, n_steps);
                state.push(&plan.pushes[c], &mut instance)?;
                drive(&plan, c, &mut instance, t, h)?;
            }
            state.fetch(&plan.final_fetch[c], &mut instance)?;
            let last = (0..plan.columns.len())
                .filter(|&j| plan.record_component[j] == c)
                .map(|j| (plan.columns[j].clone(), state.value(plan.record_final[j])))
                .collect();
            let _ = instance.terminate();
            alone.push(Alone {
                component: self.components[c].name.clone(),
                seconds,
                steps: n_steps,
                last,
            });
        }
        let _ = crate::log::take();
        Ok((run, alone))
    }

    fn run_with(
        &self,
        settings: &RunSettings,
        n_steps: usize,
        parameters: &[(usize, u32, Typed)],
        plan: &Plan,
        instances: &mut Vec<Instance>,
        capture: bool,
    ) -> Result<Run, Failure> {
        for c in 0..self.components.len() {
            instances.push(self.start(c, settings, parameters)?);
        }
        let mut after_init = Vec::new();
        for &(c, v) in &plan.after_init {
            let var = &self.components[c].fmu.model_description.variables[v];
            let vr = [var.value_reference];
            let value = match kind_of(var.var_type) {
                Some(Kind::Real) => {
                    let mut x = [0.0];
                    instances[c].get_real(&vr, &mut x)?;
                    Value::Real(x[0])
                }
                Some(Kind::Int) => {
                    let mut x = [0];
                    instances[c].get_integer(&vr, &mut x)?;
                    Value::Integer(x[0].into())
                }
                Some(Kind::Bool) => {
                    let mut x = [0];
                    instances[c].get_boolean(&vr, &mut x)?;
                    Value::Boolean(x[0] != 0)
                }
                None => continue,
            };
            after_init.push((format!("{}.{}", self.components[c].name, var.name), value));
        }
        let mut state = State::new(plan, &self.links, n_steps);
        if capture {
            state.inputs = Some(Inputs::default());
        }
        let outcome = match settings.ordering {
            Ordering::GaussSeidel => {
                self.gauss_seidel(plan, &mut state, instances, settings, n_steps)
            }
            Ordering::Jacobi | Ordering::JacobiIvp => {
                self.jacobi(plan, &mut state, instances, settings, n_steps)
            }
        };
        let run = Run {
            recording: state.recording,
            after_init,
            log: Vec::new(),
            inputs: state.inputs,
        };
        match outcome {
            Ok(()) => Ok(run),
            Err(error) => Err(Failure {
                error,
                partial: Some(Box::new(run)),
            }),
        }
    }

    fn gauss_seidel(
        &self,
        plan: &Plan,
        state: &mut State,
        instances: &mut [Instance],
        settings: &RunSettings,
        n_steps: usize,
    ) -> Result<(), Error> {
        let (t0, h) = (settings.start_time, settings.step);
        for k in 0..=n_steps {
            let t = t0 + k as f64 * h;
            self.propagate(plan, &plan.point, state, instances, t, h)?;
            state.record(plan, t);
            state.capture(); // the last point's too: its values are recorded
            if k == n_steps {
                break;
            }
            for instance in instances.iter_mut() {
                instance.do_step(t, h)?;
            }
        }
        Ok(())
    }

    fn jacobi(
        &self,
        plan: &Plan,
        state: &mut State,
        instances: &mut [Instance],
        settings: &RunSettings,
        n_steps: usize,
    ) -> Result<(), Error> {
        if settings.ordering == Ordering::JacobiIvp {
            let (t0, h) = (settings.start_time, settings.step);
            self.propagate(plan, &plan.point, state, instances, t0, h)?;
        }
        let h = settings.step;
        let mut t = settings.start_time;
        for (fetch, instance) in plan.final_fetch.iter().zip(instances.iter_mut()) {
            state.fetch(fetch, instance)?;
        }
        state.record(plan, t);
        for _ in 0..n_steps {
            state.capture();
            for (c, instance) in instances.iter_mut().enumerate() {
                state.push(&plan.pushes[c], instance)?;
                drive(plan, c, instance, t, h)?;
                instance.do_step(t, h)?;
                state.fetch(&plan.final_fetch[c], instance)?;
            }
            // The connections apply only after every FMU has stepped.
            for (link, &source) in self.links.iter().zip(&plan.final_source) {
                state.connect(link, source);
            }
            t += h; // accumulated as fmpy's SSP master does
            state.record(plan, t);
        }
        Ok(())
    }

    /// One pass of the Gauss-Seidel actions: inputs set from the values just
    /// read, in the order of the connection graph.
    #[allow(clippy::too_many_arguments)]
    fn propagate(
        &self,
        plan: &Plan,
        actions: &[Action],
        state: &mut State,
        instances: &mut [Instance],
        t: f64,
        h: f64,
    ) -> Result<(), Error> {
        for action in actions {
            match *action {
                Action::Drive(c) => drive(plan, c, &mut instances[c], t, h)?,
                Action::Fetch(f) => {
                    let fetch = &plan.fetches[f];
                    state.fetch(fetch, &mut instances[fetch.comp])?;
                }
                Action::Push(c) => {
                    for (link, &source) in self.links.iter().zip(&plan.point_source) {
                        if link.dst == c {
                            state.connect(link, source);
                        }
                    }
                    state.push(&plan.pushes[c], &mut instances[c])?;
                }
            }
        }
        Ok(())
    }
}

/// Sets the step inputs of component `c` to their values at t.
fn drive(plan: &Plan, c: usize, instance: &mut Instance, t: f64, h: f64) -> Result<(), Error> {
    for d in plan.drives.iter().filter(|d| d.comp == c) {
        instance.set_real(&[d.vr], &[d.value(t, h)])?;
    }
    Ok(())
}

/// `a.x -> b.y`
fn describe(c: &Connection) -> String {
    format!(
        "connection {}.{} -> {}.{}",
        c.start_element, c.start_connector, c.end_element, c.end_connector
    )
}

/// The SSD's connections against its own connectors: each end is declared,
/// and both ends have the same type.
fn check_ssd_connections(package: &Package) -> Result<(), Error> {
    for conn in &package.connections {
        let mut types = Vec::new();
        for (element, connector) in [
            (&conn.start_element, &conn.start_connector),
            (&conn.end_element, &conn.end_connector),
        ] {
            let component = package
                .components
                .iter()
                .find(|c| &c.name == element)
                .ok_or_else(|| {
                    coupling(describe(conn), format!("there is no component {element}"))
                })?;
            let declared = component
                .connectors
                .iter()
                .find(|k| &k.name == connector)
                .ok_or_else(|| {
                    coupling(
                        describe(conn),
                        format!("{element} has no connector {connector} in the SSD"),
                    )
                })?;
            types.push(declared.var_type);
        }
        if let [Some(a), Some(b)] = types[..]
            && a != b
        {
            return Err(coupling(
                describe(conn),
                format!("type mismatch: {a} output into {b} input"),
            ));
        }
    }
    Ok(())
}

/// The SSD's connectors of a component against its FMU: each is a variable of
/// the same causality and type.
fn check_connectors(
    component: &crate::ssp::Component,
    md: &ModelDescription,
    file: &str,
) -> Result<(), Error> {
    for connector in &component.connectors {
        let context = format!("component {}, connector {}", component.name, connector.name);
        let var = md
            .variable(&connector.name)
            .ok_or_else(|| coupling(&context, format!("{file} has no such variable")))?;
        if connector.kind != var.causality
            && !(connector.kind == "inout" && matches!(var.causality.as_str(), "input" | "output"))
        {
            return Err(coupling(
                &context,
                format!(
                    "kind {} in the SSD, causality {} in the FMU",
                    connector.kind, var.causality
                ),
            ));
        }
        if let Some(t) = connector.var_type
            && t != var.var_type
        {
            return Err(coupling(
                &context,
                format!("type mismatch: {t} in the SSD, {} in the FMU", var.var_type),
            ));
        }
    }
    Ok(())
}

/// A parameter value in the variable's own type.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Typed {
    Real(f64),
    Int(i32),
    Bool(bool),
}

fn typed(
    md: &ModelDescription,
    var: &crate::model_description::Variable,
    value: &Value,
) -> Result<Typed, String> {
    let int =
        |i: i64| i32::try_from(i).map_err(|_| format!("{i} is out of the range of an fmi2Integer"));
    match (var.var_type, value) {
        (VarType::Real, Value::Real(x)) => Ok(Typed::Real(*x)),
        (VarType::Real, Value::Integer(i)) => Ok(Typed::Real(*i as f64)),
        (VarType::Integer | VarType::Enumeration, Value::Integer(i)) => int(*i).map(Typed::Int),
        (VarType::Integer | VarType::Enumeration, Value::Real(x)) if x.fract() == 0.0 => {
            int(*x as i64).map(Typed::Int)
        }
        (VarType::Enumeration, Value::Text(item)) => md
            .enumeration_value(var, item)
            .map(Typed::Int)
            .ok_or_else(|| {
                format!(
                    "{item:?} is not an item of {}: one of {}",
                    var.declared_type.as_deref().unwrap_or("its enumeration"),
                    md.enumeration_items(var).join(", ")
                )
            }),
        (VarType::Boolean, Value::Boolean(b)) => Ok(Typed::Bool(*b)),
        (VarType::Boolean, Value::Integer(i @ (0 | 1))) => Ok(Typed::Bool(*i == 1)),
        (VarType::String, _) => Err("String parameters are not supported".into()),
        (t, v) => Err(format!("{v} is not a valid {t} value")),
    }
}

/// One run's settings; [`RunSettings::new`] gives every variable of every
/// output recorded and every calculated parameter read after initialization.
#[derive(Clone, Debug)]
pub struct RunSettings {
    pub start_time: f64,
    pub stop_time: f64,
    pub step: f64,
    pub ordering: Ordering,
    /// Applied after the system's own (the SSP's parameter sets), in order.
    pub parameters: Vec<Parameter>,
    /// `component.variable` names to record; None: every output.
    pub record: Option<Vec<String>>,
    /// `component.variable` names read once after initialization; None:
    /// every calculated parameter.
    pub after_init: Option<Vec<String>>,
    /// Real inputs the master sets itself at every communication point (a
    /// set-point step), after the component's connected inputs and before
    /// its outputs are read.
    pub step_inputs: Vec<StepInput>,
}

/// A Real input that steps from `before` to `after` at the first
/// communication point t >= at (within 1e-9 of a step, as the Python master).
#[derive(Clone, Debug, PartialEq)]
pub struct StepInput {
    /// `component.variable`
    pub variable: String,
    pub before: f64,
    pub after: f64,
    pub at: f64,
}

impl RunSettings {
    pub fn new(start_time: f64, stop_time: f64, step: f64, ordering: Ordering) -> RunSettings {
        RunSettings {
            start_time,
            stop_time,
            step,
            ordering,
            parameters: Vec::new(),
            record: None,
            after_init: None,
            step_inputs: Vec::new(),
        }
    }

    /// round((stop - start) / step) steps of exactly `step`, as the Python master.
    fn steps(&self) -> Result<usize, Error> {
        let span = self.stop_time - self.start_time;
        if !(self.step.is_finite() && self.step > 0.0) {
            return Err(Error::Settings(format!(
                "step = {}: must be positive",
                crate::short(self.step)
            )));
        }
        let n = (span / self.step).round_ties_even();
        let tolerance = 1e-9 * self.stop_time.abs().max(1.0);
        if !(1.0..1e12).contains(&n)
            || (self.start_time + n * self.step - self.stop_time).abs() > tolerance
        {
            return Err(Error::Settings(format!(
                "stop_time - start_time = {} is not a positive multiple of step = {}",
                crate::short(span),
                crate::short(self.step)
            )));
        }
        Ok(n as usize)
    }
}

/// The values recorded at every communication point, row by row.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// `component.variable`, one per column of `values`.
    pub columns: Vec<String>,
    pub time: Vec<f64>,
    /// Row-major: row i holds the values at `time[i]`.
    pub values: Vec<f64>,
}

impl Recording {
    pub fn rows(&self) -> usize {
        self.time.len()
    }

    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.columns.iter().position(|c| c == name)?;
        let n = self.columns.len();
        Some(self.values.iter().skip(j).step_by(n).copied().collect())
    }

    /// CSV with a `time` column first; values in their shortest exact form.
    pub fn write_csv(&self, out: impl std::io::Write) -> std::io::Result<()> {
        self.write_csv_typed(out, &vec![false; self.columns.len()])
    }

    /// The CSV with the columns flagged in `whole` (Integer, Boolean, Enumeration variables)
    /// written as whole numbers (`1`, not `1.0`); the values are exact in f64.
    pub fn write_csv_typed(
        &self,
        mut out: impl std::io::Write,
        whole: &[bool],
    ) -> std::io::Result<()> {
        writeln!(out, "time,{}", self.columns.join(","))?;
        let n = self.columns.len();
        for (i, t) in self.time.iter().enumerate() {
            write!(out, "{t:?}")?;
            for (v, whole) in self.values[i * n..(i + 1) * n].iter().zip(whole) {
                if *whole {
                    write!(out, ",{}", *v as i64)?;
                } else {
                    write!(out, ",{v:?}")?;
                }
            }
            writeln!(out)?;
        }
        Ok(())
    }
}

/// A completed run.
#[derive(Clone, Debug, Default)]
pub struct Run {
    pub recording: Recording,
    /// The variables read after initialization (`component.variable`, value).
    pub after_init: Vec<(String, Value)>,
    /// Every message the FMUs logged during the run.
    pub log: Vec<LogMessage>,
    /// The connector values each step started with (for [`System::fmus_alone`]).
    pub(crate) inputs: Option<Inputs>,
}

/// One FMU stepped alone ([`System::fmus_alone`]).
#[derive(Clone, Debug)]
pub struct Alone {
    pub component: String,
    /// CPU seconds ([`crate::cpu_time`]) of its loop of input sets and
    /// fmi2DoStep calls (and reads).
    pub seconds: f64,
    pub steps: usize,
    /// Its recorded variables (`component.variable`) after the last step.
    pub last: Vec<(String, f64)>,
}

/// Connector values, one row of each type per step (and, in Gauss-Seidel,
/// one for the last point), row-major.
#[derive(Clone, Debug, Default)]
pub(crate) struct Inputs {
    rows: usize,
    real: Vec<f64>,
    int: Vec<i32>,
    bool: Vec<i32>,
}

/// A run that stopped: the error names the component and carries its
/// messages; `partial` keeps what was recorded until then (None when it
/// stopped before the first communication point).
#[derive(Debug)]
pub struct Failure {
    pub error: Error,
    pub partial: Option<Box<Run>>,
}

impl From<Error> for Failure {
    fn from(error: Error) -> Failure {
        Failure {
            error,
            partial: None,
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

impl std::error::Error for Failure {}

// ---------------------------------------------------------------------------
// The plan: which values are read and set, in which order, and where they live.

/// Values read from one FMU in one call per type, into contiguous slots.
#[derive(Debug, Default)]
struct Fetch {
    comp: usize,
    vars: Vec<usize>,
    vrs: [Vec<u32>; 3],
    at: [usize; 3],
}

/// The connected inputs of one FMU, in connection order.
#[derive(Debug, Default)]
struct Push {
    vrs: [Vec<u32>; 3],
    /// The connector slot of each input.
    connectors: [Vec<usize>; 3],
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Action {
    Fetch(usize),
    Push(usize),
    /// The step inputs of a component (`Plan::drives`).
    Drive(usize),
}

#[derive(Debug)]
struct Plan {
    fetches: Vec<Fetch>,
    /// The Gauss-Seidel actions of a communication point.
    point: Vec<Action>,
    /// Per component: everything it records or connects, read last.
    final_fetch: Vec<Fetch>,
    pushes: Vec<Push>,
    /// Per link: the slot of its source value in `point`, and in `final_fetch`.
    point_source: Vec<usize>,
    final_source: Vec<usize>,
    /// Per recorded column: (kind, slot) where the ordering reads it.
    record: Vec<(Kind, usize)>,
    /// Per recorded column: (kind, slot in `final_fetch`), and its component.
    record_final: Vec<(Kind, usize)>,
    record_component: Vec<usize>,
    columns: Vec<String>,
    after_init: Vec<(usize, usize)>,
    slots: [usize; 3],
    /// The step inputs, resolved.
    drives: Vec<Drive>,
}

/// A [`StepInput`] resolved to its component and value reference.
#[derive(Clone, Copy, Debug)]
struct Drive {
    comp: usize,
    vr: u32,
    before: f64,
    after: f64,
    at: f64,
}

/// A stepped input's value at the communication point t (grid step h): as
/// the Python master computes it, `after` from the first point t >= at - 1e-9 h.
fn stepped(before: f64, after: f64, at: f64, t: f64, h: f64) -> f64 {
    if t >= at - 1e-9 * h { after } else { before }
}

impl Drive {
    fn value(&self, t: f64, h: f64) -> f64 {
        stepped(self.before, self.after, self.at, t, h)
    }
}

impl StepInput {
    /// Its value at the communication point t of a grid of step h.
    pub fn value_at(&self, t: f64, h: f64) -> f64 {
        stepped(self.before, self.after, self.at, t, h)
    }
}

impl System {
    fn plan(&self, settings: &RunSettings) -> Result<Plan, Error> {
        let n = self.components.len();
        let md = |c: usize| &self.components[c].fmu.model_description;
        let drives = self.resolve_step_inputs(&settings.step_inputs)?;
        let has_drive = |c: usize| drives.iter().any(|d| d.comp == c);
        let mut driven = vec![false; n];
        // What each component records, in the order of its ModelVariables.
        let mut recorded: Vec<Vec<bool>> =
            (0..n).map(|c| vec![false; md(c).variables.len()]).collect();
        let mut record_order = Vec::new();
        match &settings.record {
            None => {
                for (c, flags) in recorded.iter_mut().enumerate() {
                    for (v, var) in md(c).variables.iter().enumerate() {
                        if var.causality == "output" {
                            flags[v] = true;
                            record_order.push((c, v));
                        }
                    }
                }
            }
            Some(names) => {
                for name in names {
                    let (c, v) = self.locate(name, "recorded variable")?;
                    if kind_of(md(c).variables[v].var_type).is_none() {
                        return Err(Error::Settings(format!(
                            "{name}: String variables cannot be recorded"
                        )));
                    }
                    if !recorded[c][v] {
                        recorded[c][v] = true;
                        record_order.push((c, v));
                    }
                }
            }
        }
        let mut needed = recorded.clone();
        for l in &self.links {
            needed[l.src][l.src_var] = true;
        }
        let mut slots = [0usize; 3];
        let mut new_fetch = |c: usize, vars: Vec<usize>| {
            let mut f = Fetch {
                comp: c,
                ..Fetch::default()
            };
            f.at = slots;
            for &v in &vars {
                let var = &md(c).variables[v];
                let k = kind_of(var.var_type).expect("no String variable is read") as usize;
                f.vrs[k].push(var.value_reference);
                slots[k] += 1;
            }
            f.vars = vars;
            f
        };
        let slot_in = |f: &Fetch, v: usize| -> (Kind, usize) {
            let var = &md(f.comp).variables[v];
            let kind = kind_of(var.var_type).expect("no String variable is read");
            let before = f
                .vars
                .iter()
                .take_while(|&&w| w != v)
                .filter(|&&w| kind_of(md(f.comp).variables[w].var_type) == Some(kind));
            (kind, f.at[kind as usize] + before.count())
        };

        // Gauss-Seidel: which FMU is set and read when.
        let inputs_of = |c: usize| -> Vec<usize> {
            (0..self.links.len())
                .filter(|&l| self.links[l].dst == c)
                .collect()
        };
        let mut fetches: Vec<Fetch> = Vec::new();
        let mut point = Vec::new();
        let mut known: HashMap<(usize, usize), usize> = HashMap::new(); // (c, v) -> fetch
        let mut pushed = vec![false; n];
        let mut read_early: Vec<Vec<bool>> =
            (0..n).map(|c| vec![false; md(c).variables.len()]).collect();
        let mut point_source = vec![0; self.links.len()];
        while pushed.iter().any(|p| !p) {
            let ready = (0..n).find(|&c| {
                !pushed[c]
                    && inputs_of(c)
                        .iter()
                        .all(|&l| known.contains_key(&(self.links[l].src, self.links[l].src_var)))
            });
            if let Some(c) = ready {
                if !inputs_of(c).is_empty() {
                    point.push(Action::Push(c));
                }
                // As the Python master: its own inputs after the connected ones, before a read.
                if has_drive(c) && !driven[c] {
                    point.push(Action::Drive(c));
                    driven[c] = true;
                }
                // Each input takes the value its source had when it was read for this point.
                for l in inputs_of(c) {
                    let link = &self.links[l];
                    point_source[l] =
                        slot_in(&fetches[known[&(link.src, link.src_var)]], link.src_var).1;
                }
                pushed[c] = true;
                // A value read earlier in this point stays valid unless it
                // depends directly on an input just set: only the others are
                // read now (none for a plant whose recorded outputs are its
                // states).
                let set_now: Vec<usize> = inputs_of(c)
                    .iter()
                    .map(|&l| self.links[l].dst_var)
                    .collect();
                let vars: Vec<usize> = (0..md(c).variables.len())
                    .filter(|&v| {
                        needed[c][v]
                            && (!read_early[c][v]
                                || md(c)
                                    .direct_dependencies(v)
                                    .iter()
                                    .any(|d| set_now.contains(d)))
                    })
                    .collect();
                if !vars.is_empty() {
                    for &v in &vars {
                        known.insert((c, v), fetches.len());
                    }
                    point.push(Action::Fetch(fetches.len()));
                    fetches.push(new_fetch(c, vars));
                }
                continue;
            }
            // No FMU has all its inputs: read the first FMU whose connected
            // outputs need none of its unset inputs (all it records or
            // connects, as the fmpy master reads all outputs; the others are
            // read again once its inputs are set).
            let early = (0..n).filter(|&c| !pushed[c]).find_map(|c| {
                let connected: Vec<usize> = inputs_of(c)
                    .iter()
                    .map(|&l| self.links[l].dst_var)
                    .collect();
                let mut vars = Vec::new();
                for l in &self.links {
                    if l.src == c
                        && !known.contains_key(&(c, l.src_var))
                        && !vars.contains(&l.src_var)
                        && md(c)
                            .direct_dependencies(l.src_var)
                            .iter()
                            .all(|d| !connected.contains(d))
                    {
                        vars.push(l.src_var);
                    }
                }
                (!vars.is_empty()).then_some((c, vars))
            });
            let Some((c, vars)) = early else {
                let waiting: Vec<String> = (0..n)
                    .filter(|&c| !pushed[c])
                    .map(|c| self.components[c].name.clone())
                    .collect();
                return Err(coupling(
                    format!("system {}", self.name),
                    format!(
                        "algebraic loop: the outputs of {} all depend directly on inputs that are not yet set",
                        waiting.join(", ")
                    ),
                ));
            };
            // Only the outputs that depend on no unset input are known now;
            // everything else it needs is read too (in the same calls), for
            // the values that turn out not to depend on its inputs.
            for &v in &vars {
                known.insert((c, v), fetches.len());
            }
            let all: Vec<usize> = (0..md(c).variables.len())
                .filter(|&v| needed[c][v])
                .collect();
            for &v in &all {
                read_early[c][v] = true;
            }
            if has_drive(c) && !driven[c] {
                point.push(Action::Drive(c));
                driven[c] = true;
            }
            point.push(Action::Fetch(fetches.len()));
            fetches.push(new_fetch(c, all));
        }

        // Jacobi: each FMU reads everything it needs right after its step.
        let final_fetch: Vec<Fetch> = (0..n)
            .map(|c| {
                new_fetch(
                    c,
                    (0..md(c).variables.len())
                        .filter(|&v| needed[c][v])
                        .collect(),
                )
            })
            .collect();
        let final_source = self
            .links
            .iter()
            .map(|l| slot_in(&final_fetch[l.src], l.src_var).1)
            .collect();
        // Recorded values: in Gauss-Seidel each from the last read of it in
        // the point.
        let mut last_read: HashMap<(usize, usize), usize> = HashMap::new();
        for action in &point {
            if let Action::Fetch(f) = *action {
                for &v in &fetches[f].vars {
                    last_read.insert((fetches[f].comp, v), f);
                }
            }
        }
        let record_gs: Vec<(Kind, usize)> = record_order
            .iter()
            .map(|&(c, v)| slot_in(&fetches[last_read[&(c, v)]], v))
            .collect();
        let record_final: Vec<(Kind, usize)> = record_order
            .iter()
            .map(|&(c, v)| slot_in(&final_fetch[c], v))
            .collect();
        let record = match settings.ordering {
            Ordering::GaussSeidel => record_gs,
            _ => record_final.clone(),
        };
        let record_component = record_order.iter().map(|&(c, _)| c).collect();
        let columns = record_order
            .iter()
            .map(|&(c, v)| format!("{}.{}", self.components[c].name, md(c).variables[v].name))
            .collect();

        let pushes = (0..n)
            .map(|c| {
                let mut p = Push::default();
                for l in inputs_of(c) {
                    let link = &self.links[l];
                    let k = link.kind as usize;
                    p.vrs[k].push(md(c).variables[link.dst_var].value_reference);
                    p.connectors[k].push(link.slot);
                }
                p
            })
            .collect();
        let after_init = match &settings.after_init {
            None => (0..n)
                .flat_map(|c| {
                    md(c)
                        .variables
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.causality == "calculatedParameter")
                        .map(move |(v, _)| (c, v))
                })
                .collect(),
            Some(names) => names
                .iter()
                .map(|name| self.locate(name, "variable read after initialization"))
                .collect::<Result<_, _>>()?,
        };
        Ok(Plan {
            fetches,
            point,
            final_fetch,
            pushes,
            point_source,
            final_source,
            record,
            record_final,
            record_component,
            columns,
            after_init,
            slots,
            drives,
        })
    }
}

/// The values of a run: what was read (by slot), the connector values (by
/// link slot), the scratch buffers of the sets, and the recording.
struct State {
    real: Vec<f64>,
    int: Vec<i32>,
    bool: Vec<i32>,
    connector_real: Vec<f64>,
    connector_int: Vec<i32>,
    connector_bool: Vec<i32>,
    scratch_real: Vec<f64>,
    scratch_int: Vec<i32>,
    scratch_bool: Vec<i32>,
    recording: Recording,
    inputs: Option<Inputs>,
}

impl State {
    /// Everything allocated up front: a step allocates nothing.
    fn new(plan: &Plan, links: &[Link], n_steps: usize) -> State {
        let count = |k: Kind| links.iter().filter(|l| l.kind == k).count();
        let rows = n_steps + 1;
        State {
            real: vec![0.0; plan.slots[Kind::Real as usize]],
            int: vec![0; plan.slots[Kind::Int as usize]],
            bool: vec![0; plan.slots[Kind::Bool as usize]],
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

    fn fetch(&mut self, f: &Fetch, instance: &mut Instance) -> Result<(), Error> {
        let [real, int, bool] = &f.vrs;
        if !real.is_empty() {
            let at = f.at[Kind::Real as usize];
            instance.get_real(real, &mut self.real[at..at + real.len()])?;
        }
        if !int.is_empty() {
            let at = f.at[Kind::Int as usize];
            instance.get_integer(int, &mut self.int[at..at + int.len()])?;
        }
        if !bool.is_empty() {
            let at = f.at[Kind::Bool as usize];
            instance.get_boolean(bool, &mut self.bool[at..at + bool.len()])?;
        }
        Ok(())
    }

    fn push(&mut self, p: &Push, instance: &mut Instance) -> Result<(), Error> {
        let [real, int, bool] = &p.vrs;
        if !real.is_empty() {
            self.scratch_real.clear();
            let values = p.connectors[Kind::Real as usize]
                .iter()
                .map(|&s| self.connector_real[s]);
            self.scratch_real.extend(values);
            instance.set_real(real, &self.scratch_real)?;
        }
        if !int.is_empty() {
            self.scratch_int.clear();
            let values = p.connectors[Kind::Int as usize]
                .iter()
                .map(|&s| self.connector_int[s]);
            self.scratch_int.extend(values);
            instance.set_integer(int, &self.scratch_int)?;
        }
        if !bool.is_empty() {
            self.scratch_bool.clear();
            let values = p.connectors[Kind::Bool as usize]
                .iter()
                .map(|&s| self.connector_bool[s]);
            self.scratch_bool.extend(values);
            instance.set_boolean(bool, &self.scratch_bool)?;
        }
        Ok(())
    }

    /// Keeps the connector values this step starts with, or the last point
    /// has (a capturing run).
    fn capture(&mut self) {
        if let Some(inputs) = &mut self.inputs {
            inputs.rows += 1;
            inputs.real.extend_from_slice(&self.connector_real);
            inputs.int.extend_from_slice(&self.connector_int);
            inputs.bool.extend_from_slice(&self.connector_bool);
        }
    }

    /// The connector values step `k` of a capturing run started with.
    fn load_connectors(&mut self, inputs: &Inputs, k: usize) {
        fn row<T: Copy>(to: &mut [T], from: &[T], k: usize) {
            let n = to.len();
            to.copy_from_slice(&from[k * n..(k + 1) * n]);
        }
        row(&mut self.connector_real, &inputs.real, k);
        row(&mut self.connector_int, &inputs.int, k);
        row(&mut self.connector_bool, &inputs.bool, k);
    }

    /// A read value as recorded (f64).
    fn value(&self, (kind, slot): (Kind, usize)) -> f64 {
        match kind {
            Kind::Real => self.real[slot],
            Kind::Int => f64::from(self.int[slot]),
            Kind::Bool => f64::from(self.bool[slot]),
        }
    }

    /// The connector value of `link` from the read value in `source`.
    fn connect(&mut self, link: &Link, source: usize) {
        match link.kind {
            Kind::Real => self.connector_real[link.slot] = self.real[source],
            Kind::Int => self.connector_int[link.slot] = self.int[source],
            Kind::Bool => self.connector_bool[link.slot] = self.bool[source],
        }
    }

    fn record(&mut self, plan: &Plan, t: f64) {
        self.recording.time.push(t);
        for &column in &plan.record {
            let value = self.value(column);
            self.recording.values.push(value);
        }
    }
}
