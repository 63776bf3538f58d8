//! The time of an instance: the experiment's start plus the time elapsed since,
//! accumulated exactly, so that nothing a model computes depends on how large
//! the absolute time is.
//!
//! Summing communication steps onto an absolute time in `f64` rounds every sum
//! to the resolution of that time (1.2e-10 s at 1e6 s, 1.2e-7 s at 1e9 s): a
//! model integrating in absolute time would follow a trajectory that depends on
//! the start time. The models here are autonomous, so they integrate in the
//! elapsed time, and the [`Clock`] keeps that as an exact sum of the steps.

use serde::{Deserialize, Serialize};

/// Two times closer than this fraction of the step (plus a few ulps of the
/// times, see [`Clock::slack`]) are the same communication point.
pub const SAME_POINT: f64 = 1e-6;

/// `start + elapsed`, the elapsed time held as the unevaluated sum
/// `elapsed_hi + elapsed_lo` of two doubles (a double-double, about 106 bits),
/// with `elapsed_hi` the elapsed time rounded to the nearest double.
///
/// Adding a step is exact as long as the sum of the steps fits in 106 bits,
/// which holds for any number of steps of one size below 2^50: after `n` steps
/// of `h`, [`Clock::elapsed`] is `n * h` in `f64`, bit for bit (what a master
/// computing its time as `start + n * h` uses), whatever the start time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    start: f64,
    elapsed_hi: f64,
    elapsed_lo: f64,
}

/// `(s, e)` with `s = fl(a + b)` and `s + e = a + b` exactly (Knuth's TwoSum).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let b_virtual = s - a;
    let a_virtual = s - b_virtual;
    (s, (a - a_virtual) + (b - b_virtual))
}

impl Clock {
    /// The clock of an experiment starting at `start`, at its start.
    pub fn starting_at(start: f64) -> Clock {
        Clock {
            start,
            elapsed_hi: 0.0,
            elapsed_lo: 0.0,
        }
    }

    /// The experiment's start time.
    pub fn start(&self) -> f64 {
        self.start
    }

    /// The time since the start, rounded to the nearest double: the time the
    /// models integrate in.
    pub fn elapsed(&self) -> f64 {
        self.elapsed_hi
    }

    /// The absolute time `start + elapsed`, rounded once.
    pub fn now(&self) -> f64 {
        let (s, e) = two_sum(self.start, self.elapsed_hi);
        s + (e + self.elapsed_lo)
    }

    /// The clock after a step of `h`.
    pub fn after(&self, h: f64) -> Clock {
        let (s, e) = two_sum(self.elapsed_hi, h);
        let (elapsed_hi, elapsed_lo) = two_sum(s, e + self.elapsed_lo);
        Clock {
            start: self.start,
            elapsed_hi,
            elapsed_lo,
        }
    }

    /// The clock set to the absolute time `time` (Model Exchange: fmi2SetTime).
    pub fn at(&self, time: f64) -> Clock {
        let (elapsed_hi, elapsed_lo) = two_sum(time, -self.start);
        Clock {
            start: self.start,
            elapsed_hi,
            elapsed_lo,
        }
    }

    /// How far a master's communication point may be from the instance's time
    /// `reference` and still be the same point, for a step of `h`: a millionth
    /// of the step, plus the few ulps of the times that a master's own
    /// arithmetic (`t += h`, `t = start + n * h`) cannot avoid. Not a fraction
    /// of the absolute time: at 1e6 s that would be a whole step of 1 ms.
    pub fn slack(t: f64, reference: f64, h: f64) -> f64 {
        // EPSILON |t| is one to two ulps of t; a master's t = start + n h is within
        // 1.5 ulps of the instance's time.
        SAME_POINT * h + 2.0 * f64::EPSILON * t.abs().max(reference.abs())
    }

    /// Why the clock in an FMU state cannot be one a run produced, if it cannot.
    pub fn invalid(&self) -> Option<&'static str> {
        let normalized =
            two_sum(self.elapsed_hi, self.elapsed_lo) == (self.elapsed_hi, self.elapsed_lo);
        if !(self.start.is_finite() && self.elapsed_hi.is_finite() && self.elapsed_lo.is_finite()) {
            Some("a time that is not a finite number")
        } else if !normalized {
            Some("an elapsed time that is not normalized")
        } else if !self.now().is_finite() {
            Some("a time that is not a finite number")
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_step_accumulates_to_n_times_the_step_exactly() {
        for h in [1e-3, 1e-4, 0.1, 1.0 / 3.0, 2.5e-5, 7e-3] {
            let mut clock = Clock::starting_at(1e9);
            for n in 1..=200_000u32 {
                clock = clock.after(h);
                assert_eq!(clock.elapsed(), f64::from(n) * h, "h = {h}, n = {n}");
            }
        }
    }

    #[test]
    fn the_elapsed_time_does_not_depend_on_the_start() {
        let steps = [1e-3, 2e-3, 3e-4, 0.1, 1e-3, 5e-5];
        let run = |start: f64| {
            let mut clock = Clock::starting_at(start);
            let mut seen = Vec::new();
            for _ in 0..1000 {
                for h in steps {
                    clock = clock.after(h);
                    seen.push(clock.elapsed());
                }
            }
            seen
        };
        let at_zero = run(0.0);
        for start in [1e6, 1e9, 1e12, -3.5e7] {
            assert_eq!(run(start), at_zero, "start {start}");
        }
    }

    #[test]
    fn the_absolute_time_is_the_start_plus_the_exact_sum_rounded_once() {
        let mut clock = Clock::starting_at(1e9);
        let mut naive: f64 = 1e9;
        for _ in 0..10_000 {
            clock = clock.after(1e-3);
            naive += 1e-3;
        }
        // t += h at 1e9 adds 1e-3 rounded to 2^-23 s each time: 0.47 ms too much in 10 s.
        assert!((naive - (1e9 + 10.0)).abs() > 4e-4, "{naive}");
        assert_eq!(clock.now(), 1e9 + 10.0);
        assert_eq!(
            Clock::starting_at(0.0).after(0.1).after(0.2).now(),
            0.1 + 0.2
        );
    }

    #[test]
    fn set_to_a_time_and_the_slack() {
        let clock = Clock::starting_at(1e6).at(1e6 + 2.5);
        assert_eq!(clock.elapsed(), 2.5);
        assert_eq!(clock.now(), 1e6 + 2.5);
        // 0.9 ms off at 1e6 s with 1 ms steps is far beyond the slack; ulps are not
        let slack = Clock::slack(1e6 + 0.9e-3, 1e6, 1e-3);
        assert!(slack < 2e-9, "{slack}");
        let ulp_of_1e9 = 2f64.powi(-23);
        assert!(Clock::slack(1e9, 1e9, 1e-3) >= 2.0 * ulp_of_1e9);
        assert!(Clock::slack(1e12, 1e12, 1e-3) < 0.5e-3);
    }

    #[test]
    fn invalid_clocks_are_named() {
        assert_eq!(Clock::starting_at(5.0).after(1e-3).invalid(), None);
        let bad = |start, hi, lo| {
            Clock {
                start,
                elapsed_hi: hi,
                elapsed_lo: lo,
            }
            .invalid()
            .is_some()
        };
        assert!(bad(f64::NAN, 0.0, 0.0));
        assert!(bad(0.0, f64::INFINITY, 0.0));
        assert!(bad(0.0, 1.0, 0.5));
        assert!(bad(f64::MAX, f64::MAX, 0.0));
    }
}
