//! Input fuzzing, bounded for CI: the fixed corpus (the cases of issue 20) and
//! `DEXPLAN_FUZZ_CASES` (default 200) mutated inputs of every file format dexplan reads, each
//! refused with an error naming the file and the field or line, or accepted with finite
//! results; never a panic. The full campaign is `cargo run --example fuzz` (reports/fuzz.md).

#[path = "../../examples/fuzz/harness.rs"]
#[allow(dead_code)]
mod harness;

use crate::common;
use harness::{FORMATS, Fuzzer, Verdict};

#[test]
fn no_input_panics_or_is_silently_accepted() {
    let cases: u64 = std::env::var("DEXPLAN_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    let dir = common::temp_dir("fuzz-test");
    harness::quiet_in_cases();
    let fuzzer = Fuzzer::new(&dir);
    let mut bad = Vec::new();
    let mut refused = 0;
    for format in FORMATS {
        for (i, seed) in fuzzer.seeds(format).iter().enumerate() {
            let verdict = fuzzer.run(format, seed);
            assert_eq!(verdict, Verdict::Accepted, "{} seed {i}", format.name());
        }
        let corpus = fuzzer.corpus(format);
        let inputs = corpus
            .into_iter()
            .chain((0..cases).map(|c| fuzzer.input(format, c)));
        for (i, input) in inputs.enumerate() {
            let verdict = fuzzer.run(format, &input);
            match verdict {
                Verdict::Accepted => {}
                Verdict::Refused(_) => refused += 1,
                other => bad.push(format!("{} input {i}: {other:?}", format.name())),
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    assert!(refused > 0, "the mutations make bad files");
}
