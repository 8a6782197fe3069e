//! The command-line fuzz tier: seeded mutations of valid command lines (flags dropped or
//! repeated, values huge, negative, NaN, empty or non-ASCII, unknown flags and subcommands) run
//! through the built binary in temporary folders, each under a hard time limit.
//!
//! Every run must end by itself with exit code 0, 1 or 2 (never a signal, an abort or a panic),
//! say why on stderr when it fails, and leave no temporary file. The default tier runs
//! [`DEFAULT_CASES`] cases; `cargo test --release --test fuzz_cli -- --ignored` runs the longer
//! tier, `TERRAINGEN_FUZZ_CASES` cases (default [`LONG_CASES`]) from `TERRAINGEN_FUZZ_SEED`.

mod common;

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Cases of the default tier.
const DEFAULT_CASES: usize = 80;
/// Cases of the ignored longer tier unless `TERRAINGEN_FUZZ_CASES` says otherwise.
const LONG_CASES: usize = 1000;
/// A run still going after this long is killed and reported as a hang (a hang guard: the
/// command lines are tiny and finish in about a second).
const HANG_GUARD: Duration = Duration::from_secs(20);

/// Valid command lines on tiny inputs, the seeds of the mutations.
const BASES: &[&[&str]] = &[
    &["--grid", "3x3", "--seed", "1", "--out", "t.obj"],
    &[
        "--grid",
        "2x3",
        "--formats",
        "obj,meta,heightmap",
        "--out",
        "d/",
        "--name",
        "x",
    ],
    &["--grid", "3x2", "--out", "t.npy", "--resolution", "0.25"],
    &[
        "--grid",
        "2x2",
        "--out",
        "t.json",
        "--preview",
        "p.png",
        "--no-overhangs",
    ],
    &[
        "--grid",
        "2x2",
        "--tile-size",
        "1.5",
        "--y-up",
        "--voxel-size",
        "0.5",
        "--formats",
        "voxels,obj",
        "-o",
        "v/",
    ],
    &[
        "batch", "--count", "2", "--grid", "2x2", "--out", "b", "--jobs", "1",
    ],
    &[
        "batch", "--count", "2", "--grid", "2x2", "-o", "b", "--shard", "1/2", "--levels", "2",
        "-j", "2",
    ],
    &[
        "course", "--kind", "obstacle", "--value", "0.2", "--out", "c/",
    ],
    &[
        "course",
        "--kind",
        "overhanging",
        "--value",
        "0.5",
        "--out",
        "c.obj",
        "--name",
        "n",
    ],
    &["tiles", "--json"],
    &["config"],
    &["merge", "b"],
    &["eval", "--print-config"],
    common::SMALL_EVAL,
];

/// Flags whose removal would make a run large (the default grid, every course, more trials):
/// the fuzzer replaces their values but never drops them.
const KEPT: &[&str] = &["--grid", "--trials", "--courses", "--count"];

/// Values that no flag accepts, or only as an edge case that stays small.
const NASTY: &[&str] = &[
    "",
    " ",
    "-1",
    "-0",
    "0",
    "NaN",
    "inf",
    "-inf",
    "1e400",
    "1e-300",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999",
    "0x0",
    "9999999x9999999",
    "3x",
    "x3",
    "1/0",
    "0/0",
    "3/2",
    ",",
    "obj,,",
    "all,fbx",
    "ünïcødé",
    "日本",
    "sub/../x",
    ".hidden",
    "a/b",
    "--",
    "-",
    "builtin:",
    "t.fbx",
    "/dev/null",
    "/proc/self/mem",
];

/// Words that are not flags or subcommands.
const UNKNOWN: &[&str] = &[
    "--bogus",
    "-z",
    "frobnicate",
    "--formats=",
    "--seed=-5",
    "ü",
    "--help=1",
];

/// SplitMix64: a tiny seeded generator, enough to pick mutations reproducibly.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn pick<'a>(&mut self, items: &[&'a str]) -> &'a str {
        items[self.below(items.len())]
    }
}

