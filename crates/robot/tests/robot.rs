//! Integration tests of `autoreach-robot` (one entry point, modules by topic).
#![allow(missing_docs, clippy::unwrap_used)]

mod robot {
    pub mod body_file;
    pub mod check;
    pub mod common;
    pub mod fuzz;
    pub mod ground_truth;
    pub mod head;
    pub mod perturb;
    pub mod realism;
    pub mod sim;
    pub mod vision;
}
