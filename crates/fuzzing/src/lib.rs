//! Test-only mutational fuzzing of the input parsers (body files, agent
//! and run configurations, learner model files, checkpoints, CSV data), on
//! stable Rust: seed inputs made by the real code or kept in a small corpus
//! are mutated (bytes, text tokens, numbers, whole TOML/JSON values) by a
//! seeded RNG, and every input must be handled without a panic, within a
//! time bound and within a bound on peak live heap. Linking this crate
//! installs a counting global allocator (per thread, so tests running in
//! parallel do not disturb a measurement).
//!
//! Each target is a normal test of its crate: a fixed number of inputs in
//! CI, or, with `AUTOREACH_FUZZ_SECS=N`, as many as fit in N seconds. Input
//! `i` of seed `s` is drawn from its own RNG stream, so
//! `AUTOREACH_FUZZ_SEED=s AUTOREACH_FUZZ_ONLY=i` replays exactly that
//! input; `AUTOREACH_FUZZ_TRACE=1` prints each index before it runs (to
//! locate an input that aborts the process, e.g. an allocation failure).
//! See docs/design.md, section Fuzzing.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pub use allocation_counter;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The RNG of one input.
pub type FuzzRng = ChaCha8Rng;

/// Peak live heap allowed while one input is handled: 64 MiB. Inputs are
/// at most [`MAX_INPUT`] (128 KiB) long. The heaviest legitimate path, a
/// run configuration parsed into a TOML tree, peaked at 14 MiB (about 110
/// bytes per input byte) in two million inputs of a 10-minute run, so 64
/// MiB is 4.5 times the worst seen, while a length field trusted to
/// preallocate, a size taken from the input or a text round trip that
/// blows numbers up (the findings of this kind took 52-53 MiB) stands out
/// long before the machine's memory runs out.
pub const MAX_LIVE_BYTES: u64 = 64 << 20;

/// Longest input a mutation may produce (128 KiB): four times the largest
/// seed (a run checkpoint, about 30 KB) and twenty times a body file, so
/// huge arrays and long strings are reached.
pub const MAX_INPUT: usize = 128 << 10;

/// Wall time allowed for one input: 2 s. Seeds take well under 10 ms in a
/// release build (decode, validate and a short use of the result); 2 s is
/// two orders of magnitude above that, enough for a loaded shared machine,
/// and still catches work that grows super-linearly with the input.
pub const MAX_INPUT_TIME: Duration = Duration::from_secs(2);

/// An input still running after this long is taken as a hang: the
/// watchdog prints its index and bytes and aborts the process.
pub const HANG_ABORT: Duration = Duration::from_secs(60);

/// What went wrong with one input.
#[derive(Debug, Clone)]
pub struct Finding {
    /// Index of the input in its seed's sequence (`None`: a corpus file).
    pub index: Option<u64>,
    /// What happened (panic message, bytes, seconds).
    pub what: String,
    /// The input.
    pub input: Vec<u8>,
}

/// A finished fuzzing run.
#[derive(Debug)]
pub struct Report {
    /// Target name.
    pub target: String,
    /// The seed.
    pub seed: u64,
    /// Inputs handled (corpus files and mutants).
    pub executions: u64,
    /// Wall time.
    pub wall: Duration,
    /// Largest peak live heap of one input.
    pub max_live_bytes: u64,
    /// The input that had it (`None`: a corpus file), and its length.
    pub max_live_input: (Option<u64>, usize),
    /// Longest time of one input.
    pub max_input_time: Duration,
    /// Inputs the parser accepted.
    pub accepted: u64,
    /// Problems found.
    pub findings: Vec<Finding>,
}

/// How long a run goes on.
#[derive(Debug, Clone, Copy)]
pub enum Budget {
    /// This many mutants.
    Executions(u64),
    /// Until this much wall time has passed.
    Time(Duration),
}

