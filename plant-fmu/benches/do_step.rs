//! Baseline figures for the plant: the right-hand side, and one fmi2DoStep
//! (the exported function, from `fmi2_export::c_api` through `test_kit`) at 1 ms and 10 ms
//! communication steps.
//! `cargo bench -p plant-fmu` prints them (median of repeated runs).

use std::hint::black_box;
use std::time::Instant;

use pendulum::{Params, State};
use rotary_inverted_pendulum::{INFO, Plant, Var};
use test_kit::{Api, Slave, ok};

fn median(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

fn bench_rhs() {
    let p = Params::PAPER;
    let n = 1_000_000;
    let runs: Vec<f64> = (0..7)
        .map(|_| {
            let mut x = State::new(0.1, 0.2, 0.3, 0.4);
            let start = Instant::now();
            for _ in 0..n {
                let f = p.derivatives(black_box(&x), black_box(0.5));
                x[1] += 1e-15 * f[3];
            }
            black_box(x);
            start.elapsed().as_secs_f64() / n as f64
        })
        .collect();
    println!(
        "right-hand side (derivatives): {:8.1} ns per evaluation",
        median(runs) * 1e9
    );
}

/// Simulates `stop` seconds of the fall from theta2 = 0.1 in steps of `h`;
/// returns the wall time per fmi2DoStep (with one fmi2GetReal, as a master's).
fn time_do_step(h: f64, stop: f64) -> f64 {
    let api = Api::of::<Plant>();
    let mut plant = Slave::initialized(&api, "bench", &INFO.guid());
    let steps = (stop / h).round() as usize;
    let vr = [Var::theta2 as u32];
    let mut theta2 = [0.0];
    let start = Instant::now();
    for k in 0..steps {
        ok(plant.try_do_step(k as f64 * h, h), "fmi2DoStep");
        ok(plant.try_get_real(&vr, &mut theta2), "fmi2GetReal");
    }
    let per_step = start.elapsed().as_secs_f64() / steps as f64;
    black_box(theta2);
    per_step
}

fn main() {
    bench_rhs();
    for h in [1e-3, 1e-2] {
        let runs: Vec<f64> = (0..5).map(|_| time_do_step(h, 10.0)).collect();
        let per_step = median(runs);
        println!(
            "fmi2DoStep, h = {:>5} ms (default tolerance): {:8.2} us per step, {:7.2} ms per 10 s simulated",
            h * 1e3,
            per_step * 1e6,
            per_step * 10.0 / h * 1e3
        );
    }
}
