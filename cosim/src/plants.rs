//! Many independent instances of one FMU stepped in lockstep: the engine
//! under a vector environment (`rip.gym`) or any batch of plants that a
//! caller drives itself, one input vector per action.
//!
//! The instances are spread over worker threads, each of which creates and
//! owns its instances (an FMI instance is never shared between threads), so
//! one [`Plants::step`] steps every instance on every core. An action holds
//! the inputs for `steps_per_action` communication steps of `step` seconds;
//! the observation is the named outputs read after the last one.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::Error;
use crate::fmu::{Fmu, Instance};
use crate::model_description::{Causality, VarType};

/// What the instances exchange with the caller.
#[derive(Clone, Debug)]
pub struct PlantsSpec {
    /// Real inputs set from each action, in the order of an action's values.
    pub inputs: Vec<String>,
    /// Real outputs read after each action, in the order of an observation.
    pub observe: Vec<String>,
    /// Parameters set at each reset (Real, Integer or Boolean), in the order
    /// of a reset's values.
    pub parameters: Vec<String>,
    /// The communication step (s).
    pub step: f64,
    pub steps_per_action: usize,
    /// Worker threads (at least 1, at most the number of instances).
    pub threads: usize,
}

#[derive(Clone, Copy, Debug)]
enum Slot {
    Real(u32),
    Integer(u32),
    Boolean(u32),
}

/// The spec resolved against the model description, shared by the workers.
#[derive(Debug)]
struct Resolved {
    inputs: Vec<u32>,
    observe: Vec<u32>,
    /// (name, where it goes).
    parameters: Vec<(String, Slot)>,
    step: f64,
    steps_per_action: usize,
}

/// Parameter values for some of a worker's instances: (index within the
/// worker, one value per parameter).
type Rows = Vec<(usize, Vec<f64>)>;

enum Job {
    /// (instance index within the worker, parameter values).
    Reset(Rows),
    /// The inputs of every instance of the worker, instance after instance,
    /// and the instances (in increasing order) that start afresh with these
    /// parameter values instead of stepping.
    Step(Vec<f64>, Rows),
}

/// A worker's answer: the observations of the instances the job concerned
/// (in the job's order) and the FMUs' log messages, or the first failure.
type Reply = Result<(Vec<f64>, Vec<String>), Error>;

struct Worker {
    first: usize,
    count: usize,
    /// None once closed, which ends the worker's loop.
    jobs: Option<Sender<Job>>,
    replies: Receiver<Reply>,
    thread: Option<JoinHandle<()>>,
}

pub struct Plants {
    count: usize,
    spec: PlantsSpec,
    resolved: Arc<Resolved>,
    workers: Vec<Worker>,
}

impl std::fmt::Debug for Plants {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Plants")
            .field("count", &self.count)
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

fn settings(reason: impl Into<String>) -> Error {
    Error::Settings(reason.into())
}

fn resolve(fmu: &Fmu, spec: &PlantsSpec) -> Result<Resolved, Error> {
    let md = &fmu.model_description;
    let real = |name: &str, causality: Causality, role: &str| -> Result<u32, Error> {
        match md.variable(name) {
            Some(v) if v.var_type == VarType::Real && v.causality == causality => {
                Ok(v.value_reference)
            }
            Some(v) => Err(settings(format!(
                "{role} {name}: must be a Real {causality}, it is a {} {}",
                v.var_type, v.causality
            ))),
            None => Err(settings(format!(
                "{role} {name}: {} has no such variable",
                fmu.file
            ))),
        }
    };
    let inputs = spec
        .inputs
        .iter()
        .map(|n| real(n, Causality::Input, "input"))
        .collect::<Result<_, _>>()?;
    let observe = spec
        .observe
        .iter()
        .map(|n| real(n, Causality::Output, "observed output"))
        .collect::<Result<_, _>>()?;
    let parameters = spec
        .parameters
        .iter()
        .map(|name| match md.variable(name) {
            Some(v) if v.causality == Causality::Parameter => match v.var_type {
                VarType::Real => Ok((name.clone(), Slot::Real(v.value_reference))),
                VarType::Integer => Ok((name.clone(), Slot::Integer(v.value_reference))),
                VarType::Boolean => Ok((name.clone(), Slot::Boolean(v.value_reference))),
                other => Err(settings(format!(
                    "parameter {name}: a {other} cannot be set from a number"
                ))),
            },
            Some(v) => Err(settings(format!(
                "parameter {name}: it is a {}, not a parameter",
                v.causality
            ))),
            None => Err(settings(format!(
                "parameter {name}: {} has no such variable",
                fmu.file
            ))),
        })
        .collect::<Result<_, _>>()?;
    if !(spec.step.is_finite() && spec.step > 0.0) {
        return Err(settings(format!(
            "step {}: must be a positive number of seconds",
            crate::short(spec.step)
        )));
    }
    if spec.steps_per_action == 0 {
        return Err(settings("steps_per_action 0: must be at least 1"));
    }
    Ok(Resolved {
        inputs,
        observe,
        parameters,
        step: spec.step,
        steps_per_action: spec.steps_per_action,
    })
}

impl Plants {
    /// `count` instances of `fmu`, none of them initialized until its first
    /// [`Plants::reset`].
    pub fn new(fmu: Arc<Fmu>, count: usize, spec: PlantsSpec) -> Result<Plants, Error> {
        crate::log::install();
        if count == 0 {
            return Err(settings("count 0: at least one instance is needed"));
        }
        if spec.threads == 0 {
            return Err(settings("threads 0: at least one thread is needed"));
        }
        let resolved = Arc::new(resolve(&fmu, &spec)?);
        let threads = spec.threads.min(count);
        let workers = (0..threads)
            .map(|w| {
                let first = w * count / threads;
                let last = (w + 1) * count / threads;
                let (jobs, job_queue) = channel();
                let (reply_to, replies) = channel();
                let (fmu, resolved) = (fmu.clone(), resolved.clone());
                let thread = std::thread::spawn(move || {
                    work(&fmu, &resolved, first, last - first, job_queue, reply_to)
                });
                Worker {
                    first,
                    count: last - first,
                    jobs: Some(jobs),
                    replies,
                    thread: Some(thread),
                }
            })
            .collect();
        Ok(Plants {
            count,
            spec,
            resolved,
            workers,
        })
    }