/// Settings of a run, normally from the environment ([`Settings::from_env`]).
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Seed of every draw.
    pub seed: u64,
    /// How long to go on.
    pub budget: Budget,
    /// Replay only this input index.
    pub only: Option<u64>,
    /// Print each index before running it.
    pub trace: bool,
}

impl Settings {
    /// `AUTOREACH_FUZZ_SEED` (default 1), `AUTOREACH_FUZZ_SECS` (default:
    /// `ci_executions` mutants), `AUTOREACH_FUZZ_ONLY`, `AUTOREACH_FUZZ_TRACE`.
    /// A variable that is set but not a number stops the test with a message.
    pub fn from_env(ci_executions: u64) -> Self {
        let num = |name: &str| -> Option<u64> {
            let v = std::env::var(name).ok()?;
            match v.trim().parse() {
                Ok(n) => Some(n),
                Err(_) => panic!("{name}={v:?} is not a non-negative integer"),
            }
        };
        Self {
            seed: num("AUTOREACH_FUZZ_SEED").unwrap_or(1),
            budget: match num("AUTOREACH_FUZZ_SECS") {
                Some(s) => Budget::Time(Duration::from_secs(s)),
                None => Budget::Executions(ci_executions),
            },
            only: num("AUTOREACH_FUZZ_ONLY"),
            trace: std::env::var_os("AUTOREACH_FUZZ_TRACE").is_some(),
        }
    }
}

/// Seed inputs of a target: those the test makes with the real code, plus
/// the files of its corpus folder (each run unchanged first, then mutated;
/// every input that ever failed is kept there).
pub fn corpus(generated: Vec<Vec<u8>>, dir: &Path) -> Vec<Vec<u8>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    let mut out = generated;
    for f in files.iter().filter(|f| f.is_file()) {
        match std::fs::read(f) {
            Ok(b) => out.push(b),
            Err(e) => panic!("corpus file {}: {e}", f.display()),
        }
    }
    out
}

/// The RNG of input `index` of `seed`: its own stream, so one input can
/// be replayed alone.
pub fn rng_for(seed: u64, index: u64) -> FuzzRng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(index);
    r
}

/// The input being handled: when it started, its index, its bytes.
type Running = (Instant, Option<u64>, Vec<u8>);

/// Shared between the loop and the watchdog thread.
struct Current {
    started: Mutex<Option<Running>>,
}

