//! Learns a CSV file of your own and prints the nMSE.
//!
//! ```text
//! cargo run --release -p autoreach-learn --example learn_csv -- FILE.csv N_IN [rfwr|lwpr|issgpr] [EPOCHS]
//!     [--load MODEL] [--save MODEL]
//! ```
//!
//! FILE.csv: a header row, then one sample per row: the first N_IN columns
//! are inputs, the rest outputs. The learner (default lwpr, with its
//! reference defaults) makes EPOCHS passes (default 1) in file order. It
//! prints the online nMSE of the first pass (each row predicted before it
//! is learned) and the nMSE on the whole file after the last pass: MSE /
//! variance of the targets per output, averaged; a null prediction counts
//! as 0.
//!
//! `--load MODEL` goes on learning a saved model (of any kind; the
//! learner argument is then ignored) instead of a new one; `--save MODEL`
//! writes the model after the last pass (JSON if MODEL ends in `.json`,
//! postcard otherwise). The Python package's tests use both to check that
//! Rust and Python read each other's files and learn alike.

use std::error::Error;

use std::path::PathBuf;

use autoreach_learn::{Learner, LearnerKind, OnlineRegressor, Persist};

type Rows = Vec<(Vec<f64>, Vec<f64>)>;

fn read_csv(path: &str, n_in: usize) -> Result<Rows, Box<dyn Error>> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or(format!("{path}: empty file"))?;
    let n_cols = header.split(',').count();
    if n_cols <= n_in {
        return Err(format!("{path}: {n_cols} columns, need {n_in} inputs and an output").into());
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        let values = line
            .split(',')
            .map(|c| c.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .ok_or(format!(
                "{path} line {}: not {n_cols} finite numbers",
                i + 1
            ))?;
        if values.len() != n_cols {
            return Err(format!(
                "{path} line {}: {} columns, the header has {n_cols}",
                i + 1,
                values.len()
            )
            .into());
        }
        let (x, y) = values.split_at(n_in);
        rows.push((x.to_vec(), y.to_vec()));
    }
    if rows.is_empty() {
        return Err(format!("{path}: no data rows").into());
    }
    Ok(rows)
}

/// Mean over outputs of MSE / variance (None predicts 0).
fn nmse(preds: &[Option<Vec<f64>>], rows: &Rows) -> f64 {
    let n_out = rows[0].1.len();
    let n = rows.len() as f64;
    let per_output = (0..n_out).map(|k| {
        let mean = rows.iter().map(|r| r.1[k]).sum::<f64>() / n;
        let var = rows.iter().map(|r| (r.1[k] - mean).powi(2)).sum::<f64>() / n;
        let mse = preds
            .iter()
            .zip(rows)
            .map(|(p, r)| (p.as_ref().map_or(0.0, |p| p[k]) - r.1[k]).powi(2))
            .sum::<f64>()
            / n;
        mse / var
    });
    per_output.sum::<f64>() / n_out as f64
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let usage =
        "usage: learn_csv FILE.csv N_IN [rfwr|lwpr|issgpr] [EPOCHS] [--load MODEL] [--save MODEL]";
    let mut flag = |name: &str| -> Result<Option<PathBuf>, &str> {
        match args.iter().position(|a| a == name) {
            None => Ok(None),
            Some(i) if i + 1 < args.len() => {
                let value = args.remove(i + 1);
                args.remove(i);
                Ok(Some(PathBuf::from(value)))
            }
            Some(_) => Err(usage),
        }
    };
    let (load, save) = (flag("--load")?, flag("--save")?);
    let (path, n_in) = match args.as_slice() {
        [path, n_in, ..] => (path, n_in.parse::<usize>().map_err(|_| usage)?),
        _ => return Err(usage.into()),
    };
    let kind: LearnerKind = args.get(2).map_or(Ok(LearnerKind::Lwpr), |s| s.parse())?;
    let epochs: usize = args
        .get(3)
        .map_or(Ok(1), |s| s.parse().map_err(|_| usage))?;
    if n_in == 0 || epochs == 0 {
        return Err(usage.into());
    }
    let rows = read_csv(path, n_in)?;
    let n_out = rows[0].1.len();
    let mut model = match &load {
        Some(path) => Learner::load(path)?,
        None => Learner::new(kind, kind.default_params(n_in, n_out))?,
    };
    let mut online = Vec::with_capacity(rows.len());
    for epoch in 0..epochs {
        for (x, y) in &rows {
            let before = model.update(x, y)?;
            if epoch == 0 {
                online.push(before);
            }
        }
    }
    let after = rows
        .iter()
        .map(|(x, _)| model.predict(x))
        .collect::<Result<Vec<_>, _>>()?;
    println!(
        "{}: {} rows, {n_in} inputs, {n_out} outputs, {epochs} epoch(s)",
        model.name(),
        rows.len()
    );
    println!(
        "online nMSE (first pass, predicted before learning): {:.4}",
        nmse(&online, &rows)
    );
    println!(
        "nMSE on the file after training: {:.4}",
        nmse(&after, &rows)
    );
    println!("receptive fields: {}", model.n_receptive_fields());
    if let Some(path) = &save {
        model.save(path)?;
        println!("saved {}", path.display());
    }
    Ok(())
}
