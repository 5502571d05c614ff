//! The learning-rate schedule: PyTorch's `OneCycleLR` with `anneal_strategy="linear"`,
//! `three_phase=False`, `cycle_momentum=False` (lear-reference.md §10), in closed form.
//!
//! Why not burn's `SequentialLrScheduler` of two `Linear` pieces: its milestone is an integer
//! step, while PyTorch's warm-up ends at the *fractional* step `pct_start·T − 1`; the two agree
//! only when `pct_start·T` is an integer (the test below checks that they do there). The closed
//! form also needs no state: the learning rate of step `s` is a function of `s`, so a resumed
//! run cannot get it wrong.

use crate::config::OptimizerConfig;

/// OneCycle over `total_steps` steps (T), peaking at `max_lr` (§10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneCycle {
    /// Peak learning rate.
    pub max_lr: f64,
    /// T: the schedule's length in steps.
    pub total_steps: usize,
    /// Warm-up fraction.
    pub pct_start: f64,
    /// First rate = max_lr / div_factor.
    pub div_factor: f64,
    /// Last rate = first / final_div_factor.
    pub final_div_factor: f64,
}

impl OneCycle {
    /// The run's schedule: T = steps + `extra_schedule_steps`.
    pub fn new(optimizer: &OptimizerConfig, steps: usize) -> Self {
        OneCycle {
            max_lr: optimizer.lr,
            total_steps: steps + optimizer.extra_schedule_steps,
            pct_start: optimizer.pct_start,
            div_factor: optimizer.div_factor,
            final_div_factor: optimizer.final_div_factor,
        }
    }

    /// The learning rate of step `step` (0-based: step 0 runs at `max_lr / div_factor`).
    ///
    /// Warm-up: linear from `max_lr/div` at step 0 to `max_lr` at step e₁ = pct·T − 1 (a real
    /// number); then linear to `max_lr/div/final_div` at step T − 1; beyond, the line goes on,
    /// as PyTorch's would (it raises instead).
    pub fn lr(&self, step: usize) -> f64 {
        let initial = self.max_lr / self.div_factor;
        let min = initial / self.final_div_factor;
        let end_warmup = self.pct_start * self.total_steps as f64 - 1.0;
        let end = self.total_steps as f64 - 1.0;
        let s = step as f64;
        if s <= end_warmup {
            initial + (self.max_lr - initial) * (s / end_warmup)
        } else {
            self.max_lr + (min - self.max_lr) * ((s - end_warmup) / (end - end_warmup))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::optim::lr_scheduler::LrSchedulerConfig;
    use burn::optim::lr_scheduler::linear::LinearLrSchedulerConfig;
    use burn::optim::lr_scheduler::sequential::SequentialLrSchedulerConfig;

    fn official(total_steps: usize) -> OneCycle {
        OneCycle::new(&OptimizerConfig::default(), total_steps - 100)
    }

    /// PyTorch `OneCycleLR(max_lr=4e-5, total_steps=T, pct_start=0.05, anneal_strategy="linear",
    /// cycle_momentum=False)`, T = 1100: the rates torch prints at steps 0, 10, 54, 55, 56, 600,
    /// 1099 are these values of its formula (phase end 54.0, min 1.6e-10).
    #[test]
    fn matches_the_onecycle_formula() {
        let s = official(1100);
        let initial = 4e-5 / 25.0;
        // PyTorch's (end − start)·pct + start cancels near the minimum: compare to 1e-12 · max_lr.
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * 4e-5;
        assert!(close(s.lr(0), initial));
        assert!(close(s.lr(10), initial + (4e-5 - initial) * 10.0 / 54.0));
        assert!(close(s.lr(54), 4e-5));
        let min = initial / 1e4;
        assert!(close(s.lr(55), 4e-5 + (min - 4e-5) * (1.0 / 1045.0)));
        assert!(close(s.lr(600), 4e-5 + (min - 4e-5) * (546.0 / 1045.0)));
        assert!(close(s.lr(1099), min));
        // The official run stops 100 steps short: its last rate is well above the minimum.
        assert!(s.lr(999) > 3e-6);
    }

    /// A fractional warm-up end (T = 110: e₁ = 4.5) falls between two steps.
    #[test]
    fn fractional_warmup_end() {
        let s = official(110);
        let initial = 4e-5 / 25.0;
        assert!((s.lr(4) - (initial + (4e-5 - initial) * 4.0 / 4.5)).abs() < 1e-15);
        assert!(s.lr(4) < 4e-5 && s.lr(5) < 4e-5 && s.lr(5) > s.lr(6));
    }

    /// Where pct·T is an integer, burn's two linear pieces give the same rates.
    #[test]
    fn equals_burns_sequential_linear_schedule_at_integer_warmup() {
        let s = official(1100); // e₁ = 54
        let initial = 4e-5 / 25.0;
        let linear = |from, to, iters| LrSchedulerConfig::Linear(LinearLrSchedulerConfig::new(from, to, iters));
        let mut burn_sched =
            SequentialLrSchedulerConfig::new(vec![linear(initial, 4e-5, 54), linear(4e-5, initial / 1e4, 1045)], vec![54]).init().unwrap();
        for step in 0..1100 {
            let b = burn_sched.step().base();
            assert!((b - s.lr(step)).abs() <= 1e-12 * 4e-5, "step {step}: burn {b}, ours {}", s.lr(step));
        }
    }
}
