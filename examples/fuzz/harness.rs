//! The input fuzzer's cases and oracle: every kind of file dexplan reads (scenario, suite,
//! contact sequences, plan, finger URDF, model, results, dataset) is mutated from a real seed
//! file, fed to the loader and the first computation a command runs on it, and the outcome
//! classified. Used by `examples/fuzz/main.rs` (the full campaign) and `tests/behaviour/input_fuzz.rs`
//! (a bounded number of cases in CI).

use dexplan::campaign::Campaign;
use dexplan::commands::planning::{EvaluateManyOptions, evaluate_many};
use dexplan::commands::simulation::load_plan;
use dexplan::inspect::InspectReport;
use dexplan::learn::net::NetConfig;
use dexplan::learn::tasks::{BASE_SCENARIO, SC_ONLY, composite_task};
use dexplan::learn::{CollectSettings, Dataset, TrainSettings, collect, load_guide, train};
use dexplan::plan::Problem;
use dexplan::plan::mcts::{MctsSettings, Search};
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use dexplan::scenario::{Loaded, Scenario, Suite};
use dexplan::sim::{Backend, Scene};
use dexplan::suite::{SuiteOptions, read_results, run_suite};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

/// A kind of file dexplan reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Format {
    /// A scenario (TOML).
    Scenario,
    /// A suite (TOML).
    Suite,
    /// A file of contact sequences (`evaluate --sequences`).
    Sequences,
    /// A plan file (JSON, `execute`).
    Plan,
    /// A finger URDF named by a scenario.
    Urdf,
    /// A model file (JSON, `--model`).
    Model,
    /// A suite's results (JSON lines, resume).
    Results,
    /// A dataset (JSON lines, `train`).
    Dataset,
    /// A campaign file (TOML, `campaign`).
    Campaign,
}

/// Every format, in report order.
pub const FORMATS: [Format; 9] = [
    Format::Scenario,
    Format::Suite,
    Format::Sequences,
    Format::Plan,
    Format::Urdf,
    Format::Model,
    Format::Results,
    Format::Dataset,
    Format::Campaign,
];

impl Format {
    /// The name used on the command line and in the report.
    pub fn name(self) -> &'static str {
        match self {
            Format::Scenario => "scenario",
            Format::Suite => "suite",
            Format::Sequences => "sequences",
            Format::Plan => "plan",
            Format::Urdf => "urdf",
            Format::Model => "model",
            Format::Results => "results",
            Format::Dataset => "dataset",
            Format::Campaign => "campaign",
        }
    }

    /// The format named `name`.
    pub fn parse(name: &str) -> Option<Self> {
        FORMATS.into_iter().find(|f| f.name() == name)
    }

    /// What an input of this format goes through (the command it stands for).
    pub fn what(self) -> &'static str {
        match self {
            Format::Scenario => {
                "loaded, inspected, built on every backend (`inspect`, `run`); a goal-only one's \
                 candidate motions made and the first built"
            }
            Format::Suite => "loaded (`suite`)",
            Format::Sequences => {
                "every line checked, then each scored by the ADMM on S (`evaluate --sequences`)"
            }
            Format::Plan => {
                "loaded and checked step by step against S (`execute`, before simulating)"
            }
            Format::Urdf => {
                "named by S's `[fingers] model`: loaded, inspected, built on every backend"
            }
            Format::Model => {
                "loaded, checked against a composite task, one guided search evaluation (`--model`)"
            }
            Format::Results => "read for resuming (`suite`)",
            Format::Dataset => "loaded and trained on for one epoch of a small net (`train`)",
            Format::Campaign => {
                "loaded, its first and last variants drawn and built (`campaign`; a variant \
                 that cannot be built is a line of its own, not an error)"
            }
        }
    }

    /// The file a case of this format is written to.
    fn file_name(self) -> &'static str {
        match self {
            Format::Scenario => "case.toml",
            Format::Suite => "suite.toml",
            Format::Sequences => "sequences.txt",
            Format::Plan => "plan.json",
            Format::Urdf => "finger.urdf",
            Format::Model => "model.json",
            Format::Results => "results.jsonl",
            Format::Dataset => "data.jsonl",
            Format::Campaign => "campaign.toml",
        }
    }
}

