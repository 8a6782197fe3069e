fn main() {
    let lib = terraingen::TileLibrary::default();
    let n: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(50);
    let seeds: u64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1);
    let cfg = terraingen::Config {
        grid: (n, n),
        overhangs: None,
        ..Default::default()
    };
    let g = terraingen::Generator::new(&lib, &cfg).unwrap();
    for seed in 0..seeds {
        let t = std::time::Instant::now();
        let s = g.solve_grid(seed);
        println!("seed {seed} {:?} {:?}", t.elapsed(), s.map(|s| s.stats));
    }
}
