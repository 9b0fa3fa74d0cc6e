//! BOP datasets: models, cameras, ground truth, targets, results CSV.
