//! Prints the paper's table for a preset: `cargo run --release -p strut-eval --example table -- gao2007 20`.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let preset = args.get(1).map_or("gao2007", String::as_str);
    let n: u64 = args.get(2).map_or(Ok(20), |s| s.parse())?;
    let sim = strut_sim::SimConfig::preset(preset)?;
    let seeds: Vec<u64> = (0..n).collect();
    let t0 = std::time::Instant::now();
    let table = strut_eval::paper_table(&sim, &seeds, 1000)?;
    println!("{table}");
    eprintln!("({:.1} s)", t0.elapsed().as_secs_f64());
    Ok(())
}
