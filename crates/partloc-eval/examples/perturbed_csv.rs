//! Writes the seeded perturbed results of a BOP dataset (see `partloc_eval::perturb`):
//! `cargo run -p partloc-eval --example perturbed_csv -- DATASET SPLIT SEED OUT.csv`.

use partloc_eval::perturb::{PerturbParams, perturbed_results};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 5 {
        return Err("usage: perturbed_csv DATASET SPLIT SEED OUT.csv".into());
    }
    let ds = partloc_io::bop::BopDataset::open(&a[1], &a[2])?;
    let res = perturbed_results(&ds, &PerturbParams::default(), a[3].parse()?);
    partloc_io::bop::write_results_csv(&a[4], &res)?;
    eprintln!("{} estimates written to {}", res.len(), a[4]);
    Ok(())
}