/// Runs `exec` on every seed unchanged, then on mutants `mutate(rng,
/// seed)` of randomly chosen seeds, each inside a panic catcher, an
/// allocation measurement and a timer. `exec` returns whether the parser
/// accepted the input (for the report). Prints a summary line.
pub fn run(
    target: &str,
    settings: Settings,
    seeds: &[Vec<u8>],
    mutate: impl Fn(&mut FuzzRng, &[u8]) -> Vec<u8>,
    exec: impl Fn(&[u8]) -> bool,
) -> Report {
    assert!(!seeds.is_empty(), "{target}: no seed inputs");
    let start = Instant::now();
    let mut report = Report {
        target: target.to_string(),
        seed: settings.seed,
        executions: 0,
        wall: Duration::ZERO,
        max_live_bytes: 0,
        max_live_input: (None, 0),
        max_input_time: Duration::ZERO,
        accepted: 0,
        findings: Vec::new(),
    };
    let current = Arc::new(Current {
        started: Mutex::new(None),
    });
    let done = Arc::new(AtomicBool::new(false));
    let watchdog = {
        let (current, done, name) = (current.clone(), done.clone(), target.to_string());
        std::thread::spawn(move || watch(&name, &current, &done))
    };
    let beat = AtomicU64::new(0);
    let one = |index: Option<u64>, input: Vec<u8>, report: &mut Report| {
        if settings.trace {
            eprintln!("fuzz {target}: seed {} input {index:?}", settings.seed);
        }
        if let Ok(mut c) = current.started.lock() {
            *c = Some((Instant::now(), index, input.clone()));
        }
        let t0 = Instant::now();
        let mut outcome = None;
        let info = allocation_counter::measure(|| {
            outcome = Some(catch_unwind(AssertUnwindSafe(|| exec(&input))));
        });
        let took = t0.elapsed();
        if let Ok(mut c) = current.started.lock() {
            *c = None;
        }
        report.executions += 1;
        if info.bytes_max > report.max_live_bytes {
            report.max_live_bytes = info.bytes_max;
            report.max_live_input = (index, input.len());
        }
        report.max_input_time = report.max_input_time.max(took);
        let mut bad = |what: String| {
            let saved = save_finding(target, settings.seed, index, &input);
            eprintln!(
                "fuzz {target}: FINDING (seed {}, input {index:?}): {what}\n  saved to {saved}\n  input: {}",
                settings.seed,
                escaped(&input, 600)
            );
            report.findings.push(Finding {
                index,
                what,
                input: input.clone(),
            });
        };
        match outcome {
            Some(Ok(accepted)) => report.accepted += u64::from(accepted),
            Some(Err(p)) => bad(format!("panic: {}", panic_message(&*p))),
            None => bad("no outcome".into()),
        }
        if info.bytes_max > MAX_LIVE_BYTES {
            bad(format!(
                "peak live heap {} bytes > bound {MAX_LIVE_BYTES}",
                info.bytes_max
            ));
        }
        if took > MAX_INPUT_TIME {
            bad(format!(
                "took {:.3} s > bound {:?}",
                took.as_secs_f64(),
                MAX_INPUT_TIME
            ));
        }
        let secs = start.elapsed().as_secs();
        if secs >= beat.load(Ordering::Relaxed) + 60 {
            beat.store(secs, Ordering::Relaxed);
            eprintln!(
                "fuzz {target}: {} executions in {secs} s, {} findings",
                report.executions,
                report.findings.len()
            );
        }
    };

    if let Some(i) = settings.only {
        let mut rng = rng_for(settings.seed, i);
        let input = mutant(&mut rng, seeds, &mutate);
        // kept, to become a regression case of the corpus
        eprintln!(
            "fuzz {target}: input {i} of seed {} saved to {}",
            settings.seed,
            save_finding(target, settings.seed, Some(i), &input)
        );
        one(Some(i), input, &mut report);
    } else {
        for s in seeds {
            one(None, s.clone(), &mut report);
        }
        let mut i = 0u64;
        loop {
            let more = match settings.budget {
                Budget::Executions(n) => i < n,
                Budget::Time(t) => start.elapsed() < t,
            };
            if !more {
                break;
            }
            let mut rng = rng_for(settings.seed, i);
            let input = mutant(&mut rng, seeds, &mutate);
            one(Some(i), input, &mut report);
            i += 1;
        }
    }
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    report.wall = start.elapsed();
    println!(
        "fuzz {target}: seed {}, {} executions ({} accepted) in {:.1} s, peak live heap {:.2} MiB \
         (input {:?}, {} bytes), slowest input {:.1} ms, {} findings",
        report.seed,
        report.executions,
        report.accepted,
        report.wall.as_secs_f64(),
        report.max_live_bytes as f64 / (1u64 << 20) as f64,
        report.max_live_input.0,
        report.max_live_input.1,
        report.max_input_time.as_secs_f64() * 1e3,
        report.findings.len()
    );
    report
}

/// Fails the test if `report` has findings (each was printed when found).
pub fn assert_clean(report: &Report) {
    if let Some(f) = report.findings.first() {
        panic!(
            "fuzz {}: {} finding(s); first (seed {}, input {:?}): {}; rerun one input with \
             AUTOREACH_FUZZ_SEED={} AUTOREACH_FUZZ_ONLY=<index>",
            report.target,
            report.findings.len(),
            report.seed,
            f.index,
            f.what,
            report.seed
        );
    }
}