thread_local! {
    /// Whether this thread is inside [`Fuzzer::run`] (a panic there is a finding, not a bug
    /// of the fuzzer).
    static IN_CASE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// A panic hook that stays quiet for panics inside a case (they are reported as findings) and
/// prints any other, so that a bug of the fuzzer itself is seen.
pub fn quiet_in_cases() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !IN_CASE.with(|c| c.get()) {
            default(info)
        }
    }));
}

/// How dexplan met one input.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Refused with an error naming the file and the field or line (the message).
    Refused(String),
    /// Accepted, and what was computed from it is finite.
    Accepted,
    /// A panic (its message).
    Panic(String),
    /// Accepted with non-finite numbers in what was computed from it (where).
    Silent(String),
    /// Refused with a message that names no file or no field or line (the message).
    Vague(String),
}

/// The seed files and the fixed cases of every format, and the folder cases are written to.
pub struct Fuzzer {
    dir: PathBuf,
    seeds: Vec<(Format, String)>,
    corpus: Vec<(Format, String)>,
    composite: Problem,
}

/// A file of the repository.
fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The sequences of S's plan and of a slide with one finger (both fit the task).
const SEQUENCES: &str = "3,4 3,0 3,5 3,5 3,5 3,5\n# a comment\n3,0 3,0 3,0 3,0 3,0 3,0\n";

impl Fuzzer {
    /// Makes the seed files in `dir`: the shipped scenarios, suite and finger, a plan of S, a
    /// suite's results, a small collected dataset and a model trained on it.
    pub fn new(dir: &Path) -> Self {
        std::fs::create_dir_all(dir).expect("fuzz folder");
        let mut seeds = Vec::new();
        for name in ["S", "L", "R", "P", "SC"] {
            let text = read(&repo(&format!("scenarios/primitives/{name}.toml")));
            seeds.push((Format::Scenario, text));
        }
        for name in ["sc_composite", "sc_collect"] {
            let text = read(&repo(&format!("scenarios/learning/{name}.toml")));
            seeds.push((Format::Scenario, text));
        }
        for name in ["turn180", "tilt90", "lift_place", "turn_slide"] {
            let text = read(&repo(&format!("scenarios/goals/{name}.toml")));
            seeds.push((Format::Scenario, text));
        }
        let s = repo("scenarios/primitives/S.toml");
        let l = repo("scenarios/primitives/L.toml");
        seeds.push((
            Format::Suite,
            format!("name = \"two\"\nscenarios = [{s:?}, {l:?}]\n"),
        ));
        seeds.push((Format::Sequences, SEQUENCES.into()));
        let problem = Scenario::load(&s).expect("S loads").problem;
        let seq = ContactSequence::parse("3,4 3,0 3,5 3,5 3,5 3,5", 2).expect("a sequence");
        let plan = score_sequence(&problem, &seq).expect("S's plan scores");
        seeds.push((Format::Plan, serde_json::to_string_pretty(&plan).unwrap()));
        seeds.push((Format::Urdf, read(&repo("assets/finger.urdf"))));
        seeds.push((Format::Results, results_seed(dir, &s)));
        let (data, model) = learning_seeds(dir);
        seeds.push((Format::Dataset, data));
        seeds.push((Format::Model, model));
        let suite = repo("scenarios/primitives/suite.toml");
        seeds.push((
            Format::Campaign,
            read(&repo("scenarios/campaigns/table2.toml"))
                .replace("../primitives/suite.toml", &suite.to_string_lossy()),
        ));
        seeds.push((
            Format::Campaign,
            format!(
                "base = {s:?}\ncount = 3\n[task]\nstart_yaw_deg = {{ values = [0, 45] }}\n\
                 base_shift_m = [-0.01, 0.01]\n[world]\nmass_factor = [0.9, 1.1]\n\
                 mu_ground_factor = [0.8, 1.2]\ncontact_hz = [50, 200]\n"
            ),
        ));
        let composite =
            composite_task(&repo(BASE_SCENARIO), SC_ONLY, 1, 0).expect("a composite task");
        Self {
            dir: dir.to_path_buf(),
            corpus: corpus(&seeds),
            seeds,
            composite,
        }
    }

