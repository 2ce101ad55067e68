//! Model files: what a file holds, and the checks of a loaded model.

use super::*;

/// What a model file holds; the rest is derived.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct LwprFile {
    params: Params,
    subs: Vec<SubModel>,
    n_updates: u64,
}

impl From<LwprFile> for Lwpr {
    fn from(file: LwprFile) -> Self {
        Self {
            q_skip: q_skips(&file.params),
            params: file.params,
            subs: file.subs,
            n_updates: file.n_updates,
            scratch: Scratch::default(),
        }
    }
}

impl Field {
    /// Every number of a loaded field (of consistent shape) finite and in
    /// the range the update keeps it in.
    pub(super) fn check_values(&self, at: &str, n: usize) -> std::result::Result<(), String> {
        check_values(at, "c", "finite", self.c(n), f64::is_finite)?;
        check_values(at, "mean_x", "finite", &self.x[n..2 * n], f64::is_finite)?;
        check_values(
            at,
            "var_x",
            "finite and >= 0",
            &self.x[2 * n..],
            non_negative,
        )?;
        check_values(at, "beta0", "finite", &[self.beta0], f64::is_finite)?;
        check_values(at, "ssp", "finite and >= 0", &[self.ssp], non_negative)?;
        check_values(
            at,
            "sum_e2",
            "finite and >= 0",
            &[self.sum_e2],
            non_negative,
        )?;
        let st = stride(n);
        for r in 0..self.n_reg {
            let rec = &self.proj[r * st..(r + 1) * st];
            let at = format!("{at}, projection {r}");
            check_values(&at, "u, p, statistics", "finite", rec, f64::is_finite)?;
            for (name, k) in [
                ("sum_w", SUM_W),
                ("sum_e_cv2", SUM_E_CV2),
                ("n_data", N_DATA),
            ] {
                check_values(&at, name, "finite and >= 0", &rec[k..=k], non_negative)?;
            }
            check_values(&at, "ss_s2", "in (0, inf)", &rec[SS_S2..=SS_S2], |v| {
                v > 0.0 && v.is_finite()
            })?;
            check_values(
                &at,
                "lambda",
                "in (0, 1]",
                &rec[LAMBDA..=LAMBDA],
                unit_interval,
            )?;
        }
        self.metric.check_values(at)
    }

    /// Length check of a decoded field (the values: `check_values`).
    pub(super) fn check(&self, n: usize, full: bool) -> bool {
        (1..=n).contains(&self.n_reg)
            && self.x.len() == 3 * n
            && self.proj.len() == self.n_reg * stride(n)
            && self.metric.n == n
            && self.metric.full == full
            && self.metric.is_consistent()
    }
}

impl Persist for Lwpr {
    const LEARNER: &'static str = "lwpr";

    fn check(&self) -> std::result::Result<(), String> {
        self.params
            .validate_for("lwpr")
            .map_err(|e| e.to_string())?;
        let (n, m) = (self.params.n_in, self.params.n_out);
        if self.subs.len() != m {
            return Err(format!(
                "{} output sub-models, expected n_out {m}",
                self.subs.len()
            ));
        }
        let full = self.full();
        for (o, sub) in self.subs.iter().enumerate() {
            for (k, f) in sub.fields.iter().enumerate() {
                if !f.check(n, full) {
                    return Err(format!(
                        "receptive field {k} of output {o} does not match n_in {n} \
                         with {} projections",
                        f.n_reg
                    ));
                }
                f.check_values(&format!("receptive field {k} of output {o}"), n)?;
            }
            if sub.cap < sub.fields.len()
                || sub.scan.len() != sub.cap * SubModel::scan_stride(n, full)
            {
                return Err(format!("output {o}: inconsistent receptive fields"));
            }
        }
        Ok(())
    }
}
