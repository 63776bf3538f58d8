//! What the FMUs cost on their own, without a master: the floor of any master.

use super::System;
use super::connections::{Link, Typed, coupling};
use super::plan::{Action, Plan, Push};
use super::results::{Failure, Run};
use super::settings::{Drive, Ordering, RunSettings};
use super::state::{Inputs, Rows, State};
use crate::Error;
use crate::fmu::Instance;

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
    /// each step to the values the coupled run gave it (gathered into a row
    /// per step before the clock starts; then one fmi2Set call per type and
    /// fmi2DoStep a step, nothing read). Each component's time covers
    /// that loop only (its instantiation and initialization are timed apart);
    /// its recorded variables are read once at the end, and equal the coupled
    /// run's last row bit for bit (the FMU did the same work).
    ///
    /// With `read`, each FMU also has what the coupled run reads of it (its
    /// connected and recorded variables) read where the coupled run reads it:
    /// what a master's reads cost inside the FMU. In a Gauss-Seidel point
    /// that is among its sets in the point's order (the controller's inputs
    /// set, then its u read, which computes the law that its step then
    /// uses), in Jacobi after its step. Every value it reads for a
    /// connection must then be the coupled run's, bit for bit, or the call
    /// fails: the FMU did not replay its run, and its figures would not be
    /// those of the coupled run's work.
    pub fn fmus_alone(
        &self,
        settings: &RunSettings,
        read: bool,
    ) -> Result<(Run, Vec<Alone>), Failure> {
        let mut parameters = self.resolve_parameters(&self.parameters)?;
        parameters.extend(self.resolve_parameters(&settings.parameters)?);
        let plan = self.plan(settings)?;
        let mut run = self.run_capturing(settings, true)?;
        let inputs = run.inputs.take().expect("a capturing run keeps its inputs");
        let mut alone = Vec::with_capacity(self.components.len());
        for c in 0..self.components.len() {
            alone.push(self.step_alone(c, settings, &plan, &parameters, &inputs, read)?);
        }
        let _ = crate::log::take();
        Ok((run, alone))
    }

    /// Component `c` instantiated, initialized and stepped alone with the
    /// connector values `inputs` of a capturing run ([`System::fmus_alone`]).
    fn step_alone(
        &self,
        c: usize,
        settings: &RunSettings,
        plan: &Plan,
        parameters: &[(usize, u32, Typed)],
        inputs: &Inputs,
        read: bool,
    ) -> Result<Alone, Error> {
        let n_steps = settings.steps()?;
        let gauss_seidel = settings.ordering == Ordering::GaussSeidel;
        // Its part of a Gauss-Seidel point, in the point's order.
        let point: Vec<Action> = plan
            .point
            .iter()
            .copied()
            .filter(|&action| match action {
                Action::Push(d) | Action::Drive(d) => d == c,
                Action::Fetch(f) => plan.fetches[f].comp == c,
            })
            .collect();
        // The links out of it, each with the slot the ordering reads its source into.
        let outgoing: Vec<(usize, usize)> = (0..self.links.len())
            .filter(|&l| self.links[l].src == c)
            .map(|l| {
                let source = if gauss_seidel {
                    plan.point_links[self.links[l].dst]
                        .iter()
                        .find(|&&(link, _)| link == l)
                        .map(|&(_, source)| source)
                        .expect("a Gauss-Seidel point reads the source of every link")
                } else {
                    plan.final_source[l]
                };
                (l, source)
            })
            .collect();
        let mut clock = settings.clock();
        let times: Vec<f64> = (0..=n_steps).map(|_| clock.tick()).collect();
        // Every set gathered before the clock starts: the loop holds the
        // FMU's calls and nothing of the replay's own bookkeeping.
        let replay = Replay::new(
            plan,
            c,
            inputs,
            &times,
            settings.step,
            &self.links,
            &outgoing,
        );
        // The first link whose value read differs from the coupled run's: (link, read, coupled, t).
        let mut differs = None;
        let _ = crate::log::take();
        let instantiated = crate::cpu_time();
        let mut instance = self.start(c, settings, parameters)?;
        let init_seconds = crate::cpu_time() - instantiated;
        let mut state = State::new(plan, &self.links, 0);
        let h = settings.step;
        let started = crate::cpu_time();
        for (k, &t) in times[..n_steps].iter().enumerate() {
            let read_before = if read && gauss_seidel {
                for &action in &point {
                    match action {
                        Action::Push(_) => replay.push(k, &mut instance)?,
                        Action::Drive(_) => replay.drive(k, &mut instance)?,
                        Action::Fetch(f) => state.fetch(&plan.fetches[f], &mut instance)?,
                    }
                }
                true
            } else {
                replay.push(k, &mut instance)?;
                replay.drive(k, &mut instance)?;
                // Jacobi: step k starts with what the reads after step k - 1 gave.
                read && k > 0
            };
            if read_before && differs.is_none() {
                let coupled = row(&replay.coupled_reads, outgoing.len(), k);
                differs = outgoing
                    .iter()
                    .zip(coupled)
                    .find_map(|(&(l, source), &coupled)| {
                        let read = state.value((self.links[l].kind, source));
                        (read.to_bits() != coupled.to_bits()).then_some((l, read, coupled, t))
                    });
            }
            instance.do_step(t, h)?;
            if read && !gauss_seidel {
                state.fetch(&plan.final_fetch[c], &mut instance)?;
            }
        }
        let seconds = crate::cpu_time() - started;
        if let Some((l, alone, coupled, at)) = differs {
            let variable =
                &self.components[c].fmu.model_description.variables[self.links[l].src_var];
            return Err(coupling(
                format!("{} stepped alone", self.components[c].name),
                format!(
                    "at t = {at} it read {} = {alone}, where the coupled run read {coupled}: \
                     the FMU does not replay its run from the same inputs, so its figures are \
                     not those of the coupled run's work",
                    variable.name
                ),
            ));
        }
        if inputs.rows > n_steps {
            // Gauss-Seidel records the last point with its inputs set.
            replay.push(n_steps, &mut instance)?;
            replay.drive(n_steps, &mut instance)?;
        }
        state.fetch(&plan.final_fetch[c], &mut instance)?;
        let last = (0..plan.columns.len())
            .filter(|&j| plan.record_component[j] == c)
            .map(|j| (plan.columns[j].clone(), state.value(plan.record_final[j])))
            .collect();
        let _ = instance.terminate();
        Ok(Alone {
            component: self.components[c].name.clone(),
            seconds,
            init_seconds,
            steps: n_steps,
            last,
        })
    }
}