fn mutant(
    rng: &mut FuzzRng,
    seeds: &[Vec<u8>],
    mutate: &impl Fn(&mut FuzzRng, &[u8]) -> Vec<u8>,
) -> Vec<u8> {
    let s = &seeds[rng.random_range(0..seeds.len())];
    let mut out = mutate(rng, s);
    out.truncate(MAX_INPUT);
    out
}

fn watch(target: &str, current: &Current, done: &AtomicBool) {
    while !done.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(200));
        let Ok(c) = current.started.lock() else {
            return;
        };
        if let Some((t0, index, input)) = c.as_ref() {
            if t0.elapsed() > HANG_ABORT {
                eprintln!(
                    "fuzz {target}: HANG: input {index:?} still running after {HANG_ABORT:?}\n  input: {}",
                    escaped(input, 2000)
                );
                std::process::abort();
            }
        }
    }
}

/// Writes a failing input to the temporary directory (to be added to the
/// target's corpus as a regression case); returns where, or why not.
fn save_finding(target: &str, seed: u64, index: Option<u64>, input: &[u8]) -> String {
    let dir = std::env::temp_dir()
        .join("autoreach-fuzz-findings")
        .join(target);
    let name = match index {
        Some(i) => format!("seed-{seed}-input-{i}"),
        None => format!("corpus-{:016x}", fnv1a64(input)),
    };
    let path = dir.join(name);
    match std::fs::create_dir_all(&dir).and_then(|()| std::fs::write(&path, input)) {
        Ok(()) => path.display().to_string(),
        Err(e) => format!("(not saved: {e})"),
    }
}

/// FNV-1a, 64 bit (names of saved findings).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "(non-string panic payload)".into()
    }
}

/// `bytes` as printable text (escapes for the rest), cut at `max` bytes.
pub fn escaped(bytes: &[u8], max: usize) -> String {
    let cut = &bytes[..bytes.len().min(max)];
    let mut s: String = cut.escape_ascii().to_string();
    if bytes.len() > max {
        s.push_str(&format!("... ({} bytes in all)", bytes.len()));
    }
    s
}

// ---------------------------------------------------------------------------
// Mutations

/// Numbers that break parsers and validators: non-finite, extreme,
/// negative, zero, just past integer widths.
pub const INTERESTING_NUMBERS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "+inf",
    "0",
    "-0.0",
    "0.0",
    "-1",
    "1",
    "2",
    "1e308",
    "-1e308",
    "1e309",
    "5e-324",
    "1e-320",
    "1e20",
    "-1e20",
    "255",
    "256",
    "65535",
    "65536",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "18446744073709551616",
    "100000000",
    "0.5",
    "1.5",
    "360",
    "-360",
    "1000000",
];

/// An interesting number (`INTERESTING_NUMBERS`) or a random one.
pub fn number(rng: &mut FuzzRng) -> String {
    match rng.random_range(0..4) {
        0 | 1 => INTERESTING_NUMBERS[rng.random_range(0..INTERESTING_NUMBERS.len())].to_string(),
        2 => format!("{}", rng.random_range(-1000i64..100_000)),
        _ => {
            let v = f64::from_bits(rng.random::<u64>());
            if v.is_finite() {
                format!("{v:e}")
            } else {
                "1e300".into()
            }
        }
    }
}

