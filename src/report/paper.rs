//! The paper's published results (`reports/paper_tables.toml`, embedded), for side-by-side
//! reports.

use serde::Deserialize;
use std::collections::BTreeMap;

/// The file's text.
const PAPER_TABLES: &str = include_str!("../../reports/paper_tables.toml");

/// One row of paper Table III (untrained PVMCTS on a primitive, T = 48).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Table3Row {
    /// Average error [cm, deg].
    pub error_avg: [f64; 2],
    /// Worst error [cm, deg].
    pub error_worst: [f64; 2],
    /// Average evaluations.
    pub evals_avg: f64,
    /// Worst evaluations.
    pub evals_worst: f64,
    /// Average time [s].
    pub time_avg: f64,
    /// Worst time [s].
    pub time_worst: f64,
}

/// One row of paper Table I (random SC composites).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Table1Row {
    /// Motions in the composite.
    pub motions: usize,
    /// Trajectory length.
    #[serde(rename = "T")]
    pub t: usize,
    /// "untrained" or "trained".
    pub model: String,
    /// Tasks solved out of 20.
    pub success: usize,
    /// Errors, evaluations and times, as in Table III.
    #[serde(flatten)]
    pub metrics: Table3Row,
}

#[derive(Debug, Deserialize)]
struct Tables {
    table3: BTreeMap<String, toml::Value>,
    table1: Vec<Table1Row>,
}

/// The paper's tables.
#[derive(Debug, Clone)]
pub struct PaperTables {
    /// Table III by task name.
    pub table3: BTreeMap<String, Table3Row>,
    /// Table I rows.
    pub table1: Vec<Table1Row>,
}

impl PaperTables {
    /// Parses the embedded file.
    pub fn load() -> Self {
        let raw: Tables =
            toml::from_str(PAPER_TABLES).expect("the embedded tables parse (unit test)");
        let table3 = raw
            .table3
            .into_iter()
            .filter_map(|(k, v)| v.try_into::<Table3Row>().ok().map(|r| (k, r)))
            .collect();
        Self {
            table3,
            table1: raw.table1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_tables_parse() {
        let t = PaperTables::load();
        assert_eq!(t.table3.len(), 5);
        assert_eq!(t.table3["S"].evals_avg, 6.3);
        assert_eq!(t.table1.len(), 8);
        assert_eq!(t.table1[7].t, 192);
    }
}