    /// The seed files of `format` as they are (each must be accepted).
    pub fn seeds(&self, format: Format) -> Vec<String> {
        self.seeds
            .iter()
            .filter(|(f, _)| *f == format)
            .map(|(_, t)| t.clone())
            .collect()
    }

    /// Fixed cases of `format` (the ones a fuzzer found before), run ahead of the mutations.
    pub fn corpus(&self, format: Format) -> Vec<String> {
        self.corpus
            .iter()
            .filter(|(f, _)| *f == format)
            .map(|(_, t)| t.clone())
            .collect()
    }

    /// Case `case` of `format`: a seed file with one to three mutations, the same every time.
    pub fn input(&self, format: Format, case: u64) -> String {
        let mut rng = ChaCha8Rng::seed_from_u64(case.wrapping_mul(16) + format as u64);
        let seeds: Vec<&String> = self
            .seeds
            .iter()
            .filter(|(f, _)| *f == format)
            .map(|(_, t)| t)
            .collect();
        let mut text = seeds[rng.gen_range(0..seeds.len())].clone();
        for _ in 0..rng.gen_range(1..=3) {
            text = mutate(format, &text, &mut rng);
        }
        text
    }

    /// Feeds `text` as a file of `format` to dexplan and classifies the outcome.
    pub fn run(&self, format: Format, text: &str) -> Verdict {
        let file = self.dir.join(format.file_name());
        std::fs::write(&file, text).expect("case written");
        IN_CASE.with(|c| c.set(true));
        let outcome = catch_unwind(AssertUnwindSafe(|| self.feed(format, &file)));
        IN_CASE.with(|c| c.set(false));
        match outcome {
            Err(payload) => Verdict::Panic(panic_message(payload.as_ref())),
            Ok(Ok(computed)) => match non_finite(&computed) {
                Some(at) => Verdict::Silent(at),
                None => Verdict::Accepted,
            },
            Ok(Err(message)) => {
                let names_file = message.contains(format.file_name());
                if names_file && names_a_field(&message, format.file_name()) {
                    Verdict::Refused(message)
                } else {
                    Verdict::Vague(message)
                }
            }
        }
    }

    /// What a command does first with such a file; the debug text of what it computed, or the
    /// error's message.
    fn feed(&self, format: Format, file: &Path) -> Result<String, String> {
        let s = repo("scenarios/primitives/S.toml");
        match format {
            Format::Scenario => scenario_case(file),
            Format::Suite => Suite::load(file).map(|s| format!("{s:?}")).map_err(text),
            Format::Sequences => evaluate_many(
                &EvaluateManyOptions {
                    scenario: s,
                    sequences: file.to_path_buf(),
                },
                &mut |_| {},
            )
            .map(|r| format!("{r:?}"))
            .map_err(text),
            Format::Plan => load_plan(&s, file)
                .map(|(_, p)| format!("{p:?}"))
                .map_err(text),
            Format::Urdf => {
                let scenario = self.dir.join("urdf-case.toml");
                let body = read(&s);
                std::fs::write(
                    &scenario,
                    format!("{body}\n[fingers]\nmodel = \"finger.urdf\"\n"),
                )
                .expect("case written");
                scenario_case(&scenario)
            }
            Format::Model => {
                let learned = load_guide(file, &[&self.composite]).map_err(text)?;
                let settings = MctsSettings {
                    budget: 1,
                    ..self.composite.settings().mcts.clone()
                };
                let outcome = Search::new(&self.composite, &learned, settings).run();
                Ok(format!("{:?}", outcome.status))
            }
            Format::Results => read_results(file).map(|r| format!("{r:?}")).map_err(text),
            Format::Campaign => {
                let c = Campaign::load(file).map_err(text)?;
                let drawn: Vec<String> = [0, c.len() - 1]
                    .iter()
                    .map(|&i| match c.variant(i) {
                        Ok(v) => format!("{:?}", v.params),
                        Err(e) => format!("variant {i} cannot be built: {e}"),
                    })
                    .collect();
                Ok(drawn.join("; "))
            }
            Format::Dataset => {
                let data = Dataset::load(file).map_err(text)?;
                let model = train(&[data], &small_training(), &mut |_| {}).map_err(text)?;
                Ok(format!("{:?}", model.info))
            }
        }
    }
}