    pub fn count(&self) -> usize {
        self.count
    }

    /// Start the instances `indices` afresh at t = 0 with the parameters
    /// `values` (one row of `spec.parameters.len()` per index); returns
    /// their observations (one row per index) and the FMUs' log messages.
    pub fn reset(
        &self,
        indices: &[usize],
        values: &[f64],
    ) -> Result<(Vec<f64>, Vec<String>), Error> {
        let per_worker = self.rows_by_worker("reset", indices, values)?;
        let busy: Vec<(usize, Vec<usize>)> = per_worker
            .iter()
            .enumerate()
            .filter(|(_, rows)| !rows.is_empty())
            .map(|(w, rows)| {
                (
                    w,
                    rows.iter()
                        .map(|(i, _)| i + self.workers[w].first)
                        .collect(),
                )
            })
            .collect();
        for (w, rows) in per_worker.into_iter().enumerate() {
            if !rows.is_empty() {
                self.send(w, Job::Reset(rows))?;
            }
        }
        // Gather the answers back into the order of `indices`.
        let n_obs = self.spec.observe.len();
        let mut observations = vec![0.0; indices.len() * n_obs];
        let mut log = Vec::new();
        let mut failure = None;
        for (w, done) in busy {
            match self.receive(w) {
                Ok((obs, messages)) => {
                    for (k, i) in done.iter().enumerate() {
                        let row = indices.iter().position(|j| j == i).unwrap_or(0);
                        observations[row * n_obs..(row + 1) * n_obs]
                            .copy_from_slice(&obs[k * n_obs..(k + 1) * n_obs]);
                    }
                    log.extend(messages);
                }
                Err(e) => failure = failure.or(Some(e)),
            }
        }
        match failure {
            Some(e) => Err(e),
            None => Ok((observations, log)),
        }
    }

    /// One action of every instance: `inputs` holds `spec.inputs.len()`
    /// values per instance, instance after instance; the observations come
    /// back in the same layout, with the FMUs' log messages.
    pub fn step(&self, inputs: &[f64]) -> Result<(Vec<f64>, Vec<String>), Error> {
        self.step_restarting(inputs, &[], &[])
    }

