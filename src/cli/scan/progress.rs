//! `scan`'s progress while its replicas run. On a terminal: one bar redrawn in place with the
//! replicas done of the total, the time elapsed and an ETA, finished (cleared) before the report
//! is printed so that nothing erases the report. In a pipe or a log (or with `CI` set): one plain
//! line per finished replica, no escape codes.
//!
//! The ETA weighs each replica by its N: at a fixed cpp a replica costs about N/2·cpp collisions,
//! so a scan's large boxes take most of its time, and replicas done over replicas total would
//! promise too early an end while the small sizes finish first. ETA = elapsed · (N left / N done).

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::scan::grid::WorkItem;

/// The bar's resolution: its length in steps of the scan's work.
const BAR_STEPS: u64 = 1000;

/// The progress of one call of `run_items` (a grid, or one round of a bisection).
pub struct ScanProgress {
    bar: Option<indicatif::ProgressBar>,
    start: Instant,
    total: usize,
    total_weight: f64,
    /// (replicas done, their summed weight).
    done: Mutex<(usize, f64)>,
    weight: Box<dyn Fn(&WorkItem) -> f64 + Send + Sync>,
    /// The bisection round this call runs (`None`: a grid). A bisection's later sizes follow
    /// from this round's verdicts, so its ETA is the round's, and the line says so.
    round: Option<usize>,
}

impl ScanProgress {
    /// Progress over `todo`, each item weighted by `weight` (its N); a bar when stderr is a
    /// terminal and `CI` is unset.
    pub fn new(
        todo: &[WorkItem],
        weight: impl Fn(&WorkItem) -> f64 + Send + Sync + 'static,
    ) -> Self {
        let interactive = std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
        Self::with_terminal(todo, weight, interactive)
    }

    /// [`ScanProgress::new`] with the terminal test given (`false`: plain lines).
    pub fn with_terminal(
        todo: &[WorkItem],
        weight: impl Fn(&WorkItem) -> f64 + Send + Sync + 'static,
        terminal: bool,
    ) -> Self {
        let total_weight = todo.iter().map(&weight).sum();
        let bar = (terminal && !todo.is_empty()).then(|| {
            // The bar fills with the work done (the replicas weighed by N), as the ETA does.
            let bar = indicatif::ProgressBar::new(BAR_STEPS);
            // `wide_msg` truncates the message to the terminal's width: a line that wraps would
            // make the redraws and the final clear erase the line above it.
            if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:30} {wide_msg}") {
                bar.set_style(style);
            }
            bar.set_message(format!("scan: 0/{} replicas", todo.len()));
            bar.enable_steady_tick(Duration::from_millis(500));
            bar
        });
        Self {
            bar,
            start: Instant::now(),
            total: todo.len(),
            total_weight,
            done: Mutex::new((0, 0.0)),
            weight: Box::new(weight),
            round: None,
        }
    }

    /// The progress of bisection round `round`: the ETA is the round's.
    pub fn in_round(mut self, round: usize) -> Self {
        self.round = Some(round);
        self
    }

    /// Called by `run_items` after each replica's line is written.
    pub fn replica_done(&self, item: &WorkItem) {
        let (done, done_weight) = {
            let mut d = self.done.lock().unwrap_or_else(|p| p.into_inner());
            d.0 += 1;
            d.1 += (self.weight)(item);
            *d
        };
        let elapsed = self.start.elapsed().as_secs_f64();
        let left = eta_s(elapsed, done_weight, self.total_weight);
        let (counts, scope) = match self.round {
            Some(r) => (
                format!("scan round {r}: {done}/{} replicas", self.total),
                " in this round",
            ),
            None => (format!("scan: {done}/{} replicas", self.total), ""),
        };
        match &self.bar {
            Some(bar) => {
                let fraction = done_weight / self.total_weight.max(f64::MIN_POSITIVE);
                bar.set_position((fraction.min(1.0) * BAR_STEPS as f64).round() as u64);
                bar.set_message(format!(
                    "{counts}, {} elapsed, ETA {}{scope}",
                    duration_words(elapsed),
                    duration_words(left)
                ));
            }
            None => eprintln!(
                "{counts} (e = {}, phi = {}, L/d = {}, replica {}), {} elapsed, about {} left{scope}",
                item.e,
                item.phi,
                item.l_over_d,
                item.replica,
                duration_words(elapsed),
                duration_words(left)
            ),
        }
    }

    /// Clear the bar (before the report is printed, so that no redraw lands on it).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl Drop for ScanProgress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// Seconds left when `done` of `total` work took `elapsed` seconds (0 before anything is done
/// or when nothing is left).
pub fn eta_s(elapsed: f64, done: f64, total: f64) -> f64 {
    if done <= 0.0 || total <= done {
        return 0.0;
    }
    elapsed * (total - done) / done
}

/// `42 s`, `3 min 05 s`, `2 h 07 min`.
pub fn duration_words(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eta_weighs_the_work_left_by_the_work_done() {
        // 10 s for a quarter of the work: 30 s left.
        assert_eq!(eta_s(10.0, 1000.0, 4000.0), 30.0);
        assert_eq!(eta_s(10.0, 0.0, 4000.0), 0.0);
        assert_eq!(eta_s(10.0, 4000.0, 4000.0), 0.0);
        assert_eq!(duration_words(42.4), "42 s");
        assert_eq!(duration_words(185.0), "3 min 05 s");
        assert_eq!(duration_words(7620.0), "2 h 07 min");
    }

    #[test]
    fn a_large_replica_done_first_leaves_less_time_than_a_small_one() {
        // Two sizes, N = 1000 and 8000: after the small one the large one is 8 times its work
        // left; after the large one, an eighth.
        let item = |l_over_d: f64| WorkItem {
            e: 0.5,
            phi: 0.1,
            l_over_d,
            replica: 0,
            seed: 1,
        };
        let todo = [item(10.0), item(20.0)];
        let weight = |w: &WorkItem| w.l_over_d.powi(3);
        let p = ScanProgress::with_terminal(&todo, weight, false);
        p.replica_done(&todo[0]);
        let d = *p.done.lock().unwrap();
        assert_eq!(d, (1, 1000.0));
        assert_eq!(eta_s(1.0, d.1, p.total_weight), 8.0);
        assert_eq!(p.round, None);
        assert_eq!(
            ScanProgress::with_terminal(&todo, weight, false)
                .in_round(3)
                .round,
            Some(3)
        );
    }
}
