//! Integration tests of `autoreach-experiments` (one entry point, modules by
//! topic).

mod experiments {
    mod adapt;
    mod checkpoint;
    mod reachable_space;
    mod reproduce;
    mod rotation_sweep;
    mod run;
}
