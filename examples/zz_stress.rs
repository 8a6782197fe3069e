fn main() {
    let lib = terraingen::TileLibrary::default();
    let cfg = terraingen::Config {
        grid: (100, 100),
        overhangs: None,
        ..Default::default()
    };
    let g = terraingen::Generator::new(&lib, &cfg).unwrap();
    let mut times = vec![];
    let (mut restarts, mut bt) = (0, 0);
    for seed in 0..130u64 {
        let t = std::time::Instant::now();
        let s = g.solve_grid(seed).unwrap();
        restarts += s.stats.attempts - 1;
        bt += s.stats.backtracks;
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(|a, b| a.total_cmp(b));
    println!(
        "100x100 x130: median {:.3} max {:.3} restarts {restarts} backtracks {bt}",
        times[65], times[129]
    );
}
