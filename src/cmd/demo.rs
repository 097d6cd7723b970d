//! `underfoot demo`: reads `--config`/`--out`, runs `underfoot_demo::run`
//! (the whole chain on embedded defaults) and prints each stage as it
//! completes, with progress bars for the long ones.

use std::path::PathBuf;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use underfoot_demo::{DemoConfig, Progress, Stage};
use underfoot_models::model::ModelKind;
use underfoot_models::train::TrainedLine;

pub fn run(out: Option<PathBuf>, config: Option<PathBuf>) -> Result<()> {
    let cfg = match &config {
        Some(p) => DemoConfig::read(p)?,
        None => DemoConfig::defaults()?,
    };
    let dir = out.unwrap_or_else(|| PathBuf::from("demo-out"));
    println!(
        "underfoot demo: simulator -> raw layout -> sync -> dataset -> split -> training -> evaluation"
    );
    let outcome = underfoot_demo::run(&cfg, &dir, &mut Printer::default())?;
    let (dataset, runs) = (outcome.dataset.display(), outcome.runs.display());
    println!("\nwhere everything is:");
    println!("  raw session      {}", outcome.raw.display());
    println!("  dataset          {dataset}");
    println!("  trained models   {runs}");
    println!("  report           {}", outcome.report.display());
    println!("next:");
    println!("  underfoot stats {dataset} --plot stats.png");
    let psi = outcome.runs.join(ModelKind::Vgrf.name());
    println!(
        "  underfoot train {dataset} --model vgrf --resume --out {}   # train Ψ longer",
        psi.display()
    );
    println!(
        "  underfoot infer {} TAKE.mvnx --out contacts.parquet",
        psi.display()
    );
    Ok(())
}

/// The demo's progress on the terminal: one bar per long stage, one line
/// (or table) per stage done.
#[derive(Default)]
struct Printer {
    bar: Option<ProgressBar>,
}

impl Printer {
    /// The current bar, made with `style` if there is none.
    fn bar(&mut self, style: impl FnOnce() -> ProgressStyle) -> &ProgressBar {
        self.bar
            .get_or_insert_with(|| ProgressBar::new(0).with_style(style()))
    }

    fn clear_bar(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

impl Progress for Printer {
    fn simulating(&mut self, p: &underfoot_sim::session::Progress) {
        let bar = self.bar(crate::build::take_bar_style);
        bar.set_length(p.takes_total as u64);
        bar.set_position(p.takes_done as u64);
        bar.set_message(format!(
            "{} ({:.0} s simulated)",
            p.last_take, p.seconds_done
        ));
    }

    fn building(&mut self, done: usize, total: usize) {
        let bar = self.bar(ProgressStyle::default_bar);
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    }

    fn training(&mut self, kind: ModelKind, p: &underfoot_models::train::Progress) {
        let bar = self.bar(crate::train::step_bar_style);
        bar.set_prefix(kind.name());
        crate::train::show_step(bar, p);
    }

    fn stage(&mut self, stage: Stage<'_>) {
        self.clear_bar();
        print_stage(&stage);
    }
}

fn print_stage(stage: &Stage<'_>) {
    match stage {
        Stage::Simulated(s) => println!("{s}"),
        Stage::Recorded(r) => println!("{r}"),
        Stage::Built(b) => println!("{b}"),
        Stage::Stats(s) => print!("{}", s.minutes_table()),
        Stage::Split(s) => println!(
            "  split     train {} ({} validation windows), test {}",
            s.train_subjects.join(","),
            s.validation.len(),
            s.test_subjects.join(",")
        ),
        Stage::Trained(t) => println!(
            "{}",
            TrainedLine {
                summary: &t.summary,
                backend: t.backend
            }
        ),
        Stage::Checked(notes) => {
            for note in notes.iter() {
                eprintln!("note: {note}");
            }
        }
        Stage::Evaluated(e) => print!("{e}"),
        Stage::Cleaned(c) => println!("{c}"),
    }
}
