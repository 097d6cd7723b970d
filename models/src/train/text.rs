//! A training's text forms, as `underfoot train` and the demo print them:
//! a step's progress (beside its bar) and a finished run's line.

use std::fmt;

use super::run::{Progress, TrainSummary};
use crate::backend::Backend;

fn f1_text(f1: Option<f64>) -> String {
    f1.map_or("-".into(), |f| format!("{f:.3}"))
}

/// The loss, the latest validation F1 and the best so far.
impl fmt::Display for Progress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "loss {:.4}  F1 {}  best {}",
            self.loss,
            f1_text(self.validation_f1),
            f1_text(self.best_f1)
        )
    }
}

/// A finished run trained on `backend`: its steps, time, best validation F1,
/// windows and best checkpoint.
pub struct TrainedLine<'a> {
    pub summary: &'a TrainSummary,
    pub backend: Backend,
}

impl fmt::Display for TrainedLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.summary;
        write!(
            f,
            "{}: {} steps ({} epochs) in {:.0} s on {}; best validation F1 {:.3} at step {}; {} training and {} validation windows; {}",
            s.kind.name(),
            s.steps,
            s.epochs,
            s.seconds,
            self.backend.name(),
            s.best_f1,
            s.best_step,
            s.training_windows,
            s.validation_windows,
            s.best.display()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelKind;

    #[test]
    fn progress_reads_loss_and_f1_with_dashes_before_validation() {
        let mut p = Progress {
            step: 10,
            epoch: 1,
            loss: 0.123456,
            validation_f1: None,
            best_f1: None,
            elapsed_s: 1.0,
            total_steps: 100,
        };
        assert_eq!(p.to_string(), "loss 0.1235  F1 -  best -");
        p.validation_f1 = Some(0.8);
        p.best_f1 = Some(0.9124);
        assert_eq!(p.to_string(), "loss 0.1235  F1 0.800  best 0.912");
    }

    #[test]
    fn a_finished_run_names_its_backend_and_best_checkpoint() {
        let s = TrainSummary {
            kind: ModelKind::Vgrf,
            steps: 400,
            epochs: 3,
            best_f1: 0.91234,
            best_step: 350,
            final_loss: 0.01,
            seconds: 61.6,
            training_windows: 120,
            validation_windows: 30,
            best: "runs/vgrf/best.json".into(),
        };
        let line = TrainedLine {
            summary: &s,
            backend: Backend::Flex,
        };
        assert_eq!(
            line.to_string(),
            "vgrf: 400 steps (3 epochs) in 62 s on flex; best validation F1 0.912 at step 350; 120 training and 30 validation windows; runs/vgrf/best.json"
        );
    }
}
