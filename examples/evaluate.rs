//! The evaluation harness from Rust: build the benchmark courses, load policies (built-in or
//! ONNX files given on the command line), run the success-rate table (five trials per cell)
//! and write the reports.
//!
//! Run with `cargo run --release --example evaluate -- out/eval-example [student.onnx ...]`.

use std::sync::Arc;

use terraingen::courses::{self, CourseBuilder};
use terraingen::eval::policy::{self, PolicySource};
use terraingen::eval::{evaluate_specs, report, EvalConfig};
use terraingen::TileLibrary;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = args.next().unwrap_or_else(|| "out/eval-example".into());
    let cfg = EvalConfig::default();
    let library = TileLibrary::default();
    let builder = CourseBuilder::new(&library, &cfg.courses)?;
    let specs = courses::grid(&cfg.courses);
    let mut names = vec!["builtin:high".to_string(), "builtin:low".into()];
    names.extend(args); // ONNX files, checked against the I/O contract as they load
    let policies = names
        .iter()
        .map(|p| policy::load(p, &cfg.observations))
        .collect::<terraingen::Result<Vec<Arc<dyn PolicySource>>>>()?;
    let table = evaluate_specs(&builder, &specs, &policies, &cfg, 5, 0, &|| {})?;
    for (c, spec) in table.courses.iter().enumerate() {
        let rates: Vec<String> = (0..policies.len())
            .map(|p| {
                let cell = table.cell(c, p);
                format!(
                    "{:>3.0} % [{:.0}-{:.0}]",
                    cell.success_rate * 100.0,
                    cell.ci_low * 100.0,
                    cell.ci_high * 100.0
                )
            })
            .collect();
        println!("{:<18} {}", spec.name(), rates.join("  "));
    }
    for (file, bytes) in report::write(&table, &cfg, dir.as_ref())? {
        println!("{dir}/{file}  {bytes} bytes");
    }
    Ok(())
}
