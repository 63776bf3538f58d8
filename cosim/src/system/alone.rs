//! What the FMUs cost on their own, without a master: the floor of any master.

use super::System;
use super::orderings::drive;
use super::results::{Failure, Run};
use super::settings::{Ordering, RunSettings};
use super::state::State;

/// One FMU stepped alone ([`System::fmus_alone`]).
#[derive(Clone, Debug)]
pub struct Alone {
    pub component: String,
    /// CPU seconds ([`crate::cpu_time`]) of its loop of input sets and
    /// fmi2DoStep calls (and reads).
    pub seconds: f64,
    /// CPU seconds of its instantiation and initialization (the parameters
    /// set, up to fmi2ExitInitializationMode): work every run of it needs,
    /// whatever the master.
    pub init_seconds: f64,
    pub steps: usize,
    /// Its recorded variables (`component.variable`) after the last step.
    pub last: Vec<(String, f64)>,
}

impl System {
    /// What the FMUs cost on their own, without a master: the coupled run,
    /// then each FMU instantiated and initialized again and stepped alone
    /// through the same communication points, its connected inputs set before
    /// each step to the values the coupled run gave it (one fmi2Set call per
    /// type, then fmi2DoStep; nothing read). Each component's time covers
    /// that loop only (its instantiation and initialization are timed apart);
    /// its recorded variables are read once at the end, and equal the coupled
    /// run's last row bit for bit (the FMU did the same work). With `read`,
    /// each FMU also has what the coupled run reads of it (its connected and
    /// recorded variables) read after each step, in the same calls: what a
    /// master's reads cost inside the FMU.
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
            let instantiated = crate::cpu_time();
            let mut instance = self.start(c, settings, &parameters)?;
            let init_seconds = crate::cpu_time() - instantiated;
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
                init_seconds,
                steps: n_steps,
                last,
            });
        }
        let _ = crate::log::take();
        Ok((run, alone))
    }
}