/// Loads a scenario, inspects it and builds it on every backend of the build.
fn scenario_case(file: &Path) -> Result<String, String> {
    let scenario = match Loaded::load(file).map_err(text)? {
        Loaded::Motion(s) => *s,
        // A goal-only file: its candidate motions (or why none), the first one built.
        Loaded::Goal(goal) => {
            let candidates = goal.candidates();
            let Some(first) = candidates.as_ref().ok().and_then(|c| c.first()) else {
                return Ok(format!("{:?} {candidates:?}", goal.goal));
            };
            let s = goal.scenario(first).map_err(text)?;
            return Ok(format!(
                "{candidates:?} {:?}",
                InspectReport::new(&s.problem)
            ));
        }
    };
    let report = InspectReport::new(&scenario.problem);
    let scene = Scene::of(scenario.task());
    for backend in Backend::available() {
        backend.build(&scene, &scenario.sim).map_err(text)?;
    }
    Ok(format!("{report:?}"))
}

fn text(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The training settings of the dataset cases and the model seed: one epoch of a small net.
fn small_training() -> TrainSettings {
    TrainSettings {
        epochs: 1,
        batch: 64,
        net: NetConfig {
            recurrent: 8,
            trunk: vec![16],
            classifier: vec![16],
            dropout: 0.1,
        },
        ..TrainSettings::default()
    }
}

/// The results of a suite of S, as its file.
fn results_seed(dir: &Path, s: &Path) -> String {
    let out = dir.join("seed-suite");
    let _ = std::fs::remove_dir_all(&out);
    let options = SuiteOptions {
        backend: Backend::Rapier,
        threads: 1,
        out: out.clone(),
        record: false,
        model: None,
    };
    run_suite(
        &[s.to_path_buf()],
        &dexplan::plan::policy::Uniform,
        &options,
        &mut |_| {},
    )
    .expect("the seed suite runs");
    read(&out.join("results.jsonl"))
}

/// A dataset of three small self-play searches and a model trained on it, as their files.
fn learning_seeds(dir: &Path) -> (String, String) {
    let data = dir.join("seed-data.jsonl");
    let settings = CollectSettings {
        scenario: repo(BASE_SCENARIO),
        tasks: 3,
        segments: 1,
        max_segments: 0,
        primitives: Vec::new(),
        budget: 4,
        seed: 5,
        temperature: 0.1,
        model: None,
        paths: false,
    };
    collect(&settings, &data, 1, true, &mut |_| {}).expect("seed data collected");
    let dataset = Dataset::load(&data).expect("seed data loads");
    let model = train(&[dataset], &small_training(), &mut |_| {}).expect("seed model trains");
    let path = dir.join("seed-model.json");
    model.save(&path).expect("seed model saved");
    (read(&data), read(&path))
}

/// The cases a fuzzer found against earlier versions (issue 20), as fixed inputs.
fn corpus(seeds: &[(Format, String)]) -> Vec<(Format, String)> {
    let seed = |f: Format| seeds.iter().find(|(g, _)| *g == f).unwrap().1.clone();
    let s = seed(Format::Scenario);
    let mut cases = Vec::new();
    for extra in [
        "[motion]\nstatic_steps = 10000000\n",
        "[object]\nmass_kg = 1e308\n",
        "[motion]\ndt_s = 5e-324\n",
        "[fingers]\ntip_radius_m = 1e308\n",
        "[sim]\nsettle_s = 1000.0\n",
        "[object]\nmass_kg = nan\n",
    ] {
        cases.push((Format::Scenario, merge_toml(&s, extra)));
    }
    let urdf = seed(Format::Urdf);
    for (from, to) in [("radius=\"", "radius=\"-"), ("length=\"", "length=\"-")] {
        cases.push((Format::Urdf, urdf.replacen(from, to, 1)));
    }
    cases.push((Format::Urdf, urdf.replacen("ixx=\"", "ixx=\"-", 1)));
    cases.push((Format::Urdf, urdf.replacen("effort=\"", "effort=\"-", 1)));
    let model: Value = serde_json::from_str(&seed(Format::Model)).unwrap();
    for (pointer, value) in [
        ("/info/fingers", Value::from(i64::MAX)),
        ("/info/regions", Value::from(i64::MAX)),
        ("/info/training/net/recurrent", Value::from(i64::MAX)),
    ] {
        let mut m = model.clone();
        if let Some(v) = m.pointer_mut(pointer) {
            *v = value;
        }
        cases.push((Format::Model, m.to_string()));
    }
    let plan: Value = serde_json::from_str(&seed(Format::Plan)).unwrap();
    for (pointer, value) in [
        (
            "/steps/2/fingers/0/force",
            Value::from(vec![1e308, 0.0, 0.0]),
        ),
        ("/steps/0/fingers/0/region", Value::from(9)),
        (
            "/steps/1/desired/quaternion_wxyz",
            Value::from(vec![0.0; 4]),
        ),
        ("/mode_steps", Value::from(7)),
    ] {
        let mut p = plan.clone();
        if let Some(v) = p.pointer_mut(pointer) {
            *v = value;
        }
        cases.push((Format::Plan, p.to_string()));
    }
    let data = seed(Format::Dataset);
    let mut lines: Vec<String> = data.lines().map(String::from).collect();
    if let Ok(mut task) = serde_json::from_str::<Value>(&lines[1]) {
        if let Some(v) = task.pointer_mut("/samples/0/legal/0") {
            *v = Value::from(200);
        }
        lines[1] = task.to_string();
    }
    cases.push((Format::Dataset, lines.join("\n") + "\n"));
    let results = seed(Format::Results);
    cases.push((
        Format::Results,
        format!("{results}{}", &results[..results.len() / 2]),
    ));
    cases
}

/// `base` with the tables of `extra` merged over it.
fn merge_toml(base: &str, extra: &str) -> String {
    let mut table: toml::Table = toml::from_str(base).unwrap();
    let more: toml::Table = toml::from_str(&extra.replace("nan", "0.5")).unwrap();
    for (k, v) in more {
        match (table.get_mut(&k), v) {
            (Some(toml::Value::Table(t)), toml::Value::Table(m)) => t.extend(m),
            (_, v) => {
                table.insert(k, v);
            }
        }
    }
    let text = toml::to_string(&table).unwrap();
    if extra.contains("nan") {
        text.replace("mass_kg = 0.5", "mass_kg = nan")
    } else {
        text
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".into()
    }
}

/// Where a debug text holds a NaN or an infinity (its context), if it does; quoted strings
/// (names, sequences as text) are not numbers and are passed over.
fn non_finite(debug: &str) -> Option<String> {
    let debug = &without_strings(debug);
    for word in ["NaN", "inf"] {
        for (i, _) in debug.match_indices(word) {
            let before = debug[..i].chars().next_back();
            let after = debug[i + word.len()..].chars().next();
            let boundary = |c: Option<char>| c.is_none_or(|c| !c.is_alphanumeric() && c != '_');
            if boundary(before) && boundary(after) {
                let from = debug[..i]
                    .char_indices()
                    .rev()
                    .nth(60)
                    .map_or(0, |(k, _)| k);
                return Some(debug[from..(i + word.len())].to_string());
            }
        }
    }
    None
}

/// `debug` with the contents of its quoted strings blanked out.
fn without_strings(debug: &str) -> String {
    let mut out = String::with_capacity(debug.len());
    let (mut quoted, mut escaped) = (false, false);
    for c in debug.chars() {
        match (quoted, escaped, c) {
            (true, false, '\\') => escaped = true,
            (true, true, _) => escaped = false,
            (_, false, '"') => {
                quoted = !quoted;
                out.push(c);
            }
            (true, false, _) => {}
            (false, _, _) => out.push(c),
        }
    }
    out
}

/// A message names a field, a key, an element, a parameter or a line (`file:N:` too).
fn names_a_field(message: &str, file: &str) -> bool {
    let file_line = message
        .split(&format!("{file}:"))
        .skip(1)
        .any(|rest| rest.starts_with(|c: char| c.is_ascii_digit()));
    file_line
        || ["field", "line", "`", "<", "parameter", "key", "column"]
            .iter()
            .any(|m| message.contains(m))
}

/// Numbers that break loaders: zeros, signs, extremes, subnormals, integer limits.
const NUMBERS: [&str; 20] = [
    "0",
    "-0.0",
    "-1",
    "1",
    "2",
    "0.5",
    "3",
    "255",
    "256",
    "1e-300",
    "5e-324",
    "1e308",
    "-1e308",
    "1e9",
    "-1e9",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "4294967296",
    "65536",
];

/// Texts that break loaders where a string or a number literal stands.
const LITERALS: [&str; 8] = ["nan", "inf", "-inf", "1e999", "\"\"", "\"x\"", "[]", "{}"];

/// One mutation of `text`: of its structure (TOML or JSON values) or of its characters.
fn mutate(format: Format, text: &str, rng: &mut ChaCha8Rng) -> String {
    if rng.gen_bool(0.3) {
        return mutate_text(text, rng);
    }
    match format {
        Format::Scenario | Format::Suite | Format::Campaign => toml::from_str::<toml::Value>(text)
            .ok()
            .and_then(|t| serde_json::to_value(t).ok())
            .and_then(|mut v| {
                mutate_value(&mut v, rng);
                drop_nulls(&mut v);
                toml::to_string(&v).ok()
            })
            .unwrap_or_else(|| mutate_text(text, rng)),
        Format::Plan | Format::Model => match serde_json::from_str::<Value>(text) {
            Ok(mut v) => {
                mutate_value(&mut v, rng);
                v.to_string()
            }
            Err(_) => mutate_text(text, rng),
        },
        Format::Results | Format::Dataset => mutate_lines(text, rng),
        Format::Sequences => mutate_sequences(text, rng),
        Format::Urdf => mutate_xml(text, rng),
    }
}

/// A random node of `v`: a walk from the root that stops at each level with probability 1/3.
fn pick<'v>(v: &'v mut Value, rng: &mut ChaCha8Rng) -> &'v mut Value {
    let len = match v {
        Value::Array(a) => a.len(),
        Value::Object(o) => o.len(),
        _ => 0,
    };
    if len == 0 || rng.gen_bool(1.0 / 3.0) {
        return v;
    }
    let k = rng.gen_range(0..len);
    match v {
        Value::Array(a) => pick(&mut a[k], rng),
        Value::Object(o) => pick(o.values_mut().nth(k).unwrap(), rng),
        _ => unreachable!("containers only"),
    }
}