/// Byte-level mutations: flips, random or boundary bytes, deletions,
/// duplications of a span, truncation.
pub fn mutate_bytes(rng: &mut FuzzRng, input: &[u8]) -> Vec<u8> {
    let mut b = input.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let n = b.len();
        match rng.random_range(0..8) {
            0 if n > 0 => {
                let i = rng.random_range(0..n);
                b[i] ^= 1 << rng.random_range(0..8);
            }
            1 if n > 0 => {
                let i = rng.random_range(0..n);
                b[i] = [0x00, 0xff, 0x7f, 0x80, 0x01, 0xfe][rng.random_range(0..6)];
            }
            2 => {
                let i = rng.random_range(0..=n);
                b.insert(i, rng.random());
            }
            3 if n > 0 => {
                let i = rng.random_range(0..n);
                let len = rng.random_range(1..=(n - i).min(64));
                b.drain(i..i + len);
            }
            4 if n > 0 => {
                let i = rng.random_range(0..n);
                let len = rng.random_range(1..=(n - i).min(256));
                let span = b[i..i + len].to_vec();
                let at = rng.random_range(0..=n);
                b.splice(at..at, span);
            }
            5 if n > 0 => b.truncate(rng.random_range(0..n)),
            6 if n > 0 => {
                // a large varint (postcard lengths and integers)
                let i = rng.random_range(0..n);
                let v: &[u8] = match rng.random_range(0..4) {
                    0 => &[0xff, 0xff, 0xff, 0xff, 0x0f],
                    1 => &[0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01],
                    2 => &[0x80, 0x80, 0x80, 0x80, 0x04],
                    _ => &[0xff, 0xff, 0x03],
                };
                b.splice(i..(i + 1).min(n), v.iter().copied());
            }
            _ if n >= 8 => {
                // an f64 replaced by a special value
                let i = rng.random_range(0..=n - 8);
                let v = [
                    f64::NAN,
                    f64::INFINITY,
                    -f64::INFINITY,
                    1e308,
                    -1.0,
                    0.0,
                    1e-310,
                ][rng.random_range(0..7)];
                b[i..i + 8].copy_from_slice(&v.to_le_bytes());
            }
            _ => b.push(rng.random()),
        }
    }
    b
}

/// Spans of `text` that look like numbers (`-`, `+`, digits, `.`, `e`).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let mut s = i;
            if s > 0 && (b[s - 1] == b'-' || b[s - 1] == b'+') {
                s -= 1;
            }
            let mut e = i;
            while e < b.len() && (b[e].is_ascii_digit() || b"._eE+-".contains(&b[e])) {
                e += 1;
            }
            out.push((s, e));
            i = e;
        } else {
            i += 1;
        }
    }
    out
}

