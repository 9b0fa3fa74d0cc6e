//! Prepared model reader: must never panic (nor allocate from a corrupt length); a model it
//! accepts must save and load again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use partloc_locate::{LocateConfig, Model};

fuzz_target!(|data: &[u8]| {
    // The configuration of the seed (seeds/fuzz_model_file/tiny.model, written by the
    // partloc-locate test `fuzz_seed_is_current`): other configurations stop at the key check.
    let mut config = LocateConfig::default();
    config.global.ppf_step_factor = 0.5;
    if let Ok(model) = Model::from_bytes(data, &config) {
        assert_eq!(model.dense_points.len(), model.dense_normals.len());
        assert_eq!(model.points.len(), model.normals.len());
        let again = Model::from_bytes(&model.to_bytes(&config), &config);
        assert!(again.is_ok());
    }
});