fn mutate_value(root: &mut Value, rng: &mut ChaCha8Rng) {
    let node = pick(root, rng);
    let number = |rng: &mut ChaCha8Rng| -> Value {
        serde_json::from_str(NUMBERS[rng.gen_range(0..NUMBERS.len())]).unwrap()
    };
    *node = match std::mem::take(node) {
        Value::Number(n) => match rng.gen_range(0..4) {
            0 | 1 => number(rng),
            2 => Value::from(
                n.as_f64().unwrap_or(1.0) * [-1.0, 10.0, 1e6, 1e-6][rng.gen_range(0..4)],
            ),
            _ => Value::from("1"),
        },
        Value::String(s) => match rng.gen_range(0..4) {
            0 => Value::from(""),
            1 => Value::from("a".repeat(10_000)),
            2 => Value::from(format!("{s}/../nowhere")),
            _ => number(rng),
        },
        Value::Bool(b) => match rng.gen_bool(0.5) {
            true => Value::Bool(!b),
            false => Value::from("true"),
        },
        Value::Array(mut a) => {
            match rng.gen_range(0..5) {
                0 => a.clear(),
                1 if !a.is_empty() => {
                    a.remove(rng.gen_range(0..a.len()));
                }
                2 if !a.is_empty() => {
                    let x = a[rng.gen_range(0..a.len())].clone();
                    a.push(x);
                }
                3 if !a.is_empty() => {
                    let x = a[rng.gen_range(0..a.len())].clone();
                    a.extend(std::iter::repeat_n(x, 200));
                }
                _ => return *node = number(rng),
            }
            Value::Array(a)
        }
        Value::Object(mut o) => {
            match rng.gen_range(0..3) {
                0 if !o.is_empty() => {
                    let k = o.keys().nth(rng.gen_range(0..o.len())).unwrap().clone();
                    o.remove(&k);
                }
                1 => {
                    o.insert("unknown_field".into(), Value::from(1));
                }
                _ => return *node = Value::Array(Vec::new()),
            }
            Value::Object(o)
        }
        Value::Null => number(rng),
    };
}

