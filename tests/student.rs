//! The shipped student policy (`policies/student.onnx`): the CI table of its model card
//! (`policies/student.json`, written by `python -m terraingen.train.card`) reproduces: on every
//! cell of `policies/ci_eval.ron` the measured success rate is at least the card's 95 % lower
//! bound (the harness is deterministic, so on the machine that wrote the card it is equal).

#![cfg(all(feature = "eval", feature = "cli"))]

mod common;

use std::path::Path;

use serde_json::Value;

fn json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// (kind, value, second) of a cell, as written in the card and in results.json.
fn key(kind: &Value, value: &Value, second: Option<&Value>) -> String {
    let num = |v: &Value| v.as_f64().map(|x| format!("{x:.4}")).unwrap_or_default();
    format!(
        "{}/{}/{}",
        kind.as_str().unwrap_or("?"),
        num(value),
        second.map(num).unwrap_or_default()
    )
}

#[test]
fn the_shipped_student_reaches_its_model_cards_ci_table() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let policies = root.join("policies");
    let card = json(&policies.join("student.json"));
    let ci = &card["ci_table"];
    let trials = ci["trials"].as_u64().expect("ci_table.trials").to_string();
    let expected = ci["cells"].as_array().expect("ci_table.cells");
    assert!(expected.len() >= 7, "the CI table covers every grid");

    let dir = tempfile::tempdir().unwrap();
    let onnx = policies.join("student.onnx");
    let config = policies.join("ci_eval.ron");
    let o = common::run(
        &[
            "eval",
            "--policy",
            onnx.to_str().unwrap(),
            "--courses",
            "all",
            "--trials",
            &trials,
            "--config",
            config.to_str().unwrap(),
            "-o",
            "e",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let results = json(&dir.path().join("e/results.json"));
    let courses = results["courses"].as_array().unwrap();
    let cells = results["cells"].as_array().unwrap();
    assert_eq!(cells.len(), expected.len(), "the same cells as the card");

    let mut failures = Vec::new();
    for want in expected {
        let k = key(&want["kind"], &want["value"], want.get("second"));
        let got = cells
            .iter()
            .find(|c| {
                let course = &courses[c["course"].as_u64().unwrap() as usize];
                key(&course["kind"], &course["value"], course.get("second")) == k
            })
            .unwrap_or_else(|| panic!("cell {k} of the card is not in the run"));
        let (rate, low) = (
            got["success_rate"].as_f64().unwrap(),
            want["ci_low"].as_f64().unwrap(),
        );
        if rate + 1e-9 < low {
            failures.push(format!(
                "{k}: {rate:.2} below the card's {:.2} [{low:.2}, {:.2}]",
                want["success"].as_f64().unwrap(),
                want["ci_high"].as_f64().unwrap()
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