/// One mutation of `args`.
fn mutate(rng: &mut Rng, args: &mut Vec<String>) {
    let flag_at = |args: &[String], i: usize| args[i].starts_with('-') && args[i].len() > 1;
    match rng.below(7) {
        // replace a value (a token after a flag) with a nasty one
        0 | 1 => {
            let values: Vec<usize> = (1..args.len()).filter(|&i| flag_at(args, i - 1)).collect();
            if let Some(&i) = values.get(rng.below(values.len().max(1))) {
                args[i] = rng.pick(NASTY).to_string();
            }
        }
        // drop a flag with its value (unless it keeps the run small)
        2 => {
            let flags: Vec<usize> = (0..args.len())
                .filter(|&i| flag_at(args, i) && !KEPT.contains(&args[i].as_str()))
                .collect();
            if let Some(&i) = flags.get(rng.below(flags.len().max(1))) {
                let with_value = i + 1 < args.len() && !flag_at(args, i + 1);
                args.drain(i..if with_value { i + 2 } else { i + 1 });
            }
        }
        // drop any single token
        3 => {
            if !args.is_empty() {
                let i = rng.below(args.len());
                if !KEPT.contains(&args[i].as_str()) {
                    args.remove(i);
                }
            }
        }
        // repeat a flag with its value
        4 => {
            let flags: Vec<usize> = (0..args.len()).filter(|&i| flag_at(args, i)).collect();
            if let Some(&i) = flags.get(rng.below(flags.len().max(1))) {
                let end = if i + 1 < args.len() && !flag_at(args, i + 1) {
                    i + 2
                } else {
                    i + 1
                };
                let copy: Vec<String> = args[i..end].to_vec();
                args.extend(copy);
            }
        }
        // insert an unknown word anywhere
        5 => {
            let i = rng.below(args.len() + 1);
            args.insert(i, rng.pick(UNKNOWN).to_string());
        }
        // replace the subcommand (or put one in front)
        _ => {
            let word = rng.pick(&[
                "frobnicate",
                "batch",
                "course",
                "eval",
                "tiles",
                "merge",
                "config",
                "",
            ]);
            match args.first() {
                Some(a) if !a.starts_with('-') => args[0] = word.to_string(),
                _ => args.insert(0, word.to_string()),
            }
        }
    }
}

/// The command line of case `case` of the run seeded with `seed`.
fn case_args(seed: u64, case: usize) -> Vec<String> {
    let mut rng = Rng(seed ^ (case as u64).wrapping_mul(0xA24B_AED4_963E_E407));
    let base = BASES[rng.below(BASES.len())];
    let mut args: Vec<String> = base.iter().map(|s| s.to_string()).collect();
    for _ in 0..1 + rng.below(3) {
        mutate(&mut rng, &mut args);
    }
    args
}

/// Runs `args` in a fresh folder and checks the invariants; returns the exit code and a
/// description of the violation, if any.
fn check(args: &[String]) -> (Option<i32>, Option<String>) {
    let dir = tempfile::tempdir().unwrap();
    let mut child = common::bin()
        .args(args)
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // drain stderr on a thread so a chatty run cannot block on a full pipe
    let mut pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut pipe, &mut text).ok();
        text
    });
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if started.elapsed() > HANG_GUARD {
            child.kill().ok();
            child.wait().ok();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let err = reader.join().unwrap();
    let Some(status) = status else {
        return (
            None,
            Some(format!("still running after {HANG_GUARD:?} (killed)")),
        );
    };
    let code = status.code();
    let left = temporaries(dir.path());
    let why = if !matches!(code, Some(0..=2)) {
        Some(format!("exit {code:?} (signal or abort): {err}"))
    } else if err.contains("panicked at") {
        Some(format!("panicked: {err}"))
    } else if code != Some(0) && err.trim().is_empty() {
        Some(format!("exit {code:?} with an empty stderr"))
    } else if !left.is_empty() {
        Some(format!("left temporary files {left:?}"))
    } else {
        None
    };
    (code, why)
}

/// Temporary files (`.NAME.tmp-...`) anywhere under `dir`.
fn temporaries(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(temporaries(&p));
        } else if p.to_string_lossy().contains(".tmp-") {
            out.push(p.display().to_string());
        }
    }
    out
}

/// Runs `cases` cases from `seed`, fails listing every violation with its command line, and
/// returns the exit codes seen.
fn fuzz(seed: u64, cases: usize) -> std::collections::BTreeSet<Option<i32>> {
    let mut codes = std::collections::BTreeSet::new();
    let mut failures = Vec::new();
    for case in 0..cases {
        let args = case_args(seed, case);
        let (code, why) = check(&args);
        codes.insert(code);
        if let Some(why) = why {
            failures.push(format!("case {case}: terraingen {args:?}: {why}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    codes
}

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn mutated_command_lines_fail_cleanly() {
    let codes = fuzz(0x7E44_A1A5, DEFAULT_CASES);
    // the generator is not stuck on one outcome: valid runs, input errors and usage errors
    assert_eq!(codes, [Some(0), Some(1), Some(2)].into(), "exit codes seen");
}

#[test]
#[ignore = "the longer fuzz tier: TERRAINGEN_FUZZ_CASES cases (default 1000)"]
fn mutated_command_lines_fail_cleanly_long() {
    let seed = env_number("TERRAINGEN_FUZZ_SEED", 1);
    fuzz(
        seed,
        env_number("TERRAINGEN_FUZZ_CASES", LONG_CASES as u64) as usize,
    );
}