/// TOML has no null: removes object entries and array elements that are.
fn drop_nulls(v: &mut Value) {
    match v {
        Value::Object(o) => {
            o.retain(|_, x| !x.is_null());
            o.values_mut().for_each(drop_nulls);
        }
        Value::Array(a) => {
            a.retain(|x| !x.is_null());
            a.iter_mut().for_each(drop_nulls);
        }
        _ => {}
    }
}

/// A character-level mutation: a cut, a deleted or repeated range, a number replaced by an
/// extreme or non-finite literal, an inserted character.
fn mutate_text(text: &str, rng: &mut ChaCha8Rng) -> String {
    if text.is_empty() {
        return "x".into();
    }
    let at = |rng: &mut ChaCha8Rng| floor_boundary(text, rng.gen_range(0..text.len()));
    match rng.gen_range(0..5) {
        0 => text[..at(rng)].to_string(),
        1 => {
            let a = at(rng);
            let b = floor_boundary(text, (a + rng.gen_range(1..50)).min(text.len()));
            format!("{}{}", &text[..a], &text[b..])
        }
        2 => {
            let a = at(rng);
            let b = floor_boundary(text, (a + rng.gen_range(1..80)).min(text.len()));
            format!("{}{}{}", &text[..b], &text[a..b], &text[b..])
        }
        3 => replace_number(text, rng),
        _ => {
            let a = at(rng);
            let c = ['"', '[', ']', '{', '}', ',', '=', '\n', '-', '.', 'é', '\0']
                [rng.gen_range(0..12)];
            format!("{}{c}{}", &text[..a], &text[a..])
        }
    }
}

