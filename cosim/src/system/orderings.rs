//! A run: the FMUs instantiated and initialized, then stepped in one of the
//! three orderings (the module docs of [`super`]).

use crate::fmu::Instance;
use crate::{Error, Value};

use super::System;
use super::connections::{Link, Typed};
use super::plan::{Action, Once, Plan, RealCall};
use super::results::{Failure, Run};
use super::settings::{Ordering, RunSettings};
use super::state::{Inputs, Kind, State};

impl System {
    /// Run once. The FMUs are instantiated afresh (the extracted files are
    /// reused), so a System runs any number of times, from any thread.
    pub fn run(&self, settings: &RunSettings) -> Result<Run, Failure> {
        self.run_capturing(settings, false)
    }

    /// A run that also keeps, when `capture`, the connector values each step
    /// starts with (for [`System::fmus_alone`]).
    pub(super) fn run_capturing(
        &self,
        settings: &RunSettings,
        capture: bool,
    ) -> Result<Run, Failure> {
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

    pub(super) fn run_with(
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
        let after_init = read_once(&plan.after_init, instances)?;
        let mut state = State::new(plan, &self.links, n_steps);
        if capture {
            state.inputs = Some(Inputs::default());
        }
        let mut stepping = Stepping {
            plan,
            links: &self.links,
            state: &mut state,
            instances,
        };
        let outcome = match settings.ordering {
            Ordering::GaussSeidel => stepping.gauss_seidel(settings, n_steps),
            Ordering::Jacobi | Ordering::JacobiIvp => stepping.jacobi(settings, n_steps),
        };
        let outcome = outcome.and_then(|()| read_once(&plan.at_end, instances));
        let mut run = Run {
            recording: state.recording,
            after_init,
            at_end: Vec::new(),
            log: Vec::new(),
            inputs: state.inputs,
        };
        match outcome {
            Ok(at_end) => {
                run.at_end = at_end;
                Ok(run)
            }
            Err(error) => Err(Failure {
                error,
                partial: Some(Box::new(run)),
            }),
        }
    }
}

/// The variables `vars` read once, named `component.variable`.
fn read_once(vars: &[Once], instances: &mut [Instance]) -> Result<Vec<(String, Value)>, Error> {
    let mut values = Vec::with_capacity(vars.len());
    for var in vars {
        let (instance, vr) = (&mut instances[var.comp], [var.vr]);
        let value = match var.kind {
            Kind::Real => {
                let mut x = [0.0];
                instance.get_real(&vr, &mut x)?;
                Value::Real(x[0])
            }
            Kind::Int => {
                let mut x = [0];
                instance.get_integer(&vr, &mut x)?;
                Value::Integer(x[0].into())
            }
            Kind::Bool => {
                let mut x = [0];
                instance.get_boolean(&vr, &mut x)?;
                Value::Boolean(x[0] != 0)
            }
        };
        values.push((var.name.clone(), value));
    }
    Ok(values)
}

/// A run being stepped: the plan and connections it follows, its values and its instances.
struct Stepping<'a> {
    plan: &'a Plan,
    links: &'a [Link],
    state: &'a mut State,
    instances: &'a mut [Instance],
}

impl Stepping<'_> {
    fn gauss_seidel(&mut self, settings: &RunSettings, n_steps: usize) -> Result<(), Error> {
        let h = settings.step;
        let mut clock = settings.clock();
        for k in 0..=n_steps {
            let t = clock.tick();
            // Only a capturing run keeps the connector values (the inputs it replays).
            let keep = self.state.inputs.is_some();
            self.propagate(t, h, keep)?;
            self.state.record(self.plan, t);
            self.state.capture(); // the last point's too: its values are recorded
            if k == n_steps {
                break;
            }
            for instance in self.instances.iter_mut() {
                instance.do_step(t, h)?;
            }
        }
        Ok(())
    }

    fn jacobi(&mut self, settings: &RunSettings, n_steps: usize) -> Result<(), Error> {
        if settings.ordering == Ordering::JacobiIvp {
            let (t0, h) = (settings.start_time, settings.step);
            self.propagate(t0, h, true)?; // the connector values plain Jacobi starts from
        }
        let (plan, links) = (self.plan, self.links);
        let (state, instances) = (&mut *self.state, &mut *self.instances);
        let h = settings.step;
        let mut clock = settings.clock();
        let mut t = clock.tick();
        for (fetch, instance) in plan.final_fetch.iter().zip(instances.iter_mut()) {
            state.fetch(fetch, instance)?;
        }
        state.record(plan, t);
        for _ in 0..n_steps {
            state.capture();
            if let Some(real) = &plan.real_jacobi {
                for (step, instance) in real.steps.iter().zip(instances.iter_mut()) {
                    if let Some((vrs, from)) = &step.set {
                        instance.set_real(vrs, &state.connector_real[from.clone()])?;
                    }
                    instance.do_step(t, h)?;
                    if let Some((vrs, into)) = &step.get {
                        instance.get_real(vrs, &mut state.real[into.clone()])?;
                    }
                }
                for &(slot, source) in &real.links {
                    state.connector_real[slot] = state.real[source];
                }
            } else {
                for (c, instance) in instances.iter_mut().enumerate() {
                    state.push(&plan.pushes[c], instance)?;
                    drive(plan, c, instance, t, h)?;
                    instance.do_step(t, h)?;
                    state.fetch(&plan.final_fetch[c], instance)?;
                }
                // The connections apply only after every FMU has stepped.
                for (link, &source) in links.iter().zip(&plan.final_source) {
                    state.connect(link, source);
                }
            }
            t = clock.tick();
            state.record(plan, t);
        }
        Ok(())
    }

    /// One pass of the Gauss-Seidel actions at a communication point: inputs set from the
    /// values just read, in the order of the connection graph; with `keep_connectors`,
    /// each connector value is also kept.
    fn propagate(&mut self, t: f64, h: f64, keep_connectors: bool) -> Result<(), Error> {
        let (plan, links) = (self.plan, self.links);
        let (state, instances) = (&mut *self.state, &mut *self.instances);
        // The list of calls keeps no connector values: a capturing run walks the actions.
        if !keep_connectors && let Some(calls) = &plan.real_point {
            for call in calls {
                match call {
                    RealCall::Get { comp, vrs, into } => {
                        instances[*comp].get_real(vrs, &mut state.real[into.clone()])?
                    }
                    RealCall::Set { comp, vrs, from } => {
                        instances[*comp].set_real(vrs, &state.real[from.clone()])?
                    }
                }
            }
            return Ok(());
        }
        for action in &plan.point {
            match *action {
                Action::Drive(c) => drive(plan, c, &mut instances[c], t, h)?,
                Action::Fetch(f) => {
                    let fetch = &plan.fetches[f];
                    state.fetch(fetch, &mut instances[fetch.comp])?;
                }
                Action::Push(c) => {
                    if keep_connectors {
                        for &(link, source) in &plan.point_links[c] {
                            state.connect(&links[link], source);
                        }
                    }
                    state.push_reads(&plan.point_pushes[c], &mut instances[c])?;
                }
            }
        }
        Ok(())
    }
}

/// Sets the step inputs of component `c` to their values at t.
pub(super) fn drive(
    plan: &Plan,
    c: usize,
    instance: &mut Instance,
    t: f64,
    h: f64,
) -> Result<(), Error> {
    for d in plan.drives.iter().filter(|d| d.comp == c) {
        instance.set_real(&[d.vr], &[d.input.value_at(t, h)])?;
    }
    Ok(())
}
