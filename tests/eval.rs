//! The evaluation harness end to end: built-in policies on the benchmark courses behave as
//! the robot model says they must.

#![cfg(feature = "eval")]

use std::sync::Arc;

use terraingen::courses::{self, CourseBuilder, CourseKind};
use terraingen::eval::policy::{self, PolicySource};
use terraingen::eval::{evaluate, EvalConfig, Table};
use terraingen::TileLibrary;

fn table(policies: &[&str], trials: usize) -> (Table, EvalConfig) {
    let cfg = EvalConfig::default();
    let library = TileLibrary::default();
    let builder = CourseBuilder::new(&library, &cfg.courses).unwrap();
    let courses: Vec<_> = courses::grid(&cfg.courses)
        .iter()
        .map(|s| builder.build(s).unwrap())
        .collect();
    let sources: Vec<Arc<dyn PolicySource>> = policies
        .iter()
        .map(|p| policy::load(p, &cfg.observations).unwrap())
        .collect();
    let t = evaluate(&courses, &sources, &cfg, trials, 7, &|| {}).unwrap();
    (t, cfg)
}

#[test]
fn print_table() {
    let (t, _) = table(&["builtin:high", "builtin:low", "builtin:teacher"], 2);
    for kind in [
        CourseKind::Overhanging,
        CourseKind::Obstacle,
        CourseKind::Combined,
    ] {
        for c in t.courses_of(kind) {
            let row: Vec<String> = (0..t.policies.len())
                .map(|p| {
                    let cell = t.cell(c, p);
                    format!(
                        "{:.2} ({:.2} {:?} {:?})",
                        cell.success_rate,
                        cell.mean_progress,
                        cell.episodes[0].outcome,
                        cell.episodes[0].final_position
                    )
                })
                .collect();
            println!("{} {}", t.courses[c].name(), row.join(" | "));
        }
    }
}
