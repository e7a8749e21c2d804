//! The shipped models are one chain, as `scripts/train-model.sh` makes them: the default model
//! (`assets/models/sc_long.json`, round 2) went on from the committed round-1 model
//! (`assets/models/sc96.json`) byte for byte, kept its classifier and gate, and was collected
//! and trained on round 1's data plus a collection guided by that model. A round 1 trained
//! again without round 2 after it fails here.

use crate::common;
use dexplan::learn::Model;
use dexplan::scenario::file_digest;

#[test]
fn the_default_model_goes_on_from_the_committed_round_one_model() {
    let first_file = common::repo("assets/models/sc96.json");
    let second_file = common::repo("assets/models/sc_long.json");
    let first = Model::load(&first_file).unwrap();
    let second = Model::load(&second_file).unwrap();
    let training = &second.info.training;
    let start = training.start.as_ref().expect("round 2 records its start");
    assert_eq!(start.file, "assets/models/sc96.json");
    assert_eq!(start.sha256, file_digest(&first_file).unwrap());
    assert!(training.keep_classifier);
    assert_eq!(second.info.gate, first.info.gate);
    assert_eq!(second.info.classifier, first.info.classifier);
    assert_eq!(
        second.classifier.store().unwrap(),
        first.classifier.store().unwrap()
    );
    assert_ne!(
        second.policy_value.store().unwrap(),
        first.policy_value.store().unwrap()
    );
    // Round 2's data: round 1's file, then a collection guided by round 1's model.
    let data = &second.info.data;
    assert_eq!(data.files, ["data/sc96.jsonl", "data/long_r2.jsonl"]);
    assert_eq!(data.settings[0], first.info.data.settings[0]);
    assert_eq!(
        data.settings[1].model.as_deref(),
        Some(std::path::Path::new("assets/models/sc96.json"))
    );
    assert!(data.settings[1].paths);
}