/// Text mutations for TOML, JSON and CSV: numbers replaced by interesting
/// ones, lines deleted, duplicated, swapped or repeated many times, arrays
/// blown up to thousands of elements, strings made long or empty, and
/// byte-level mutations ([`mutate_bytes`]).
pub fn mutate_text(rng: &mut FuzzRng, input: &[u8]) -> Vec<u8> {
    let Ok(text) = std::str::from_utf8(input) else {
        return mutate_bytes(rng, input);
    };
    let mut t = text.to_string();
    for _ in 0..rng.random_range(1..=3) {
        if t.len() > MAX_INPUT {
            break;
        }
        t = match rng.random_range(0..10) {
            0..=2 => {
                let spans = number_spans(&t);
                if spans.is_empty() {
                    t
                } else {
                    let (s, e) = spans[rng.random_range(0..spans.len())];
                    format!("{}{}{}", &t[..s], number(rng), &t[e..])
                }
            }
            3 => {
                let mut lines: Vec<&str> = t.lines().collect();
                if !lines.is_empty() {
                    let i = rng.random_range(0..lines.len());
                    match rng.random_range(0..3) {
                        0 => {
                            lines.remove(i);
                        }
                        1 => {
                            let j = rng.random_range(0..lines.len());
                            lines.insert(j, lines[i]);
                        }
                        _ => {
                            let j = rng.random_range(0..lines.len());
                            lines.swap(i, j);
                        }
                    }
                }
                lines.join("\n")
            }
            4 => {
                // a line repeated many times (huge tables, arrays of tables, CSV rows)
                let lines: Vec<&str> = t.lines().collect();
                if lines.is_empty() {
                    t
                } else {
                    let i = rng.random_range(0..lines.len());
                    // at most MAX_INPUT bytes of repeats (a long line repeats less)
                    let n = rng
                        .random_range(2..2000)
                        .min(MAX_INPUT / (lines[i].len() + 1))
                        .max(1);
                    let rep = format!("{}\n", lines[i]).repeat(n);
                    let mut out: String = lines[..=i].join("\n");
                    out.push('\n');
                    out.push_str(&rep);
                    out.push_str(&lines[i + 1..].join("\n"));
                    out
                }
            }
            5 => {
                // an array replaced by a huge one
                match (t.find('['), rng.random_bool(0.5)) {
                    (Some(_), _) => {
                        let opens: Vec<usize> = t.match_indices('[').map(|(i, _)| i).collect();
                        let s = opens[rng.random_range(0..opens.len())];
                        match t[s..].find(']') {
                            Some(len) => {
                                let n = rng.random_range(0..20_000);
                                let v = number(rng);
                                let arr = vec![v.as_str(); n].join(",");
                                format!("{}[{arr}]{}", &t[..s], &t[s + len + 1..])
                            }
                            None => t,
                        }
                    }
                    _ => t,
                }
            }
            6 => {
                // a string made long, empty or odd
                let quotes: Vec<usize> = t.match_indices('"').map(|(i, _)| i).collect();
                if quotes.len() < 2 {
                    t
                } else {
                    let k = rng.random_range(0..quotes.len() - 1);
                    let (a, b) = (quotes[k], quotes[k + 1]);
                    let s = match rng.random_range(0..4) {
                        0 => String::new(),
                        1 => "x".repeat(rng.random_range(1..100_000)),
                        2 => "\\u0000\\n\\\"é☃".to_string(),
                        _ => " ".to_string(),
                    };
                    format!("{}\"{s}\"{}", &t[..a], &t[b + 1..])
                }
            }
            7 => {
                // splice in a line of another place of the same text
                let lines: Vec<&str> = t.lines().collect();
                if lines.len() < 2 {
                    t
                } else {
                    let src = lines[rng.random_range(0..lines.len())].to_string();
                    let at = rng.random_range(0..lines.len());
                    let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                    v.insert(at, src);
                    v.join("\n")
                }
            }
            8 => {
                // deep nesting
                let n = rng.random_range(1..5000);
                let (o, c) = if rng.random_bool(0.5) {
                    ("[", "]")
                } else {
                    ("{", "}")
                };
                let at = t.find('=').map_or(0, |i| i + 1);
                format!("{}{}1{}{}", &t[..at], o.repeat(n), c.repeat(n), &t[at..])
            }
            _ => String::from_utf8_lossy(&mutate_bytes(rng, t.as_bytes())).into_owned(),
        };
        if t.len() > MAX_INPUT {
            break;
        }
    }
    t.into_bytes()
}

/// Structured TOML mutation: the input parsed as a table (else
/// [`mutate_text`]), then values at random paths replaced by non-finite,
/// extreme or negative numbers, other types, huge or empty arrays, deleted,
/// or joined by unknown keys; written back as TOML.
pub fn mutate_toml(rng: &mut FuzzRng, input: &[u8]) -> Vec<u8> {
    let parsed = std::str::from_utf8(input)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok());
    let Some(mut table) = parsed else {
        return mutate_text(rng, input);
    };
    for _ in 0..rng.random_range(1..=3) {
        mutate_toml_table(rng, &mut table, 0);
    }
    let out = toml::to_string(&table).unwrap_or_default();
    if rng.random_bool(0.2) {
        mutate_text(rng, out.as_bytes())
    } else {
        out.into_bytes()
    }
}

