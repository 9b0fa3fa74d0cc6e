//! Prepared model reader: must never panic (nor allocate from a corrupt length); a model it
//! accepts must save and load again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use partloc_locate::{LocateConfig, Model};

fuzz_target!(|data: &[u8]| {
    let config = LocateConfig::default();
    if let Ok(model) = Model::from_bytes(data, &config) {
        assert_eq!(model.dense_points.len(), model.dense_normals.len());
        assert_eq!(model.points.len(), model.normals.len());
        let again = Model::from_bytes(&model.to_bytes(&config), &config);
        assert!(again.is_ok());
    }
});
