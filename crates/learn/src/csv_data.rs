//! Training and test data from CSV (used by `autoreach bench learners` in
//! custom mode): a header row, then one sample per row, the first `n_in`
//! columns the inputs and the rest the outputs. Cells are trimmed; every
//! cell must be a finite number. Errors name the row, the line, the column
//! and the cell.

use crate::workloads::Sample;

/// A parsed CSV data file.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvData {
    /// The header's column names.
    pub header: Vec<String>,
    /// The samples, (inputs, outputs), in file order.
    pub samples: Vec<Sample>,
}

impl CsvData {
    /// Number of columns (inputs and outputs).
    pub fn n_cols(&self) -> usize {
        self.header.len()
    }
}

/// Why a CSV data file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CsvError {
    /// `n_in` was 0: a sample needs at least one input.
    #[error("the number of input columns must be at least 1, got 0")]
    NoInputs,
    /// The header row could not be read (I/O error, invalid UTF-8).
    #[error("cannot read the header row: {0}")]
    Header(String),
    /// No header row at all.
    #[error("empty file (expected a header row, then data rows)")]
    Empty,
    /// Not more columns than inputs.
    #[error(
        "has {n_cols} column(s), but {n_in} input column(s) need at least {} \
         ({n_in} input(s), then at least one output)", n_in + 1
    )]
    TooFewColumns {
        /// Columns of the header.
        n_cols: usize,
        /// Input columns asked for.
        n_in: usize,
    },
    /// A data row could not be read (I/O error, invalid UTF-8).
    #[error("cannot read data row {row}: {reason}")]
    Row {
        /// Data row, from 1.
        row: usize,
        /// The reader's message.
        reason: String,
    },
    /// A data row with another number of columns than the header.
    #[error("data row {row} (line {line}) has {got} column(s), the header has {n_cols}")]
    Ragged {
        /// Data row, from 1.
        row: usize,
        /// Line in the file, from 1.
        line: u64,
        /// Its columns.
        got: usize,
        /// The header's.
        n_cols: usize,
    },
    /// A cell that is not a number.
    #[error("data row {row} (line {line}), column {column} (`{name}`): `{cell}` is not a number")]
    NotANumber {
        /// Data row, from 1.
        row: usize,
        /// Line in the file, from 1.
        line: u64,
        /// Column, from 1.
        column: usize,
        /// Its header name.
        name: String,
        /// The cell.
        cell: String,
    },
    /// A cell that is NaN or infinite.
    #[error(
        "data row {row} (line {line}), column {column} (`{name}`): `{cell}` is not a finite number"
    )]
    NotFinite {
        /// Data row, from 1.
        row: usize,
        /// Line in the file, from 1.
        line: u64,
        /// Column, from 1.
        column: usize,
        /// Its header name.
        name: String,
        /// The cell.
        cell: String,
    },
    /// A header and no data.
    #[error("no data rows after the header")]
    NoRows,
}

/// Reads CSV data from `input` (a file, a byte slice): the first `n_in`
/// columns are inputs, the rest outputs. Memory is proportional to the
/// input's size.
pub fn read_csv<R: std::io::Read>(input: R, n_in: usize) -> Result<CsvData, CsvError> {
    if n_in == 0 {
        return Err(CsvError::NoInputs);
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        // ragged rows are reported below with the row number
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(input);
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| CsvError::Header(e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    let n_cols = header.len();
    if n_cols == 0 {
        return Err(CsvError::Empty);
    }
    if n_cols <= n_in {
        return Err(CsvError::TooFewColumns { n_cols, n_in });
    }
    let mut samples = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let row = i + 1;
        let record = record.map_err(|e| CsvError::Row {
            row,
            reason: e.to_string(),
        })?;
        let line = record.position().map_or(row as u64 + 1, |p| p.line());
        if record.len() != n_cols {
            return Err(CsvError::Ragged {
                row,
                line,
                got: record.len(),
                n_cols,
            });
        }
        let mut values = Vec::with_capacity(n_cols);
        for (c, cell) in record.iter().enumerate() {
            let bad = |finite: bool| {
                let (column, name, cell) = (c + 1, header[c].clone(), cell.to_string());
                if finite {
                    CsvError::NotFinite {
                        row,
                        line,
                        column,
                        name,
                        cell,
                    }
                } else {
                    CsvError::NotANumber {
                        row,
                        line,
                        column,
                        name,
                        cell,
                    }
                }
            };
            let v: f64 = cell.parse().map_err(|_| bad(false))?;
            if !v.is_finite() {
                return Err(bad(true));
            }
            values.push(v);
        }
        let y = values.split_off(n_in);
        samples.push((values, y));
    }
    if samples.is_empty() {
        return Err(CsvError::NoRows);
    }
    Ok(CsvData { header, samples })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_split_into_inputs_and_outputs() {
        let d = read_csv(" a , b ,y\n1, 2,3\n4,5 ,6\n".as_bytes(), 2).expect("valid");
        assert_eq!(d.header, ["a", "b", "y"]);
        assert_eq!(
            d.samples,
            vec![(vec![1.0, 2.0], vec![3.0]), (vec![4.0, 5.0], vec![6.0])]
        );
    }

    #[test]
    fn errors_name_the_row_the_column_and_the_cell() {
        let e = read_csv("x1,x2,y\n0.1,0.2,0.3\n0.4,oops,0.6\n".as_bytes(), 2).expect_err("bad");
        assert_eq!(
            e.to_string(),
            "data row 2 (line 3), column 2 (`x2`): `oops` is not a number"
        );
        let e = read_csv("x,y\n1,inf\n".as_bytes(), 1).expect_err("inf");
        assert!(
            matches!(
                e,
                CsvError::NotFinite {
                    row: 1,
                    column: 2,
                    ..
                }
            ),
            "{e}"
        );
        let e = read_csv("x,y\n1,2,3\n".as_bytes(), 1).expect_err("ragged");
        assert!(
            matches!(
                e,
                CsvError::Ragged {
                    got: 3,
                    n_cols: 2,
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(read_csv("".as_bytes(), 1), Err(CsvError::Empty));
        assert_eq!(read_csv("x,y\n".as_bytes(), 1), Err(CsvError::NoRows));
        assert_eq!(
            read_csv("x,y\n1,2\n".as_bytes(), 2),
            Err(CsvError::TooFewColumns { n_cols: 2, n_in: 2 })
        );
        assert_eq!(
            read_csv("x,y\n1,2\n".as_bytes(), 0),
            Err(CsvError::NoInputs)
        );
    }
}
