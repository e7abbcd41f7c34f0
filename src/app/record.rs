//! Error against the reference over time, one series per run in this session: what the
//! log-log relMSE plot draws. A small stand-in for the `converge` module's checkpoints (issue
//! 4): a [`Checkpoint`] holds what one of those would (time, spp, the metrics), so the plot can
//! switch to that module's records without changing shape.

use crate::metrics::ErrorMetrics;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checkpoint {
    /// Seconds of rendering (paused time excluded).
    pub elapsed: f64,
    pub spp: u64,
    pub metrics: ErrorMetrics,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// Which render this is: the app's run counter, one per session restart.
    pub id: u64,
    /// "mis max_depth=8": integrator and the parameters that differ from the defaults.
    pub label: String,
    pub points: Vec<Checkpoint>,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunLog {
    pub runs: Vec<Run>,
}

/// Checkpoints are spaced evenly in log time (a factor of this apart), so a long run adds few.
pub const LOG_SPACING: f64 = 1.15;
/// …but no closer than this in seconds, so the first second is not all checkpoints.
pub const MIN_SPACING: f64 = 0.2;

impl RunLog {
    /// Whether run `id` is due a checkpoint at `elapsed` seconds.
    pub fn due(&self, id: u64, elapsed: f64) -> bool {
        match self
            .runs
            .iter()
            .find(|r| r.id == id)
            .and_then(|r| r.points.last())
        {
            None => elapsed > 0.0,
            Some(last) => elapsed >= (last.elapsed * LOG_SPACING).max(last.elapsed + MIN_SPACING),
        }
    }

    pub fn add(&mut self, id: u64, label: &str, point: Checkpoint) {
        if let Some(run) = self.runs.iter_mut().find(|r| r.id == id) {
            // A checkpoint taken just before a restart may arrive late; keep time increasing.
            if run.points.last().is_none_or(|l| point.elapsed > l.elapsed) {
                run.points.push(point);
            }
        } else {
            self.runs.push(Run {
                id,
                label: label.to_string(),
                points: vec![point],
            });
        }
    }

    pub fn latest(&self, id: u64) -> Option<&Checkpoint> {
        self.runs
            .iter()
            .find(|r| r.id == id)
            .and_then(|r| r.points.last())
    }

    pub fn clear(&mut self) {
        self.runs.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoints_are_log_spaced_per_run() {
        let m = ErrorMetrics {
            rmse: 1.0,
            rel_mse: 1.0,
            mape: 1.0,
        };
        let mut log = RunLog::default();
        assert!(log.due(1, 0.1));
        log.add(
            1,
            "mis",
            Checkpoint {
                elapsed: 0.1,
                spp: 1,
                metrics: m,
            },
        );
        assert!(!log.due(1, 0.2));
        assert!(log.due(1, 0.31));
        log.add(
            1,
            "mis",
            Checkpoint {
                elapsed: 10.0,
                spp: 9,
                metrics: m,
            },
        );
        assert!(!log.due(1, 11.0) && log.due(1, 11.6));
        log.add(
            1,
            "mis",
            Checkpoint {
                elapsed: 5.0,
                spp: 4,
                metrics: m,
            },
        );
        assert_eq!(
            log.runs[0].points.len(),
            2,
            "late, out-of-order points are dropped"
        );
        assert!(log.due(2, 0.5));
    }
}
