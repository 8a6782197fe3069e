//! Fuzz tier for the library: seeded mutations of configs (RON text and values) and of tile
//! families (RON files in a temporary folder), run through parsing, validation, tile loading,
//! generation, meshing, the maps and the site search. Every case must end in `Ok` or in an
//! [`Error`] with a message, never in a panic, and within a generous time bound (each case runs
//! on its own thread with a deadline). A valid config must never produce non-finite geometry.
//!
//! `cargo test --release --test fuzz` runs [`DEFAULT_CASES`] cases of each kind; the ignored
//! `fuzz_long` reads `TERRAINGEN_FUZZ_CASES` (default 5000) for CI's longer budget. A failing
//! case prints its seed and input, so it can be turned into a regression test.

use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::OnceLock;
use std::time::Duration;

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use terraingen::maps::{ElevationMap, VoxelGrid};
use terraingen::sites::find_sites;
use terraingen::{Config, Error, Generator, TileLibrary};

/// Cases of each kind in the default tier.
const DEFAULT_CASES: usize = 150;

/// Per-case hang guard (release builds run a case in milliseconds).
const DEADLINE: Duration = Duration::from_secs(120);

fn library() -> &'static TileLibrary {
    static LIB: OnceLock<TileLibrary> = OnceLock::new();
    LIB.get_or_init(TileLibrary::default)
}

/// Numbers a hostile user would try.
const NASTY: &[&str] = &[
    "0",
    "-0.0",
    "-1",
    "-1e300",
    "1e300",
    "1e-300",
    "NaN",
    "inf",
    "-inf",
    "1e12",
    "18446744073709551615",
    "4294967296",
    "65536",
    "1000000",
    "0.001",
    "3",
    "257",
];

/// Runs `f` on its own thread; panics (failing the test) with `what` if it panics or does not
/// finish within [`DEADLINE`].
fn guarded<T: Send + 'static>(what: String, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(AssertUnwindSafe(f));
        let _ = tx.send(r);
    });
    match rx.recv_timeout(DEADLINE) {
        Ok(Ok(v)) => v,
        Ok(Err(_)) => panic!("case panicked: {what}"),
        Err(_) => panic!("case ran over {DEADLINE:?}: {what}"),
    }
}

/// `Ok`, or an error whose message (and every message of its source chain) is non-empty.
fn check_error<T>(r: &Result<T, Error>, what: &str) {
    if let Err(e) = r {
        let mut cur: Option<&dyn std::error::Error> = Some(e);
        while let Some(c) = cur {
            assert!(!c.to_string().trim().is_empty(), "empty message: {what}");
            cur = c.source();
        }
    }
}

/// Replaces a few numbers of `text` with nasty ones, or deletes, duplicates or inserts a
/// slice of it.
fn mutate_text(rng: &mut ChaCha8Rng, text: &str) -> String {
    let mut s = text.to_string();
    for _ in 0..rng.random_range(1..=2) {
        let numbers: Vec<(usize, usize)> = number_spans(&s);
        match rng.random_range(0..10) {
            0..=6 if !numbers.is_empty() => {
                let (a, b) = *numbers.choose(rng).expect("not empty");
                let with = *NASTY.choose(rng).expect("not empty");
                s.replace_range(a..b, with);
            }
            7 if !s.is_empty() => {
                let a = rng.random_range(0..s.len());
                let b = (a + rng.random_range(1..20)).min(s.len());
                if s.is_char_boundary(a) && s.is_char_boundary(b) {
                    s.replace_range(a..b, "");
                }
            }
            8 if !s.is_empty() => {
                let a = rng.random_range(0..s.len());
                let b = (a + rng.random_range(1..40)).min(s.len());
                if s.is_char_boundary(a) && s.is_char_boundary(b) {
                    let dup = s[a..b].to_string();
                    s.insert_str(b, &dup);
                }
            }
            _ => {
                let at = rng.random_range(0..=s.len());
                if s.is_char_boundary(at) {
                    let junk = ["(", ")", ",", "\"", "Some(", "None", "[", "]", "é", "\0"];
                    s.insert_str(at, junk.choose(rng).expect("not empty"));
                }
            }
        }
    }
    s
}