fn floor_boundary(text: &str, mut i: usize) -> usize {
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Replaces one number literal of `text` by an extreme or non-finite one.
fn replace_number(text: &str, rng: &mut ChaCha8Rng) -> String {
    let bytes = text.as_bytes();
    let starts: Vec<usize> = (0..bytes.len())
        .filter(|&i| bytes[i].is_ascii_digit() && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric()))
        .collect();
    if starts.is_empty() {
        return mutate_text(&format!("{text}1"), rng);
    }
    let a = starts[rng.gen_range(0..starts.len())];
    let a = if a > 0 && bytes[a - 1] == b'-' {
        a - 1
    } else {
        a
    };
    let mut b = a + 1;
    while b < bytes.len() && (bytes[b].is_ascii_digit() || b".eE+-".contains(&bytes[b])) {
        b += 1;
    }
    let with = match rng.gen_bool(0.5) {
        true => NUMBERS[rng.gen_range(0..NUMBERS.len())],
        false => LITERALS[rng.gen_range(0..LITERALS.len())],
    };
    format!("{}{with}{}", &text[..a], &text[b..])
}

/// A mutation of a JSON-lines file: one line's values, a duplicated, dropped or swapped line,
/// or characters.
fn mutate_lines(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    if lines.is_empty() {
        return mutate_text(text, rng);
    }
    let k = rng.gen_range(0..lines.len());
    match rng.gen_range(0..4) {
        0 => {
            let line = lines[k].clone();
            lines.insert(k, line);
        }
        1 => {
            lines.remove(k);
        }
        2 => {
            let j = rng.gen_range(0..lines.len());
            lines.swap(k, j);
        }
        _ => {
            if let Ok(mut v) = serde_json::from_str::<Value>(&lines[k]) {
                mutate_value(&mut v, rng);
                lines[k] = v.to_string();
            }
        }
    }
    lines.join("\n") + "\n"
}

