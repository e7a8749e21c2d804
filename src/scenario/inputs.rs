//! What a result was made from besides the code: SHA-256 digests of the scenario file (with the
//! finger model it names) and of the guiding model file. Suites and collections resume only
//! what was made from the same bytes.

use super::ScenarioFile;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::Path;

/// The digests of the files a result depends on.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Inputs {
    /// The scenario file's bytes, then those of the finger model it names (if any).
    pub scenario: String,
    /// The guiding model file's bytes (none: the untrained search).
    pub model: Option<String>,
}

impl Inputs {
    /// The inputs of `scenario` planned with the model file `model`. A scenario that cannot be
    /// read gets the digest of nothing (it fails when it is loaded); a model file that cannot
    /// be read is an error.
    pub fn of(scenario: &Path, model: Option<&Path>) -> std::io::Result<Self> {
        let mut hash = Sha256::new();
        hash.update(std::fs::read(scenario).unwrap_or_default());
        let finger_model = ScenarioFile::read(scenario)
            .ok()
            .and_then(|f| f.fingers.model)
            .map(|rel| scenario.parent().unwrap_or(Path::new(".")).join(rel));
        if let Some(file) = finger_model {
            hash.update(b"\0finger model\0");
            hash.update(std::fs::read(file).unwrap_or_default());
        }
        let model = model.map(file_digest).transpose()?;
        Ok(Self {
            scenario: hex(&hash.finalize()),
            model,
        })
    }

    /// How `earlier` differs from these inputs, in words (none when it does not).
    pub fn changed(&self, earlier: &Inputs) -> Option<&'static str> {
        if self.scenario != earlier.scenario {
            return Some("another version of its scenario file or finger model");
        }
        match (&earlier.model, &self.model) {
            (a, b) if a == b => None,
            (None, _) => Some("the untrained search (no model)"),
            (_, None) => Some("a model file (now none is given)"),
            _ => Some("another model file"),
        }
    }
}

/// The SHA-256 of a file's bytes, in hex.
pub fn file_digest(file: &Path) -> std::io::Result<String> {
    Ok(hex(&Sha256::digest(std::fs::read(file)?)))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_digest_is_sha256_of_the_bytes() {
        // The SHA-256 of "abc" (FIPS 180-2, appendix B.1).
        let dir = std::env::temp_dir().join(format!("dexplan-inputs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("abc.toml");
        std::fs::write(&file, "abc").unwrap();
        let inputs = Inputs::of(&file, Some(&file)).unwrap();
        let abc = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";
        assert_eq!(inputs.scenario, abc);
        assert_eq!(inputs.model.as_deref(), Some(abc));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
