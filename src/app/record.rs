//! Error against the reference over time, one curve per run in this session: what the
//! log-log relMSE plot draws. The records are the `converge` module's own ([`Curve`] of
//! [`Checkpoint`]s, with its log-spaced schedule and its slope fit), so the viewer's plot and
//! `bidirlab converge` measure the same thing the same way.

pub use crate::converge::Checkpoint;
use crate::converge::{next_due, Curve};

/// Checkpoints per decade of render time (the schedule of `converge::next_due`)…
pub const PER_DECADE: usize = 16;
/// …but no closer than this in seconds, so the first second is not all checkpoints.
pub const MIN_SPACING: f64 = 0.2;

/// Whether a run whose last checkpoint was at `last` seconds is due one at `elapsed`.
pub fn is_due(last: Option<f64>, elapsed: f64) -> bool {
    match last {
        None => elapsed > 0.0,
        Some(t) => elapsed >= next_due(t, PER_DECADE).max(t + MIN_SPACING),
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// Which render this is: the app's run counter, one per session restart.
    pub id: u64,
    /// The curve; its label is "mis max_depth=8": integrator and the parameters that differ
    /// from the defaults.
    pub curve: Curve,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunLog {
    pub runs: Vec<Run>,
}

impl RunLog {
    /// Whether run `id` is due a checkpoint at `elapsed` seconds.
    pub fn due(&self, id: u64, elapsed: f64) -> bool {
        is_due(self.latest(id).map(|c| c.elapsed), elapsed)
    }

    pub fn add(&mut self, id: u64, label: &str, point: Checkpoint) {
        if let Some(run) = self.runs.iter_mut().find(|r| r.id == id) {
            // A checkpoint taken just before a restart may arrive late; keep time increasing.
            if run.curve.last().is_none_or(|l| point.elapsed > l.elapsed) {
                run.curve.push(point);
            }
        } else {
            let mut curve = Curve::new(label);
            curve.push(point);
            self.runs.push(Run { id, curve });
        }
    }

    pub fn latest(&self, id: u64) -> Option<&Checkpoint> {
        self.runs
            .iter()
            .find(|r| r.id == id)
            .and_then(|r| r.curve.last())
    }

    pub fn clear(&mut self) {
        self.runs.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(elapsed: f64) -> Checkpoint {
        Checkpoint {
            elapsed,
            spp: 1,
            rel_mse: 1.0 / elapsed,
            ..Default::default()
        }
    }

    #[test]
    fn checkpoints_are_log_spaced_per_run() {
        let mut log = RunLog::default();
        assert!(log.due(1, 0.1));
        log.add(1, "mis", at(0.1));
        assert!(!log.due(1, 0.2));
        assert!(log.due(1, 0.31));
        log.add(1, "mis", at(10.0));
        let next = next_due(10.0, PER_DECADE);
        assert!(!log.due(1, next * 0.99) && log.due(1, next));
        log.add(1, "mis", at(5.0));
        assert_eq!(
            log.runs[0].curve.checkpoints.len(),
            2,
            "late, out-of-order points are dropped"
        );
        assert!(log.due(2, 0.5));
        // The converge module's fit runs on the viewer's records: relMSE ∝ 1/t has slope −1.
        let slope = log.runs[0].curve.fit().unwrap().slope;
        assert!((slope + 1.0).abs() < 1e-9, "{slope}");
    }
}
