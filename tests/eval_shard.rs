//! `terraingen eval --shard i/n` and `terraingen merge`: the shards of an evaluation merge into
//! reports byte-identical to a single run's, and broken sets of shards are refused.

#![cfg(feature = "eval")]

mod common;

use std::path::Path;

use terraingen::eval::report;

/// A small evaluation: two policies, three obstacle courses, three trials, 12 s episodes.
const CONFIG: &str =
    "(episode: (time_limit: 12.0), courses: (obstacle_heights: (0.05, 0.35, 0.15)))";

fn eval(dir: &Path, out: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "eval",
        "--policy",
        "builtin:high",
        "--policy",
        "builtin:teacher",
        "--courses",
        "obstacle",
        "--trials",
        "3",
        "-j",
        "1",
        "--out",
        out,
    ];
    // the seed and config unless `extra` gives its own
    for (flag, default) in [("--seed", "5"), ("--config", "small.ron")] {
        if !extra.contains(&flag) {
            args.extend([flag, default]);
        }
    }
    args.extend(extra);
    let o = common::run(&args, dir);
    assert!(o.status.success(), "{args:?}: {}", common::stderr(&o));
    o
}

#[test]
fn merged_shards_give_the_single_runs_reports_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("small.ron"), CONFIG).unwrap();
    eval(d, "single", &[]);
    // three shards of 18 episodes: 6 each, the order of the runs does not matter
    for i in [2, 0, 1] {
        let shard = format!("{i}/3");
        let o = eval(d, "sharded", &["--shard", &shard]);
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.contains("6 episodes of 18"), "{out}");
        assert!(d.join(format!("sharded/shard-{i}-of-3.json")).is_file());
    }
    // nothing but the shard files before the merge
    for f in report::FILES {
        assert!(!d.join("sharded").join(f).exists(), "{f}");
    }
    let o = common::run(&["merge", "sharded"], d);
    assert!(o.status.success(), "{}", common::stderr(&o));
    for f in report::FILES {
        let a = std::fs::read(d.join("single").join(f)).unwrap();
        let b = std::fs::read(d.join("sharded").join(f)).unwrap();
        assert!(a == b, "{f} differs between the single run and the merge");
    }
    // what the merge prints is what the single run printed
    let single = eval(d, "single2", &[]);
    let table = |o: &std::process::Output| {
        let s = String::from_utf8_lossy(&o.stdout).into_owned();
        s[..s.find("\n\n").unwrap()].to_string() + &s[s.find("## ").unwrap()..s.rfind("|").unwrap()]
    };
    assert_eq!(table(&o), table(&single));
}

#[test]
fn broken_shard_sets_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("small.ron"), CONFIG).unwrap();
    // one shard of two: the other is missing
    eval(d, "part", &["--shard", "0/2"]);
    let o = common::run(&["merge", "part"], d);
    assert!(!o.status.success());
    let e = common::stderr(&o);
    assert!(e.contains("shards [0] of 2"), "{e}");
    assert!(!d.join("part/results.md").exists());
    // the second shard from another seed: a different evaluation
    eval(d, "other", &["--shard", "1/2", "--seed", "6"]);
    std::fs::copy(
        d.join("other/shard-1-of-2.json"),
        d.join("part/shard-1-of-2.json"),
    )
    .unwrap();
    let o = common::run(&["merge", "part"], d);
    let e = common::stderr(&o);
    assert!(
        !o.status.success() && e.contains("another evaluation"),
        "{e}"
    );
    // the second shard with another config: a different evaluation too
    std::fs::write(
        d.join("longer.ron"),
        CONFIG.replace("time_limit: 12.0", "time_limit: 13.0"),
    )
    .unwrap();
    eval(d, "other2", &["--shard", "1/2", "--config", "longer.ron"]);
    std::fs::copy(
        d.join("other2/shard-1-of-2.json"),
        d.join("part/shard-1-of-2.json"),
    )
    .unwrap();
    let o = common::run(&["merge", "part"], d);
    let e = common::stderr(&o);
    assert!(
        !o.status.success() && e.contains("another evaluation") && e.contains("config"),
        "{e}"
    );
    assert!(!d.join("part/results.md").exists());
    // a shard of another split beside them
    std::fs::remove_file(d.join("part/shard-1-of-2.json")).unwrap();
    eval(d, "part", &["--shard", "0/3"]);
    let o = common::run(&["merge", "part"], d);
    let e = common::stderr(&o);
    assert!(
        !o.status.success() && e.contains("another evaluation"),
        "{e}"
    );
    // a shard file renamed to another index
    let lone = d.join("lone");
    std::fs::create_dir(&lone).unwrap();
    std::fs::copy(
        d.join("part/shard-0-of-2.json"),
        lone.join("shard-1-of-2.json"),
    )
    .unwrap();
    let o = common::run(&["merge", "lone"], d);
    let e = common::stderr(&o);
    assert!(
        !o.status.success() && e.contains("which its name does not say"),
        "{e}"
    );
    // a shard with an episode removed
    let text = std::fs::read_to_string(d.join("part/shard-0-of-2.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["episodes"].as_array_mut().unwrap().pop();
    let cut = d.join("cut");
    std::fs::create_dir(&cut).unwrap();
    std::fs::write(cut.join("shard-0-of-1.json"), {
        v["count"] = 1.into();
        v.to_string()
    })
    .unwrap();
    let o = common::run(&["merge", "cut"], d);
    let e = common::stderr(&o);
    assert!(!o.status.success() && e.contains("episodes"), "{e}");
    // a folder without shards is still a batch folder to merge
    let o = common::run(&["merge", "lone/none"], d);
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("batch.json"),
        "{}",
        common::stderr(&o)
    );
}

#[test]
fn bad_shard_specs_are_usage_errors_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for spec in ["2/2", "1/0", "x", "1", "-1/2", "1/2/3", ""] {
        let flag = format!("--shard={spec}");
        let o = common::run(
            &[
                "eval",
                "--policy",
                "builtin:high",
                "--courses",
                "obstacle",
                &flag,
                "--out",
                "never",
            ],
            d,
        );
        assert_eq!(o.status.code(), Some(2), "--shard {spec:?}");
        let e = common::stderr(&o);
        assert!(e.contains("--shard") && e.contains("i/n"), "{spec:?}: {e}");
        assert!(!d.join("never").exists(), "{spec:?}");
    }
}
