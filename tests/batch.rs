//! `terraingen batch` and `merge`: seeds independent of threads and shards, resumption after an
//! interruption, difficulty levels, and the parameter check on an existing folder.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};

fn run(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_terraingen"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("terraingen runs")
}

fn ok(args: &[&str], dir: &Path) -> String {
    let o = run(args, dir);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Every file of a folder (names starting with `.` included) with its bytes.
fn contents(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

const BATCH: &[&str] = &[
    "batch",
    "--count",
    "6",
    "--seed",
    "9",
    "--grid",
    "5x5",
    "--formats",
    "obj,heightmap,meta",
];

fn batch(dir: &Path, out: &str, extra: &[&str]) -> String {
    let mut args: Vec<&str> = BATCH.to_vec();
    args.extend(["--out", out]);
    args.extend(extra);
    ok(&args, dir)
}

#[test]
fn results_do_not_depend_on_threads_or_shards() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    batch(d, "one", &["--jobs", "1"]);
    batch(d, "two", &["--jobs", "2"]);
    for i in 0..3 {
        batch(d, "sharded", &["--shard", &format!("{i}/3"), "--jobs", "2"]);
    }
    let merged = ok(&["merge", "sharded"], d);
    assert!(merged.contains("manifest.jsonl"), "{merged}");
    ok(&["merge", "sharded"], d); // again: a no-op
    let one = contents(&d.join("one"));
    assert_eq!(one.len(), 6 * 4 + 2, "{:?}", one.keys());
    assert!(one.contains_key("terrain_000005_heightmap.png") && one.contains_key("batch.json"));
    assert_eq!(one, contents(&d.join("two")), "--jobs changed the output");
    assert_eq!(
        one,
        contents(&d.join("sharded")),
        "sharding changed the output"
    );
    let manifest = String::from_utf8(one["manifest.jsonl"].clone()).unwrap();
    let entries: Vec<serde_json::Value> = manifest
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(entries.len(), 6);
    let mut seeds: Vec<u64> = entries
        .iter()
        .map(|e| e["seed"].as_u64().unwrap())
        .collect();
    for (k, e) in entries.iter().enumerate() {
        assert_eq!(e["index"], k);
        assert_eq!(e["files"].as_array().unwrap().len(), 4);
        assert!(
            e["stats"]["spawns"].as_u64().unwrap() > 0 && e["stats"]["goals"].as_u64().unwrap() > 0
        );
        let meta: serde_json::Value =
            serde_json::from_slice(&one[&format!("terrain_{k:06}.json")]).unwrap();
        assert_eq!(meta["seed"], e["seed"]);
    }
    seeds.dedup();
    assert_eq!(seeds.len(), 6, "terrain seeds must differ");
    // the single-terrain command with terrain k's seed gives the same file
    let seed = entries[4]["seed"].as_u64().unwrap().to_string();
    ok(
        &["--seed", &seed, "--grid", "5x5", "--out", "single.obj"],
        d,
    );
    assert_eq!(
        std::fs::read(d.join("single.obj")).unwrap(),
        one["terrain_000004.obj"]
    );
}

#[test]
fn an_interrupted_batch_resumes_and_ends_with_the_same_files() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    batch(d, "ref", &[]);
    let reference = contents(&d.join("ref"));
    // simulate a run killed after three terrains: their journal lines (the last one torn),
    // one of their files missing, and no manifest yet
    batch(d, "cut", &[]);
    let cut = d.join("cut");
    let manifest = std::fs::read_to_string(cut.join("manifest.jsonl")).unwrap();
    std::fs::remove_file(cut.join("manifest.jsonl")).unwrap();
    let lines: Vec<&str> = manifest.lines().collect();
    let journal = format!(
        "{}\n{}\n{}\n{}",
        lines[0],
        lines[1],
        lines[2],
        &lines[3][..20]
    );
    std::fs::write(cut.join(".manifest.jsonl.partial"), journal).unwrap();
    for k in 3..6 {
        for ext in [".obj", "_heightmap.npy", "_heightmap.png", ".json"] {
            std::fs::remove_file(cut.join(format!("terrain_{k:06}{ext}"))).unwrap();
        }
    }
    std::fs::remove_file(cut.join("terrain_000001_heightmap.png")).unwrap();
    // a temporary file the killed run was writing, which the resumed run clears away
    std::fs::write(cut.join(".terrain_000004.obj.tmp-12345"), "partial").unwrap();
    let out = batch(d, "cut", &[]);
    assert!(out.contains("4 made now, 2 already there"), "{out}");
    assert_eq!(contents(&cut), reference);
    // a finished batch resumes to nothing
    let out = batch(d, "cut", &[]);
    assert!(out.contains("0 made now, 6 already there"), "{out}");
}

