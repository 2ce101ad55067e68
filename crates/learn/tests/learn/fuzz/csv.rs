//! Fuzzing of the CSV data reader of `autoreach bench learners`
//! (`csv_data::read_csv`): CSV files written from a real workload, plus
//! quoted, padded and CRLF variants, mutated (tokens, numbers, lines,
//! quotes, bytes). Whatever it accepts must be what it promises (every
//! sample `n_in` inputs and the rest outputs, all finite); no input may
//! panic, take longer than the harness's time bound or hold more than its
//! heap bound (autoreach_fuzzing::MAX_LIVE_BYTES, MAX_INPUT_TIME). The long
//! mode: `AUTOREACH_FUZZ_SECS=600 cargo test --release -p autoreach-learn --test learn fuzz_csv -- --nocapture`.

use std::path::Path;

use autoreach_fuzzing as fuzz;
use autoreach_learn::csv_data::read_csv;
use autoreach_learn::workloads;
use rand::Rng;

fn seeds() -> Vec<Vec<u8>> {
    let wl = workloads::cross2d_m(1);
    let mut plain = String::from("x1,x2,y\n");
    for (x, y) in wl.train.iter().take(40) {
        plain.push_str(&format!("{},{},{}\n", x[0], x[1], y[0]));
    }
    let quoted = plain.replace(',', "\",\"").replace('\n', "\"\n\"");
    let padded = plain.replace(',', " , ").replace('\n', "\r\n");
    let wide = "a,b,c,d,e\n1,2,3,4,5\n-1e-3,2.5e2,0,-0,7\n".to_string();
    let generated = [plain, quoted, padded, wide]
        .into_iter()
        .map(String::into_bytes)
        .collect();
    fuzz::corpus(
        generated,
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-corpus/csv"),
    )
}

fn exec(bytes: &[u8]) -> bool {
    let mut ok = false;
    for n_in in [1, 2] {
        if let Ok(d) = read_csv(bytes, n_in) {
            ok = true;
            assert!(!d.samples.is_empty());
            for (x, y) in &d.samples {
                assert_eq!(x.len(), n_in);
                assert_eq!(x.len() + y.len(), d.n_cols());
                assert!(!y.is_empty());
                assert!(x.iter().chain(y).all(|v| v.is_finite()));
            }
        }
    }
    ok
}

fn mutate(rng: &mut fuzz::FuzzRng, seed: &[u8]) -> Vec<u8> {
    let mut b = fuzz::mutate_text(rng, seed);
    if rng.random_bool(0.2) {
        // CSV's own syntax: quotes, separators, empty and blank lines
        let tokens: [&[u8]; 6] = [b"\"", b",", b"\n", b"\r\n", b"\"\"", b" "];
        let t = tokens[rng.random_range(0..tokens.len())];
        let at = rng.random_range(0..=b.len());
        b.splice(at..at, t.iter().copied());
    }
    b
}

#[test]
fn fuzz_csv_data() {
    let settings = fuzz::Settings::from_env(4000);
    let report = fuzz::run("csv", settings, &seeds(), mutate, exec);
    assert!(report.accepted >= 4, "{report:?}");
    fuzz::assert_clean(&report);
}