/// One FMU's sets at each step of a replay, gathered from a capturing run's
/// connector values before the replay is timed: a step of it is then one
/// fmi2Set call per type from a row, its step inputs, and fmi2DoStep.
struct Replay<'a> {
    push: &'a Push,
    rows: Rows,
    /// The value reference of each of its step inputs, and their values, a row per step.
    drives: Vec<u32>,
    drive_values: Vec<f64>,
    /// What the coupled run read for each of its outgoing links, as recorded
    /// (f64), a row per step: what the replay's reads must give.
    coupled_reads: Vec<f64>,
}

impl<'a> Replay<'a> {
    // Never inlined: an instruction counter (rip.instruction_bench) leaves it
    // out by name, as it leaves out the capturing run.
    #[inline(never)]
    fn new(
        plan: &'a Plan,
        c: usize,
        inputs: &Inputs,
        times: &[f64],
        h: f64,
        links: &[Link],
        outgoing: &[(usize, usize)],
    ) -> Replay<'a> {
        let push = &plan.pushes[c];
        // a row per step, and in Gauss-Seidel one for the last point
        let rows = inputs.rows;
        let drives: Vec<&Drive> = plan.drives.iter().filter(|d| d.comp == c).collect();
        Replay {
            push,
            rows: inputs.rows(&push.from, rows),
            drives: drives.iter().map(|d| d.vr).collect(),
            drive_values: times[..rows]
                .iter()
                .flat_map(|&t| drives.iter().map(move |d| d.input.value_at(t, h)))
                .collect(),
            coupled_reads: (0..times.len() - 1)
                .flat_map(|k| {
                    outgoing
                        .iter()
                        .map(move |&(l, _)| inputs.value(&links[l], k))
                })
                .collect(),
        }
    }

    /// Its connected inputs as they were at step `k`. Always inlined into
    /// the timed loop (the tail calls it too): a call would be the replay's own work.
    #[inline(always)]
    fn push(&self, k: usize, instance: &mut Instance) -> Result<(), Error> {
        let vrs = &self.push.vrs;
        if !vrs.real.is_empty() {
            instance.set_real(&vrs.real, row(&self.rows.real, vrs.real.len(), k))?;
        }
        if !vrs.int.is_empty() {
            instance.set_integer(&vrs.int, row(&self.rows.int, vrs.int.len(), k))?;
        }
        if !vrs.bool.is_empty() {
            instance.set_boolean(&vrs.bool, row(&self.rows.bool, vrs.bool.len(), k))?;
        }
        Ok(())
    }

    /// Its step inputs at step `k` (always inlined, as `push`).
    #[inline(always)]
    fn drive(&self, k: usize, instance: &mut Instance) -> Result<(), Error> {
        let values = row(&self.drive_values, self.drives.len(), k);
        for (vr, value) in self.drives.iter().zip(values) {
            instance.set_real(std::slice::from_ref(vr), std::slice::from_ref(value))?;
        }
        Ok(())
    }
}

/// Row `k` of a row-major table `width` wide.
fn row<T>(values: &[T], width: usize, k: usize) -> &[T] {
    &values[k * width..(k + 1) * width]
}

#[cfg(test)]
mod tests {
    use super::super::state::Inputs;
    use super::super::{Ordering, RunSettings, paper_loop};

    /// Stepped alone from an input the coupled run did not give it, the plant
    /// goes another way: with reads, the first state it reads that differs
    /// from the coupled run's is an error naming it; without, nothing is read.
    #[test]
    fn reads_that_are_not_the_coupled_runs_are_refused() {
        let system = paper_loop();
        let plant = system
            .components
            .iter()
            .position(|c| c.name == "plant")
            .expect("the loop has a plant");
        for ordering in Ordering::ALL {
            let settings = RunSettings::new(0.0, 0.1, 1e-3, ordering);
            let parameters = system.resolve_parameters(&system.parameters).unwrap();
            let plan = system.plan(&settings).unwrap();
            let mut run = system.run_capturing(&settings, true).unwrap();
            let mut inputs = run.inputs.take().unwrap();
            let replay = |inputs: &Inputs, read| {
                system.step_alone(plant, &settings, &plan, &parameters, inputs, read)
            };
            for read in [false, true] {
                replay(&inputs, read).unwrap_or_else(|e| panic!("{ordering}: {e}"));
            }
            let u = system.links.iter().find(|l| l.dst == plant).unwrap();
            let per_row = inputs.real.len() / inputs.rows;
            inputs.real[50 * per_row + u.slot] += 0.01; // the u of step 50
            assert!(replay(&inputs, false).is_ok(), "{ordering}: nothing read");
            let error = replay(&inputs, true).unwrap_err().to_string();
            assert!(
                error.starts_with("plant stepped alone: at t = 0.051")
                    && error.contains("where the coupled run read"),
                "{ordering}: {error}"
            );
        }
    }
}