    /// One action of every instance, as [`Plants::step`], except that the
    /// instances `restarts` start afresh with `values` (as [`Plants::reset`])
    /// instead of stepping: their inputs are ignored and their observation is
    /// a reset's. One round trip to the workers for both, which is what an
    /// autoresetting vector environment needs.
    pub fn step_restarting(
        &self,
        inputs: &[f64],
        restarts: &[usize],
        values: &[f64],
    ) -> Result<(Vec<f64>, Vec<String>), Error> {
        let n_in = self.spec.inputs.len();
        if inputs.len() != self.count * n_in {
            return Err(settings(format!(
                "step: {} input values for {} instances of {n_in} inputs",
                inputs.len(),
                self.count
            )));
        }
        if let Some(k) = inputs.iter().position(|x| !x.is_finite()) {
            return Err(settings(format!(
                "step: input {} of instance {} is {}",
                self.spec.inputs[k % n_in.max(1)],
                k / n_in.max(1),
                inputs[k]
            )));
        }
        let per_worker = self.rows_by_worker("step", restarts, values)?;
        for (w, mut rows) in per_worker.into_iter().enumerate() {
            let range = self.workers[w].first * n_in
                ..(self.workers[w].first + self.workers[w].count) * n_in;
            rows.sort_by_key(|&(k, _)| k);
            self.send(w, Job::Step(inputs[range].to_vec(), rows))?;
        }
        let mut observations = Vec::with_capacity(self.count * self.spec.observe.len());
        let mut log = Vec::new();
        let mut failure = None;
        for w in 0..self.workers.len() {
            match self.receive(w) {
                Ok((obs, messages)) => {
                    observations.extend(obs);
                    log.extend(messages);
                }
                Err(e) => failure = failure.or(Some(e)),
            }
        }
        match failure {
            Some(e) => Err(e),
            None => Ok((observations, log)),
        }
    }

    /// The rows of `values` (one of `spec.parameters.len()` per index) for
    /// the instances `indices`, checked and handed to the worker that owns
    /// each, as (index within the worker, values) in the order of `indices`.
    fn rows_by_worker(
        &self,
        call: &str,
        indices: &[usize],
        values: &[f64],
    ) -> Result<Vec<Rows>, Error> {
        let width = self.spec.parameters.len();
        if values.len() != indices.len() * width {
            return Err(settings(format!(
                "{call}: {} values for {} instances of {width} parameters",
                values.len(),
                indices.len()
            )));
        }
        let mut per_worker: Vec<Rows> = vec![Vec::new(); self.workers.len()];
        for (row, &i) in indices.iter().enumerate() {
            let Some(w) = self
                .workers
                .iter()
                .position(|w| (w.first..w.first + w.count).contains(&i))
            else {
                return Err(settings(format!(
                    "{call}: instance {i} does not exist (there are {})",
                    self.count
                )));
            };
            if indices[..row].contains(&i) {
                return Err(settings(format!("{call}: instance {i} given twice")));
            }
            let row_values = values[row * width..(row + 1) * width].to_vec();
            check_values(&self.resolved.parameters, i, &row_values)?;
            per_worker[w].push((i - self.workers[w].first, row_values));
        }
        Ok(per_worker)
    }

    fn send(&self, w: usize, job: Job) -> Result<(), Error> {
        self.workers[w]
            .jobs
            .as_ref()
            .and_then(|jobs| jobs.send(job).ok())
            .ok_or_else(|| settings(format!("worker thread {w} has stopped")))
    }

    fn receive(&self, w: usize) -> Reply {
        let worker = &self.workers[w];
        // A worker with many instances takes longer than a wake-up: the caller sleeps
        // instead of polling a core the workers need.
        let reply = if worker.count > POLLED_BATCH {
            worker.replies.recv().ok()
        } else {
            next(&worker.replies)
        };
        reply.ok_or_else(|| settings(format!("worker thread {w} has stopped")))?
    }
}

impl Drop for Plants {
    fn drop(&mut self) {
        for w in &mut self.workers {
            w.jobs = None; // the worker's loop ends and frees its instances
            if let Some(thread) = w.thread.take() {
                let _ = thread.join();
            }
        }
    }
}

/// How long a thread polls its queue before it sleeps on it: a thread wakes
/// from sleep in some tens of microseconds, longer than a whole action of a
/// few instances, and the next job usually comes within this time.
const POLL: Duration = Duration::from_micros(100);

/// Up to this many instances per worker, the caller polls for the answer.
const POLLED_BATCH: usize = 8;

/// The next message of a queue (None once it is closed): polled for
/// [`POLL`], yielding the core between polls (the caller and the workers
/// may outnumber the cores), then waited for.
fn next<T>(queue: &Receiver<T>) -> Option<T> {
    let start = Instant::now();
    loop {
        match queue.try_recv() {
            Ok(message) => return Some(message),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) if start.elapsed() < POLL => std::thread::yield_now(),
            Err(TryRecvError::Empty) => return queue.recv().ok(),
        }
    }
}