#[test]
fn an_existing_batch_with_other_parameters_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    batch(d, "b", &[]);
    let before = contents(&d.join("b"));
    let mut args: Vec<&str> = BATCH.to_vec();
    args[4] = "10"; // another seed
    args.extend(["--out", "b"]);
    let o = run(&args, d);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("other parameters") && err.contains("batch.json"),
        "{err}"
    );
    assert_eq!(contents(&d.join("b")), before);
    // an unsharded batch is already merged: merge is a no-op
    let out = ok(&["merge", "b"], d);
    assert!(out.contains("manifest.jsonl"), "{out}");
    assert_eq!(contents(&d.join("b")), before);
    std::fs::remove_file(d.join("b/manifest.jsonl")).unwrap();
    let o = run(&["merge", "b"], d);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no shard manifests"));
}

#[test]
fn levels_grade_from_easy_to_the_full_ranges() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    ok(
        &[
            "batch",
            "--count",
            "8",
            "--levels",
            "4",
            "--grid",
            "8x8",
            "--formats",
            "meta",
            "--out",
            "b",
        ],
        d,
    );
    let lib = terraingen::TileLibrary::default();
    let manifest = std::fs::read_to_string(d.join("b/manifest.jsonl")).unwrap();
    let mut max_riser = [0.0f64; 4];
    let mut min_clearance = [f64::INFINITY; 4];
    for (k, line) in manifest.lines().enumerate() {
        let e: serde_json::Value = serde_json::from_str(line).unwrap();
        let level = e["level"].as_u64().unwrap() as usize;
        assert_eq!(level, k % 4);
        let meta: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join(format!("b/terrain_{k:06}.json"))).unwrap(),
        )
        .unwrap();
        for name in meta["grid"]["names"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap())
        {
            let t = &lib.tiles()[lib.index_of(name.as_str().unwrap()).unwrap()];
            max_riser[level] = max_riser[level].max(t.shape.max_riser());
        }
        for o in meta["overhangs"].as_array().unwrap() {
            min_clearance[level] = min_clearance[level].min(o["clearance"].as_f64().unwrap());
        }
    }
    assert!(
        max_riser[0] <= terraingen::levels::EASY_RISER + 1e-9,
        "{max_riser:?}"
    );
    assert!(
        max_riser[3] > 0.3,
        "the top level uses the full library: {max_riser:?}"
    );
    assert!(
        min_clearance[0] >= 1.0 - 1e-3,
        "level 0 overhangs hang high: {min_clearance:?}"
    );
    assert!(min_clearance[3] < 0.6, "{min_clearance:?}");
    assert!(
        max_riser.windows(2).all(|w| w[0] <= w[1] + 1e-9),
        "{max_riser:?}"
    );
}

/// Batch sizes over their documented limits are refused as `TooLarge` naming the value and
/// the limit, before any folder or generator is made.
#[test]
fn oversized_batches_are_refused_before_anything_is_made() {
    use terraingen::batch::{Batch, BatchSpec, Shard, MAX_COUNT, MAX_LEVELS};
    use terraingen::export::bundle::{Artifact, ExportOptions};
    let library = terraingen::TileLibrary::default();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    let spec = |count: usize, levels: usize| BatchSpec {
        count,
        seed: 1,
        levels,
        artifacts: vec![Artifact::Obj],
        options: ExportOptions::default(),
        config: terraingen::Config::default(),
    };
    for (count, levels, what, limit) in [
        (usize::MAX, 1, "count", MAX_COUNT),
        (MAX_COUNT + 1, 1, "count", MAX_COUNT),
        (10, MAX_LEVELS + 1, "levels", MAX_LEVELS),
        (10, usize::MAX, "levels", MAX_LEVELS),
    ] {
        let e = Batch::new(&library, spec(count, levels), Shard::ALL, &out)
            .err()
            .expect("refused");
        let text = e.to_string();
        let value = if what == "count" { count } else { levels };
        assert!(
            matches!(e, terraingen::Error::TooLarge { .. })
                && text.contains(&format!("{what} = {value}"))
                && text.contains(&limit.to_string()),
            "{text}"
        );
        assert!(!out.exists(), "nothing made");
    }
}

/// Resuming removes the temporaries a killed run left for the terrains it redoes, through
/// the one shared clean-up: a leftover of terrain 1 goes, an unrelated hidden file stays.
#[test]
fn resume_removes_leftover_temporaries_of_redone_terrains() {
    let dir = tempfile::tempdir().unwrap();
    batch(dir.path(), "b", &[]);
    let b = dir.path().join("b");
    std::fs::remove_file(b.join("terrain_000001.obj")).unwrap();
    let leftover = b.join(".terrain_000001.obj.tmp-4000000-0-1");
    std::fs::write(&leftover, "torn").unwrap();
    std::fs::write(b.join(".keep"), "mine").unwrap();
    batch(dir.path(), "b", &[]);
    assert!(!leftover.exists());
    assert!(b.join(".keep").exists() && b.join("terrain_000001.obj").exists());
}