fn toml_value(rng: &mut FuzzRng, like: Option<&toml::Value>) -> toml::Value {
    use toml::Value;
    let f = |rng: &mut FuzzRng| -> f64 {
        [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e308,
            -1e308,
            0.0,
            -0.0,
            -1.0,
            1e-300,
            1e9,
            f64::from_bits(rng.random()),
        ][rng.random_range(0..11)]
    };
    match rng.random_range(0..9) {
        0..=2 => Value::Float(f(rng)),
        3 => Value::Integer(
            [
                i64::MAX,
                i64::MIN,
                -1,
                0,
                1,
                1 << 32,
                u32::MAX as i64,
                100_000_000,
            ][rng.random_range(0..8)],
        ),
        4 => Value::Boolean(rng.random()),
        5 => Value::String(
            ["", "x", "rfwr", "lwpr", "forearm", "\u{0}"][rng.random_range(0..6)].into(),
        ),
        6 => {
            // an array like the old one, of another length (huge included)
            let mut n = [0usize, 1, 2, 3, 5, 13, 1000, 50_000][rng.random_range(0..8)];
            let elem = match like {
                Some(Value::Array(a)) if !a.is_empty() => a[0].clone(),
                _ => Value::Float(f(rng)),
            };
            if matches!(elem, Value::Array(_) | Value::Table(_)) {
                // nested values: keep the mutant near MAX_INPUT, not gigabytes
                n = n.min(13);
            }
            Value::Array(vec![elem; n])
        }
        7 => Value::Table(toml::Table::new()),
        _ => match like {
            Some(Value::Float(_) | Value::Integer(_)) | None => Value::Float(f(rng)),
            Some(v) => v.clone(),
        },
    }
}

fn mutate_toml_table(rng: &mut FuzzRng, t: &mut toml::Table, depth: usize) {
    use toml::Value;
    let keys: Vec<String> = t.keys().cloned().collect();
    if keys.is_empty() || rng.random_bool(0.05) {
        let v = toml_value(rng, None);
        t.insert(format!("unknown_{}", rng.random_range(0..3)), v);
        return;
    }
    let k = &keys[rng.random_range(0..keys.len())];
    let Some(v) = t.get_mut(k) else { return };
    match v {
        Value::Table(sub) if depth < 8 && rng.random_bool(0.8) => {
            mutate_toml_table(rng, sub, depth + 1)
        }
        Value::Array(a) if !a.is_empty() && rng.random_bool(0.6) => {
            let i = rng.random_range(0..a.len());
            match &mut a[i] {
                Value::Table(sub) if depth < 8 => mutate_toml_table(rng, sub, depth + 1),
                e => {
                    let like = e.clone();
                    *e = toml_value(rng, Some(&like));
                }
            }
        }
        _ if rng.random_bool(0.1) => {
            t.remove(k);
        }
        v => {
            let like = v.clone();
            *v = toml_value(rng, Some(&like));
        }
    }
}

/// Structured JSON mutation: values at random paths replaced by extreme
/// numbers, other types, arrays of other lengths, or removed; then
/// sometimes [`mutate_text`] on the result (which reaches `NaN`, `1e999`
/// and the like, which JSON values cannot hold).
pub fn mutate_json(rng: &mut FuzzRng, input: &[u8]) -> Vec<u8> {
    let parsed: Option<serde_json::Value> = serde_json::from_slice(input).ok();
    let Some(mut v) = parsed else {
        return mutate_text(rng, input);
    };
    for _ in 0..rng.random_range(1..=3) {
        mutate_json_value(rng, &mut v, 0);
    }
    let out = serde_json::to_vec(&v).unwrap_or_default();
    if rng.random_bool(0.25) {
        mutate_text(rng, &out)
    } else {
        out
    }
}

fn json_leaf(rng: &mut FuzzRng, like: &serde_json::Value) -> serde_json::Value {
    use serde_json::{json, Value};
    match rng.random_range(0..8) {
        0 => json!([1e308, -1e308, 0.0, -1.0, 5e-324, 1e20][rng.random_range(0..6)]),
        1 => json!([u64::MAX, 0, 1, 1u64 << 32, u32::MAX as u64][rng.random_range(0..5)]),
        2 => json!(i64::MIN),
        3 => Value::Null,
        4 => json!(["", "x", "rfwr", "lwpr"][rng.random_range(0..4)]),
        5 => {
            let mut n = [0usize, 1, 2, 3, 5, 17, 1000, 30_000][rng.random_range(0..8)];
            let elem = match like {
                Value::Array(a) if !a.is_empty() => a[0].clone(),
                _ => json!(1.0),
            };
            if matches!(elem, Value::Array(_) | Value::Object(_)) {
                // nested values: keep the mutant near MAX_INPUT, not gigabytes
                n = n.min(17);
            }
            Value::Array(vec![elem; n])
        }
        6 => json!({}),
        _ => json!(rng.random::<bool>()),
    }
}

