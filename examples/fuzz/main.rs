//! The input fuzzer's campaign: N mutated inputs per file format (after the seed files and
//! the fixed corpus),
//! each fed to dexplan in this process and classified; a case over 60 s ends the run as a
//! HANG, an aborted allocation (under a 4 GiB address-space limit) ends it as a CRASH, both
//! naming the case in `DIR/current`. Writes the report (Markdown) when asked.
//!
//! ```sh
//! cargo run --features mujoco --example fuzz -- --cases 10000 --report reports/fuzz.md
//! cargo run --features mujoco --example fuzz -- --format plan --case 1234   # one case again
//! ```

mod harness;

use harness::{FORMATS, Format, Fuzzer, Verdict};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A case longer than this is a hang.
const HANG: Duration = Duration::from_secs(60);

/// The address space a run may take (an allocation beyond it aborts: a CRASH).
const MEMORY_LIMIT: u64 = 4 << 30;

#[derive(Default, Clone)]
struct Tally {
    runs: usize,
    refused: usize,
    accepted: usize,
    panics: usize,
    silent: usize,
    vague: usize,
    slowest_s: f64,
    slowest_case: String,
    examples: Vec<String>,
}

struct Args {
    cases: u64,
    formats: Vec<Format>,
    report: Option<PathBuf>,
    one: Option<u64>,
    dir: PathBuf,
}

fn args() -> Result<Args, String> {
    let mut a = Args {
        cases: 1000,
        formats: FORMATS.to_vec(),
        report: None,
        one: None,
        dir: std::env::temp_dir().join(format!("dexplan-fuzz-{}", std::process::id())),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--cases" => a.cases = value()?.parse().map_err(|e| format!("--cases: {e}"))?,
            "--format" => {
                let names = value()?;
                a.formats = names
                    .split(',')
                    .map(|n| Format::parse(n).ok_or(format!("--format: unknown `{n}`")))
                    .collect::<Result<_, _>>()?;
            }
            "--report" => a.report = Some(value()?.into()),
            "--case" => a.one = Some(value()?.parse().map_err(|e| format!("--case: {e}"))?),
            "--dir" => a.dir = value()?.into(),
            other => return Err(format!("unknown argument `{other}`")),
        }
    }
    Ok(a)
}

