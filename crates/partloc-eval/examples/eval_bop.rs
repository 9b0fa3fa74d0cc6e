//! Evaluates a results CSV and prints the report as JSON:
//! `cargo run -p partloc-eval --example eval_bop -- DATASET SPLIT RESULTS.csv [vertices|N]`.

use partloc_eval::{EvalOptions, ModelPoints, evaluate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 4 {
        return Err("usage: eval_bop DATASET SPLIT RESULTS.csv [vertices|N]".into());
    }
    let ds = partloc_io::bop::BopDataset::open(&a[1], &a[2])?;
    let res = partloc_io::bop::read_results_csv(&a[3])?;
    let points = match a.get(4).map(String::as_str) {
        None => ModelPoints::default(),
        Some("vertices") => ModelPoints::Vertices,
        Some(n) => ModelPoints::Surface {
            n: n.parse()?,
            seed: 0,
        },
    };
    let opts = EvalOptions {
        points,
        vsd: std::env::var_os("EVAL_VSD").is_some(),
        ..EvalOptions::default()
    };
    let t = std::time::Instant::now();
    let mut report = evaluate(&ds, &res, &opts)?;
    eprintln!("evaluated in {:.3} s", t.elapsed().as_secs_f64());
    eprint!("{}", partloc_eval::format_table(&report));
    if std::env::var_os("EVAL_PER_TARGET").is_none() {
        report.per_target.clear();
    }
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
