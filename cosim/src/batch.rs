//! Many runs of one system on several threads, each run on fresh instances
//! made by the thread that runs it (an FMI instance never changes thread),
//! and their metrics computed where they ran.

use std::sync::atomic::{AtomicUsize, Ordering as AtomicOrdering};

use crate::metrics::{self, Signals};
use crate::system::{Failure, Run, RunSettings, System};

/// The runs of `settings`, in their order, on `threads` threads (each takes
/// the next run when it is done with one, so uneven runs share the load).
/// A run gives the same bits on any thread and with any number of them.
pub fn run_all(
    system: &System,
    settings: &[RunSettings],
    threads: usize,
) -> Vec<Result<Run, Failure>> {
    run_each(system, settings, threads, |outcome, _| outcome)
}

/// [`run_all`] with each outcome passed through `then` on the thread that
/// ran it, as soon as the run ends: what a caller keeps of a run (its
/// metrics, say) is computed on every thread, and a recording it does not
/// keep is freed at once instead of waiting for the whole batch.
pub fn run_each<T: Send>(
    system: &System,
    settings: &[RunSettings],
    threads: usize,
    then: impl Fn(Result<Run, Failure>, &RunSettings) -> T + Sync,
) -> Vec<T> {
    let threads = threads.clamp(1, settings.len().max(1));
    if threads == 1 {
        return settings.iter().map(|s| then(system.run(s), s)).collect();
    }
    let next = AtomicUsize::new(0);
    let mut done: Vec<(usize, T)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, AtomicOrdering::Relaxed);
                        let Some(s) = settings.get(i) else { break };
                        mine.push((i, then(system.run(s), s)));
                    }
                    mine
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_default())
            .collect()
    });
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

/// The columns the metrics read at every point (`rip.metrics.NEEDS`, less
/// [`AT_END`]).
pub const SIGNALS: [&str; 5] = [
    "plant.theta1",
    "plant.theta2",
    "plant.omega1",
    "plant.omega2",
    "controller.u",
];

/// What the metrics read of the run's end only: read after the last step
/// ([`RunSettings::at_end`]), or the last row of its recording.
pub const AT_END: [&str; 2] = ["controller.effort", "controller.cost"];

/// The metrics of a run ([`metrics::KEYS`]) from its recording of
/// [`SIGNALS`] and its values of [`AT_END`]; the arm set-point is
/// `controller.theta1_ref` as the settings step or set it.
pub fn metrics_of(run: &Run, settings: &RunSettings) -> Result<[f64; 18], String> {
    let recording = &run.recording;
    if recording.rows() == 0 {
        return Err("the run recorded no point".into());
    }
    let columns: Vec<Vec<f64>> = SIGNALS
        .iter()
        .map(|name| {
            recording
                .column(name)
                .ok_or_else(|| format!("the metrics need {name}, which the run did not record"))
        })
        .collect::<Result<_, _>>()?;
    let [effort, cost] = AT_END.map(|name| {
        run.at_end
            .iter()
            .find(|(read, _)| read == name)
            .and_then(|(_, value)| value.as_f64())
            .or_else(|| recording.last(name))
            .ok_or_else(|| {
                format!(
                    "the metrics need {name}, which the run neither recorded nor read at the end"
                )
            })
    });
    let (effort, cost) = (effort?, cost?);
    let reference = "controller.theta1_ref";
    let initial = settings
        .parameters
        .iter()
        .rev()
        .find(|p| format!("{}.{}", p.component, p.variable) == reference)
        .and_then(|p| p.value.as_f64())
        .unwrap_or(0.0);
    let set_point: Option<Vec<f64>> = match settings
        .step_inputs
        .iter()
        .find(|s| s.variable == reference)
    {
        Some(step) => Some(
            recording
                .time
                .iter()
                .map(|&t| step.value_at(t, settings.step))
                .collect(),
        ),
        None if initial != 0.0 => Some(vec![initial; recording.rows()]),
        None => None,
    };
    Ok(metrics::compute(&Signals {
        time: &recording.time,
        theta1: &columns[0],
        theta2: &columns[1],
        omega1: &columns[2],
        omega2: &columns[3],
        u: &columns[4],
        effort,
        cost,
        set_point: set_point.as_deref(),
    }))
}