/// A mutation of a sequences file: a region number, a mode dropped or repeated, a separator.
fn mutate_sequences(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    if lines.is_empty() {
        return mutate_text(text, rng);
    }
    let k = rng.gen_range(0..lines.len());
    let mut modes: Vec<String> = lines[k].split(' ').map(String::from).collect();
    let m = rng.gen_range(0..modes.len());
    match rng.gen_range(0..5) {
        0 => modes[m] = format!("{},0", NUMBERS[rng.gen_range(0..NUMBERS.len())]),
        1 => {
            modes.remove(m);
        }
        2 => {
            let mode = modes[m].clone();
            modes.insert(m, mode);
        }
        3 => modes[m] = modes[m].replace(',', [";", ",,", " ", ":"][rng.gen_range(0..4)]),
        _ => return mutate_text(text, rng),
    }
    lines[k] = modes.join(" ");
    lines.join("\n") + "\n"
}

/// A mutation of a URDF: an attribute value, a deleted or repeated line, or characters.
fn mutate_xml(text: &str, rng: &mut ChaCha8Rng) -> String {
    let values: Vec<(usize, usize)> = text
        .match_indices("=\"")
        .filter_map(|(i, _)| {
            let start = i + 2;
            text[start..].find('"').map(|len| (start, start + len))
        })
        .collect();
    let mut lines: Vec<&str> = text.lines().collect();
    match rng.gen_range(0..4) {
        0 | 1 if !values.is_empty() => {
            let (a, b) = values[rng.gen_range(0..values.len())];
            let old = &text[a..b];
            let with = match rng.gen_range(0..4) {
                0 => NUMBERS[rng.gen_range(0..NUMBERS.len())].to_string(),
                1 => old
                    .split_whitespace()
                    .map(|_| NUMBERS[rng.gen_range(0..NUMBERS.len())])
                    .collect::<Vec<_>>()
                    .join(" "),
                2 => ["nan", "inf", "-0.01", "1 2", "", "x"][rng.gen_range(0..6)].to_string(),
                _ => format!("-{old}"),
            };
            format!("{}{with}{}", &text[..a], &text[b..])
        }
        2 if !lines.is_empty() => {
            let k = rng.gen_range(0..lines.len());
            lines.remove(k);
            lines.join("\n")
        }
        3 if !lines.is_empty() => {
            let k = rng.gen_range(0..lines.len());
            lines.insert(k, lines[k]);
            lines.join("\n")
        }
        _ => mutate_text(text, rng),
    }
}
