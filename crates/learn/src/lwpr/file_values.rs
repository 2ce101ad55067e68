//! Model files with non-finite numbers.

use super::*;

#[test]
fn a_non_finite_number_in_a_file_is_an_error_naming_it() {
    let mut base = Lwpr::new(Params::lwpr(1, 1).with_init_d(10.0)).expect("params");
    for i in 0..400 {
        let x = (i % 100) as f64 / 50.0 - 1.0;
        base.update(&[x], &[x.sin()]).expect("sample");
    }
    // JSON cannot carry NaN; postcard can.
    for (item, set) in [
        ("c", (|f: &mut Field| f.x[0] = f64::NAN) as fn(&mut Field)),
        ("beta0", |f| f.beta0 = f64::INFINITY),
        ("alpha", |f| f.metric.alpha[0] = f64::NAN),
        ("statistics", |f| f.proj[BETA] = f64::NAN),
        ("ss_s2", |f| f.proj[SS_S2] = 0.0),
    ] {
        let mut m = base.clone();
        set(&mut m.subs[0].fields[0]);
        let bytes = m.to_postcard().expect("encode");
        let e = Lwpr::from_postcard(&bytes)
            .expect_err("bad number")
            .to_string();
        assert!(
            e.contains(item) && e.contains("receptive field 0"),
            "{item}: {e}"
        );
    }
}