fn main() {
    let a = match args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    limit_memory();
    harness::quiet_in_cases();
    if let Some(case) = a.one {
        let fuzzer = Fuzzer::new(&a.dir);
        for f in &a.formats {
            let input = fuzzer.input(*f, case);
            println!(
                "--- {} case {case}:\n{input}\n--- {:?}",
                f.name(),
                fuzzer.run(*f, &input)
            );
        }
        return;
    }
    let started = Instant::now();
    let halves: Vec<Vec<Format>> = vec![
        a.formats.iter().copied().step_by(2).collect(),
        a.formats.iter().copied().skip(1).step_by(2).collect(),
    ];
    let tallies: Vec<(Format, Tally)> = std::thread::scope(|scope| {
        let handles: Vec<_> = halves
            .into_iter()
            .enumerate()
            .map(|(k, formats)| {
                let dir = a.dir.join(format!("worker-{k}"));
                let cases = a.cases;
                scope.spawn(move || campaign(&dir, &formats, cases))
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let mut tallies = tallies;
    tallies.sort_by_key(|(f, _)| *f);
    let wall = started.elapsed().as_secs_f64();
    let md = report(&tallies, a.cases, wall);
    print!("{md}");
    if let Some(path) = &a.report {
        std::fs::write(path, &md).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        println!("report written to {}", path.display());
    }
    let bad: usize = tallies
        .iter()
        .map(|(_, t)| t.panics + t.silent + t.vague)
        .sum();
    std::process::exit(if bad == 0 { 0 } else { 1 });
}

/// Runs the corpus and `cases` mutations of each format with a watchdog on every case.
fn campaign(dir: &std::path::Path, formats: &[Format], cases: u64) -> Vec<(Format, Tally)> {
    let fuzzer = Fuzzer::new(dir);
    let current = Arc::new(Mutex::new(String::new()));
    let since = Arc::new(AtomicU64::new(u64::MAX));
    let clock = Instant::now();
    watchdog(dir.join("current"), current.clone(), since.clone(), clock);
    let mut out = Vec::new();
    for &format in formats {
        let mut tally = Tally::default();
        let seeds = fuzzer.seeds(format).into_iter().enumerate();
        let seeds = seeds.map(|(i, t)| (format!("seed {i}"), t));
        let corpus = fuzzer.corpus(format).into_iter().enumerate();
        let fixed = seeds.chain(corpus.map(|(i, t)| (format!("corpus {i}"), t)));
        let mutated = (0..cases).map(|c| (format!("case {c}"), fuzzer.input(format, c)));
        for (name, input) in fixed.chain(mutated) {
            let label = format!("--format {} ({name})", format.name());
            *current.lock().unwrap() = label.clone();
            std::fs::write(dir.join("current"), &label).ok();
            let t0 = Instant::now();
            since.store(clock.elapsed().as_millis() as u64, Ordering::SeqCst);
            let verdict = fuzzer.run(format, &input);
            since.store(u64::MAX, Ordering::SeqCst);
            let took = t0.elapsed().as_secs_f64();
            tally.runs += 1;
            if took > tally.slowest_s {
                tally.slowest_s = took;
                tally.slowest_case = label.clone();
            }
            let example = |what: &str, text: &str| format!("{label}: {what}: {text}");
            match verdict {
                Verdict::Refused(_) => tally.refused += 1,
                Verdict::Accepted => tally.accepted += 1,
                Verdict::Panic(m) => {
                    tally.panics += 1;
                    tally.examples.push(example("PANIC", &m));
                }
                Verdict::Silent(m) => {
                    tally.silent += 1;
                    tally.examples.push(example("SILENT", &m));
                }
                Verdict::Vague(m) => {
                    tally.vague += 1;
                    tally.examples.push(example("vague", &m));
                }
            }
        }
        eprintln!(
            "{}: {} runs, {} refused, {} accepted, {} bad",
            format.name(),
            tally.runs,
            tally.refused,
            tally.accepted,
            tally.examples.len()
        );
        out.push((format, tally));
    }
    out
}

/// Ends the process as a HANG when one case runs past [`HANG`].
fn watchdog(file: PathBuf, current: Arc<Mutex<String>>, since: Arc<AtomicU64>, clock: Instant) {
    std::thread::spawn(move || {
        loop {
            std::thread::sleep(Duration::from_secs(1));
            let start = since.load(Ordering::SeqCst);
            if start != u64::MAX
                && clock.elapsed().as_millis() as u64 - start > HANG.as_millis() as u64
            {
                let case = current.lock().unwrap().clone();
                eprintln!(
                    "HANG: {case} ran past {} s (also in {})",
                    HANG.as_secs(),
                    file.display()
                );
                std::process::exit(3);
            }
        }
    });
}

/// Caps the address space so a runaway allocation aborts instead of taking the machine.
fn limit_memory() {
    let limit = libc::rlimit {
        rlim_cur: MEMORY_LIMIT,
        rlim_max: MEMORY_LIMIT,
    };
    // SAFETY: setrlimit with a valid struct; lowering a limit cannot break this process.
    unsafe { libc::setrlimit(libc::RLIMIT_AS, &limit) };
}

fn report(tallies: &[(Format, Tally)], cases: u64, wall_s: f64) -> String {
    let mut s = String::new();
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(String::from)
        })
        .and_then(|l| l.split(':').nth(1).map(|m| m.trim().to_string()))
        .unwrap_or_else(|| "unknown CPU".into());
    let _ = writeln!(s, "# Input fuzzing\n");
    let date = jiff::Zoned::now().strftime("%Y-%m-%d");
    let _ = writeln!(
        s,
        "Measured on {date}: {cases} mutated inputs per format after the fixed corpus (the cases of issue 20), on \
         {cpu} ({} cores), {:.0} s. Regenerate: `cargo run --features mujoco --example fuzz -- \
         --cases {cases} --report reports/fuzz.md`. One case again: `… --example fuzz -- \
         --format NAME --case K`.\n",
        std::thread::available_parallelism().map_or(1, |n| n.get()),
        wall_s
    );
    let _ = writeln!(
        s,
        "Classes: refused = an error naming the file and the field or line (exit code 2 on the \
         command line); accepted = loaded and the first computation on it finite; PANIC; \
         SILENT = accepted with NaN or infinity in what was computed; vague = an error without \
         the file or without a field or line. CRASH (an aborted allocation under a 4 GiB \
         address-space limit) and HANG (a case over 60 s) would have ended the run: it \
         finished, so both are 0.\n"
    );
    let _ = writeln!(
        s,
        "What each input goes through (in one process, as the command would):\n"
    );
    for (f, _) in tallies {
        let _ = writeln!(s, "- {}: {}", f.name(), f.what());
    }
    let _ = writeln!(
        s,
        "\nEach case is a seed file (the shipped scenarios, suite and finger; a plan of S, a suite's \
         results, a small collected dataset and a model trained on it, all made at the start) \
         with one to three mutations: a value replaced by an extreme (0, −1, 5e-324, 1e308, \
         2⁶³−1, …), scaled or retyped, a string emptied or lengthened, an array emptied, cut or \
         grown by 200, a key removed or added, a line repeated, dropped or swapped, a number \
         replaced by nan/inf/1e999, the text cut, a range deleted or repeated, a character \
         inserted.\n"
    );
    let _ = writeln!(
        s,
        "| input | runs | refused (OK) | accepted | PANIC | CRASH | HANG | SILENT | vague | slowest case |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    let mut total = Tally::default();
    for (f, t) in tallies {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | 0 | 0 | {} | {} | {:.2} s |",
            f.name(),
            t.runs,
            t.refused,
            t.accepted,
            t.panics,
            t.silent,
            t.vague,
            t.slowest_s
        );
        total.runs += t.runs;
        total.refused += t.refused;
        total.accepted += t.accepted;
        total.panics += t.panics;
        total.silent += t.silent;
        total.vague += t.vague;
        total.examples.extend(t.examples.iter().cloned());
    }
    let _ = writeln!(
        s,
        "| all | {} | {} | {} | {} | 0 | 0 | {} | {} | |",
        total.runs, total.refused, total.accepted, total.panics, total.silent, total.vague
    );
    if !total.examples.is_empty() {
        let _ = writeln!(s, "\nFindings (first 40):\n");
        for e in total.examples.iter().take(40) {
            let line: String = e.chars().take(300).collect();
            let _ = writeln!(s, "- {}", line.replace('\n', " "));
        }
    }
    s
}