fn mutate_json_value(rng: &mut FuzzRng, v: &mut serde_json::Value, depth: usize) {
    use serde_json::Value;
    match v {
        Value::Object(m) if !m.is_empty() && depth < 12 && rng.random_bool(0.85) => {
            let keys: Vec<String> = m.keys().cloned().collect();
            let k = &keys[rng.random_range(0..keys.len())];
            if rng.random_bool(0.05) {
                m.remove(k);
            } else if let Some(c) = m.get_mut(k) {
                mutate_json_value(rng, c, depth + 1);
            }
        }
        Value::Array(a) if !a.is_empty() && depth < 12 && rng.random_bool(0.7) => {
            let i = rng.random_range(0..a.len());
            if rng.random_bool(0.05) {
                a.remove(i);
            } else {
                mutate_json_value(rng, &mut a[i], depth + 1);
            }
        }
        _ => {
            let like = v.clone();
            *v = json_leaf(rng, &like);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_and_index_give_the_same_mutant() {
        let seed = b"a = [1.0, 2.0]\nb = \"x\"\n[c]\nd = 3\n".to_vec();
        for i in 0..200 {
            let a = mutate_toml(&mut rng_for(5, i), &seed);
            let b = mutate_toml(&mut rng_for(5, i), &seed);
            assert_eq!(a, b, "input {i}");
        }
    }

    /// The fuzzer must not become the memory hog itself (a line of a huge
    /// array repeated thousands of times once took 13 GB): a mutant, before
    /// it is cut to MAX_INPUT, stays under 64 MiB.
    #[test]
    fn mutants_stay_small_before_they_are_cut() {
        let seed = b"a = [[1.0, 2.0], [3.0, 4.0]]\nb = \"x\"\n[c]\nd = [3, 4]\n".to_vec();
        let json = br#"{"a": [[1.0, 2.0], [3.0]], "b": {"c": [1, 2, 3]}}"#.to_vec();
        for i in 0..400 {
            let mut rng = rng_for(9, i);
            let mut m = seed.clone();
            let mut j = json.clone();
            for _ in 0..4 {
                m = mutate_toml(&mut rng, &m);
                m = mutate_text(&mut rng, &m);
                j = mutate_json(&mut rng, &j);
                assert!(m.len() < 64 << 20 && j.len() < 64 << 20, "input {i}");
            }
        }
    }

    #[test]
    fn a_panicking_parser_is_a_finding_and_a_clean_one_is_not() {
        let seeds = vec![b"1".to_vec()];
        let settings = Settings {
            seed: 3,
            budget: Budget::Executions(50),
            only: None,
            trace: false,
        };
        let r = run("clean", settings, &seeds, mutate_text, |b| !b.is_empty());
        assert!(r.findings.is_empty());
        assert_eq!(r.executions, 51);
        let r = run("panics", settings, &seeds, mutate_text, |b| {
            assert!(b.len() < 2, "long input");
            true
        });
        assert!(r.findings.iter().any(|f| f.what.contains("long input")));
    }

    #[test]
    fn an_input_that_allocates_past_the_bound_is_a_finding() {
        let seeds = vec![b"x".to_vec()];
        let settings = Settings {
            seed: 3,
            budget: Budget::Executions(0),
            only: None,
            trace: false,
        };
        let r = run("hog", settings, &seeds, mutate_bytes, |_| {
            let v = vec![1u8; (MAX_LIVE_BYTES + 1) as usize];
            std::hint::black_box(&v);
            true
        });
        assert_eq!(r.findings.len(), 1, "{:?}", r.findings);
        assert!(r.findings[0].what.contains("peak live heap"));
    }
}