/// A reset's values checked before any worker sees them: Integer and
/// Boolean parameters exactly representable, no NaN (the FMU refuses what it
/// does not accept, with its own message).
fn check_values(
    parameters: &[(String, Slot)],
    instance: usize,
    values: &[f64],
) -> Result<(), Error> {
    for ((name, slot), &x) in parameters.iter().zip(values) {
        let reason = match slot {
            _ if x.is_nan() => "is NaN",
            Slot::Integer(_)
                if !(x.fract() == 0.0
                    && (f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&x)) =>
            {
                "must be a whole number in the range of a 32-bit integer"
            }
            Slot::Boolean(_) if x != 0.0 && x != 1.0 => "must be 0 or 1 (a Boolean)",
            _ => continue,
        };
        return Err(settings(format!(
            "reset of instance {instance}: parameter {name} = {}: {reason}",
            crate::short(x)
        )));
    }
    Ok(())
}

struct Running {
    instance: Instance,
    time: f64,
}

/// A worker's loop: it owns instances first..first + count.
fn work(
    fmu: &Fmu,
    spec: &Resolved,
    first: usize,
    count: usize,
    jobs: Receiver<Job>,
    replies: Sender<Reply>,
) {
    let mut instances: Vec<Option<Running>> = (0..count).map(|_| None).collect();
    let names: Vec<String> = (first..first + count)
        .map(|i| format!("plant[{i}]"))
        .collect();
    let mut observation = vec![0.0; spec.observe.len()];
    // With many instances a wake-up is small beside the work: sleep between jobs
    // instead of polling a core the caller needs.
    let wait = |jobs: &Receiver<Job>| {
        if count > POLLED_BATCH {
            jobs.recv().ok()
        } else {
            next(jobs)
        }
    };
    while let Some(job) = wait(&jobs) {
        let _ = crate::log::take();
        let mut out = Vec::new();
        let result = match job {
            Job::Reset(rows) => rows.iter().try_for_each(|(k, values)| {
                let slot = &mut instances[*k];
                restart(fmu, spec, &names[*k], slot, values, &mut observation)?;
                out.extend_from_slice(&observation);
                Ok(())
            }),
            Job::Step(inputs, restarts) => {
                let n_in = spec.inputs.len();
                let mut restarts = restarts.iter().peekable();
                (0..count).try_for_each(|k| {
                    if let Some((_, values)) = restarts.next_if(|(r, _)| *r == k) {
                        let slot = &mut instances[k];
                        restart(fmu, spec, &names[k], slot, values, &mut observation)?;
                        out.extend_from_slice(&observation);
                        return Ok(());
                    }
                    let Some(running) = instances[k].as_mut() else {
                        return Err(settings(format!(
                            "step: instance {} has not been reset",
                            first + k
                        )));
                    };
                    running
                        .instance
                        .set_real(&spec.inputs, &inputs[k * n_in..(k + 1) * n_in])?;
                    for _ in 0..spec.steps_per_action {
                        running.instance.do_step(running.time, spec.step)?;
                        running.time += spec.step;
                    }
                    running.instance.get_real(&spec.observe, &mut observation)?;
                    out.extend_from_slice(&observation);
                    Ok(())
                })
            }
        };
        let log = crate::log::take().iter().map(|m| m.to_string()).collect();
        if replies.send(result.map(|()| (out, log))).is_err() {
            break;
        }
    }
}

/// The instance in `slot` starts afresh with `values` ([`start`]); its
/// observation is read into `observation`.
fn restart(
    fmu: &Fmu,
    spec: &Resolved,
    name: &str,
    slot: &mut Option<Running>,
    values: &[f64],
    observation: &mut [f64],
) -> Result<(), Error> {
    let previous = slot.take().map(|r| r.instance);
    let running = slot.insert(start(fmu, spec, name, previous, values)?);
    running.instance.get_real(&spec.observe, observation)
}

/// An episode from t = 0: the previous instance reset (fmi2Reset costs a
/// small part of fmi2Instantiate, which loads the binary's functions again),
/// or a new one where there is none or its reset fails.
fn start(
    fmu: &Fmu,
    spec: &Resolved,
    name: &str,
    previous: Option<Instance>,
    values: &[f64],
) -> Result<Running, Error> {
    let reused = previous.and_then(|mut instance| instance.reset().ok().map(|()| instance));
    let mut instance = match reused {
        Some(instance) => instance,
        None => fmu.instantiate(name)?,
    };
    instance.setup_experiment(0.0)?;
    for ((_, slot), &x) in spec.parameters.iter().zip(values) {
        // whole and in range: check_values has seen them
        match *slot {
            Slot::Real(vr) => instance.set_real(&[vr], &[x])?,
            Slot::Integer(vr) => instance.set_integer(&[vr], &[x as i32])?,
            Slot::Boolean(vr) => instance.set_boolean(&[vr], &[i32::from(x != 0.0)])?,
        }
    }
    instance.enter_initialization_mode()?;
    instance.exit_initialization_mode()?;
    Ok(Running {
        instance,
        time: 0.0,
    })
}
