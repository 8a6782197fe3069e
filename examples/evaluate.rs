//! The evaluation harness from Rust: build the benchmark courses, load policies (built-in or
//! ONNX files given on the command line), run the success-rate table and write the reports.
//!
//! Run with `cargo run --release --example evaluate -- out/eval-example [student.onnx ...]`.

use std::sync::Arc;

use terraingen::courses::{self, CourseBuilder};
use terraingen::eval::policy::{self, PolicySource};
use terraingen::eval::{evaluate, report, EvalConfig};
use terraingen::TileLibrary;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = args.next().unwrap_or_else(|| "out/eval-example".into());
    let cfg = EvalConfig::default();
    let library = TileLibrary::default();
    let builder = CourseBuilder::new(&library, &cfg.courses)?;
    let courses = courses::grid(&cfg.courses)
        .iter()
        .map(|spec| builder.build(spec))
        .collect::<terraingen::Result<Vec<_>>>()?;
    let mut names = vec!["builtin:high".to_string(), "builtin:low".into()];
    names.extend(args); // ONNX files, checked against the I/O contract as they load
    let policies = names
        .iter()
        .map(|p| policy::load(p, &cfg.observations))
        .collect::<terraingen::Result<Vec<Arc<dyn PolicySource>>>>()?;
    let table = evaluate(&courses, &policies, &cfg, 3, 0, &|| {})?;
    for (c, spec) in table.courses.iter().enumerate() {
        let rates: Vec<String> = (0..policies.len())
            .map(|p| format!("{:.0} %", table.cell(c, p).success_rate * 100.0))
            .collect();
        println!("{:<18} {}", spec.name(), rates.join("  "));
    }
    for (file, bytes) in report::write(&table, &cfg, dir.as_ref())? {
        println!("{dir}/{file}  {bytes} bytes");
    }
    Ok(())
}
