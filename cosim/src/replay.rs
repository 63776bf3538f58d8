//! One component driven alone through measured inputs: the simulation that a parameter
//! fit compares with a measured run.
//!
//! The component is instantiated, given its parameters and initialized at the first sample
//! time; then, for every interval between two samples, its Real inputs are set to their
//! values at the left sample (held over the interval, a zero-order hold), one fmi2DoStep
//! covers the interval, and the recorded Real variables are read. The samples need not be
//! uniform: each step is the interval to the next sample. The fmpy implementation of the same
//! calls (scripts/rip/identify.py) gives the same numbers bit for bit.

use crate::model_description::{Causality, VarType};
use crate::system::{System, Typed};
use crate::{Error, LogMessage, Ordering, Parameter, Recording, RunSettings};

/// A replay's result: the recorded variables at every sample (the first row right after
/// initialization) and what the FMU logged.
#[derive(Clone, Debug, Default)]
pub struct Replay {
    pub recording: Recording,
    pub log: Vec<LogMessage>,
}

impl System {
    /// Drives component `component` alone through `times` (strictly increasing), its Real
    /// inputs `inputs` (`(name, values)`, one value per time) held between the samples, and
    /// records the Real variables `record` at every time. `parameters` apply after the
    /// system's own. On an FMU call that fails, the error names the call and the time.
    pub fn replay(
        &self,
        component: &str,
        times: &[f64],
        inputs: &[(String, Vec<f64>)],
        parameters: &[Parameter],
        record: &[String],
    ) -> Result<Replay, Error> {
        let c = self
            .components
            .iter()
            .position(|x| x.name == component)
            .ok_or_else(|| Error::Settings(format!("there is no component {component}")))?;
        check_times(times)?;
        let md = &self.components[c].fmu.model_description;
        let real = |name: &str, causality: Option<Causality>| -> Result<u32, Error> {
            let (_, v) = self.locate(&format!("{component}.{name}"), "replay variable")?;
            let var = &md.variables[v];
            let error = |reason: String| Error::Parameter {
                component: component.to_owned(),
                variable: name.to_owned(),
                reason,
            };
            if var.var_type != VarType::Real {
                return Err(error(format!("is a {}, not a Real", var.var_type)));
            }
            if let Some(wanted) = causality
                && var.causality != wanted
            {
                return Err(error(format!("is a {}, not an {wanted}", var.causality)));
            }
            Ok(var.value_reference)
        };
        let mut input_vrs = Vec::with_capacity(inputs.len());
        for (name, values) in inputs {
            input_vrs.push(real(name, Some(Causality::Input))?);
            if values.len() != times.len() {
                return Err(Error::Settings(format!(
                    "input {name}: {} values for {} times",
                    values.len(),
                    times.len()
                )));
            }
            if let Some(k) = values.iter().position(|x| !x.is_finite()) {
                return Err(Error::Settings(format!(
                    "input {name} at t = {}: {} is not a finite number",
                    crate::short(times[k]),
                    crate::short(values[k])
                )));
            }
        }
        let record_vrs = record
            .iter()
            .map(|name| real(name, None))
            .collect::<Result<Vec<u32>, Error>>()?;

        let mut all = self.resolve_parameters(&self.parameters)?;
        all.extend(self.resolve_parameters(parameters)?);
        let ours: Vec<(usize, u32, Typed)> = all.into_iter().filter(|p| p.0 == c).collect();
        let settings =
            RunSettings::new(times[0], times[times.len() - 1], 1.0, Ordering::GaussSeidel);
        let _ = crate::log::take();
        let result = self.replay_with(c, &settings, &ours, times, inputs, &input_vrs, &record_vrs);
        let log = crate::log::take();
        let recording = result?;
        Ok(Replay {
            recording: Recording {
                columns: record.to_vec(),
                ..recording
            },
            log,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn replay_with(
        &self,
        c: usize,
        settings: &RunSettings,
        parameters: &[(usize, u32, Typed)],
        times: &[f64],
        inputs: &[(String, Vec<f64>)],
        input_vrs: &[u32],
        record_vrs: &[u32],
    ) -> Result<Recording, Error> {
        let mut instance = self.start(c, settings, parameters)?;
        let n = times.len();
        let mut recording = Recording {
            columns: Vec::new(),
            time: Vec::with_capacity(n),
            values: vec![0.0; n * record_vrs.len()],
        };
        let width = record_vrs.len();
        let mut u = vec![0.0; input_vrs.len()];
        let result = (|| {
            for k in 0..n {
                for (slot, (_, values)) in u.iter_mut().zip(inputs) {
                    *slot = values[k];
                }
                if !u.is_empty() {
                    instance.set_real(input_vrs, &u)?;
                }
                if width > 0 {
                    instance.get_real(
                        record_vrs,
                        &mut recording.values[k * width..(k + 1) * width],
                    )?;
                }
                recording.time.push(times[k]);
                if k + 1 < n {
                    instance.do_step(times[k], times[k + 1] - times[k])?;
                }
            }
            Ok(())
        })();
        let _ = instance.terminate();
        result.map(|()| recording)
    }
}

fn check_times(times: &[f64]) -> Result<(), Error> {
    if times.len() < 2 {
        return Err(Error::Settings(format!(
            "a replay needs at least two times; {} given",
            times.len()
        )));
    }
    if let Some(k) = times.iter().position(|t| !t.is_finite()) {
        return Err(Error::Settings(format!(
            "time {k}: {} is not a finite number",
            crate::short(times[k])
        )));
    }
    if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
        return Err(Error::Settings(format!(
            "times must increase: time {} = {} follows {}",
            k + 1,
            crate::short(times[k + 1]),
            crate::short(times[k])
        )));
    }
    Ok(())
}