/// Byte spans of the numeric literals in `s`.
fn number_spans(s: &str) -> Vec<(usize, usize)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric());
        if starts {
            let a = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.' || b[j] == b'e') {
                j += 1;
            }
            out.push((a, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// A small config, to keep valid cases fast.
fn small_config() -> Config {
    Config {
        grid: (4, 3),
        ..Config::default()
    }
}

/// A nasty float (huge, tiny, negative, non-finite or zero), or a third of the time a modest
/// one, so that some mutated configs stay valid and reach generation.
fn nasty_f64(rng: &mut ChaCha8Rng) -> f64 {
    if rng.random_bool(0.33) {
        return *[0.05, 0.2, 0.5, 1.0, 1.5, 3.0]
            .choose(rng)
            .expect("not empty");
    }
    *[
        0.0,
        -0.0,
        -1.0,
        -1e300,
        1e300,
        1e-300,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e12,
        1e6,
        1001.0,
        0.001,
        0.5,
        3.0,
    ]
    .choose(rng)
    .expect("not empty")
}

/// Sets one value of `c` to something nasty (or swaps a range).
fn mutate_value(rng: &mut ChaCha8Rng, c: &mut Config) {
    let x = nasty_f64(rng);
    let o = c.overhangs.get_or_insert_with(Default::default);
    match rng.random_range(0..30) {
        0 => c.tile_size = x,
        1 => c.ground_bottom = x,
        2 => c.border = Some(x),
        3 => c.max_riser = Some(x),
        4 => c.connectivity.spacing = x,
        5 => c.connectivity.quantum = x,
        6 => c.connectivity.tolerance = rng.random_range(0..3000),
        7 => c.wfc.budget_growth = x,
        8 => c.wfc.max_attempts = *[0, 1, 1001, u32::MAX].choose(rng).expect("not empty"),
        9 => c.sites.radius = x,
        10 => c.sites.flatness = x,
        11 => c.sites.standing_clearance = x,
        12 => c.sites.count = *[0, 1, 10_001, usize::MAX].choose(rng).expect("not empty"),
        13 => o.density = x,
        14 => o.clearance = (o.clearance.1, x),
        15 => o.thickness = (x, o.thickness.1),
        16 => o.ceiling_size = (o.ceiling_size.1, o.ceiling_size.0),
        17 => o.beam_length.1 = x,
        18 => o.beam_width.0 = x,
        19 => o.plate_size.1 = x,
        20 => o.max_tilt_deg = x,
        21 => o.opening = (x, x),
        22 => o.gap = x,
        23 => o.tries = *[0, 1, 10_001, u32::MAX].choose(rng).expect("not empty"),
        24 => o.kinds.beam = x,
        25 => {
            let p = o.passability.get_or_insert_with(Default::default);
            match rng.random_range(0..4) {
                0 => p.clearance = x,
                1 => p.width = x,
                2 => p.max_step = x,
                _ => p.resolution = x,
            }
        }
        26 => {
            let big = [0, 1, 2, 1_000_001, usize::MAX, 1 << 32];
            c.grid = (*big.choose(rng).expect("not empty"), rng.random_range(1..4));
        }
        27 => {
            c.family_weights.insert("flat".into(), x);
        }
        28 => c.wfc.backtrack_budget = *[0, 1, u64::MAX].choose(rng).expect("not empty"),
        _ => c.overhangs = None,
    }
}

/// Runs the library pipeline on `config`; a valid config must give finite geometry.
fn run_pipeline(config: &Config, what: &str) -> Result<(), Error> {
    let lib = library();
    let generator = Generator::new(lib, config)?;
    let terrain = generator.generate(7)?;
    let mesh = terrain.to_mesh();
    for (name, m) in mesh.objects() {
        assert!(
            m.vertices.iter().all(|v| v.is_finite()),
            "a valid config gave non-finite {name} vertices: {what}"
        );
    }
    let ext = terrain.extent();
    // coarse rasters keep big (valid) terrains fast; the budgets are tested on their own
    let res = (ext.max_element() / 64.0).max(0.05);
    let maps = ElevationMap::new(&terrain, res)?;
    assert!(maps.floor.data.iter().all(|v| v.is_finite()), "{what}");
    VoxelGrid::new(&terrain, res.max(0.2))?;
    if ext.max_element() <= 200.0 {
        find_sites(&terrain, &config.sites)?;
    }
    Ok(())
}

/// Cases that ran the whole pipeline to `Ok` (config, family), so a test can check that the
/// mutations still reach generation.
static REACHED: [AtomicUsize; 2] = [AtomicUsize::new(0), AtomicUsize::new(0)];

fn config_case(seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut config = small_config();
    let text_mode = rng.random_bool(0.5);
    let (what, parsed) = if text_mode {
        let text = mutate_text(&mut rng, &config.to_ron());
        let what = format!("config seed {seed}, RON:\n{text}");
        (what, Config::from_ron(&text, "fuzz.ron"))
    } else {
        for _ in 0..rng.random_range(0..=2) {
            mutate_value(&mut rng, &mut config);
        }
        let what = format!("config seed {seed}, value: {config:?}");
        let r = config.validate().map(|()| config);
        (what, r)
    };
    check_error(&parsed, &what);
    let Ok(config) = parsed else { return };
    let w2 = what.clone();
    let r = guarded(what, move || run_pipeline(&config, &w2));
    check_error(&r, "pipeline");
    if r.is_ok() {
        REACHED[0].fetch_add(1, Ordering::Relaxed);
    }
}

/// Small families of each ground kind, to mutate.
const FAMILIES: &[&str] = &[
    r#"Family(name: "step", params: {"r": [0.1, 0.2], "h": [0, 0.2]}, rotations: [0, 90, 180, 270],
    ground: Raster(cells: 4, height: "h + if(u > 0.5, r, 0)"))"#,
    r#"Family(name: "flat", params: {"h": [0, 0.1, 0.2]}, ground: Raster(cells: 1, height: "h"))"#,
    r#"Family(name: "bump", params: {"a": [0.05]}, mirror: true, rotations: [0, 90],
    ground: Heightfield(cells: 8, height: "a * noise(u * 4, v * 4, 1) * smoothstep(0, 0.2, border(u, v))"))"#,
    r#"Family(name: "ramp", params: {"rise": [0.2, 0.4]}, when: "rise < 1", rotations: [0, 180],
    ground: Planar(pieces: [Piece(footprint: [(0, 0), (1, 0), (1, 1), (0, 1)], height: "rise * u")]))"#,
];

fn family_case(seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dir = tempfile::tempdir().expect("temp dir");
    let mut listing = String::new();
    let mutated = rng.random_range(0..FAMILIES.len() + 2);
    for (k, base) in FAMILIES.iter().enumerate() {
        let text = if k == mutated {
            mutate_text(&mut rng, base)
        } else {
            base.to_string()
        };
        std::fs::write(dir.path().join(format!("f{k}.ron")), &text).expect("write family");
        listing.push_str(&text);
        listing.push('\n');
    }
    let what = format!("family seed {seed}:\n{listing}");
    let path = dir.path().to_path_buf();
    let w2 = what.clone();
    let r = guarded(what, move || -> Result<(), Error> {
        let lib = TileLibrary::load(&path)?;
        let config = Config {
            grid: (3, 3),
            spawn: None,
            ..Config::default()
        };
        let generator = Generator::new(&lib, &config)?;
        let terrain = generator.generate(3)?;
        let mesh = terrain.to_mesh();
        assert!(
            mesh.ground.vertices.iter().all(|v| v.is_finite()),
            "non-finite ground: {w2}"
        );
        Ok(())
    });
    check_error(&r, "families");
    if r.is_ok() {
        REACHED[1].fetch_add(1, Ordering::Relaxed);
    }
}

fn run(cases: usize, first_seed: u64) {
    let before = REACHED.each_ref().map(|r| r.load(Ordering::Relaxed));
    for k in 0..cases as u64 {
        config_case(first_seed + k);
        family_case(first_seed + k);
    }
    let reached = [0, 1].map(|i| REACHED[i].load(Ordering::Relaxed) - before[i]);
    eprintln!("{cases} cases of each kind; whole pipeline Ok: {reached:?}");
    // the mutations must leave enough inputs valid to exercise generation, not only parsing
    assert!(
        reached.iter().all(|&n| n * 10 >= cases),
        "only {reached:?} of {cases} cases reached generation"
    );
}

#[test]
fn fuzz_configs_and_families() {
    run(DEFAULT_CASES, 0);
}

/// The longer tier: `TERRAINGEN_FUZZ_CASES` cases of each kind (default 5000), on seeds after
/// the default tier's.
#[test]
#[ignore = "long fuzz tier; CI runs it with TERRAINGEN_FUZZ_CASES"]
fn fuzz_long() {
    let cases = std::env::var("TERRAINGEN_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5000);
    run(cases, 1_000_000);
}
