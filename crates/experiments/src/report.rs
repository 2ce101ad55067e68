//! `DIR/report.html` of `autoreach reproduce`: one self-contained
//! page, the figures inlined as SVG, each beside the paper's reported value
//! (Jamone et al. 2012, section 6), with the run's parameters.

use std::collections::BTreeMap;

/// Our value of a quantity beside the paper's.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// What is compared.
    pub what: String,
    /// The paper's value.
    pub paper: String,
    /// Ours.
    pub ours: String,
}

/// One figure or table of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// Heading.
    pub title: String,
    /// Inline SVG (or an HTML table).
    pub svg: String,
    /// Caption.
    pub text: String,
    /// Paper vs ours.
    pub comparisons: Vec<Comparison>,
    /// Headers of the comparison table's two value columns; None: "paper"
    /// and "autoreach".
    pub columns: Option<[String; 2]>,
}

/// The whole page.
#[derive(Debug, Clone, PartialEq)]
pub struct Page<'a> {
    /// autoreach version.
    pub version: &'a str,
    /// Seeds run.
    pub seeds: &'a [u64],
    /// `--quick`.
    pub quick: bool,
    /// Experiments run.
    pub experiments: &'a [&'static str],
    /// Wall time (s).
    pub wall_s: f64,
    /// The agent's configuration against the default
    /// ([`crate::setup::Setup::agent_changes`]).
    pub agent_changes: &'a BTreeMap<String, serde_json::Value>,
    /// Sections in order.
    pub sections: &'a [Section],
    /// metrics.json.
    pub metrics: &'a BTreeMap<String, f64>,
    /// Metric keys not measured.
    pub not_measured: &'a [String],
    /// The metric keys shown first (the headline metrics), the rest at the end.
    pub headline: &'a [&'a str],
}

/// Escapes text for HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Strips the XML prolog so the SVG can be inlined.
fn inline_svg(s: &str) -> &str {
    match s.find("<svg") {
        Some(i) => &s[i..],
        None => s,
    }
}

/// The agent's configuration in a line: the default, or what changed.
fn agent_text(changes: &BTreeMap<String, serde_json::Value>) -> String {
    if changes.is_empty() {
        return "the default (the paper's)".to_string();
    }
    let list: Vec<String> = changes.iter().map(|(k, v)| format!("{k} = {v}")).collect();
    format!("changed from the default: {}", list.join("; "))
}

/// The HTML text of `page`.
pub fn html(page: &Page) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>autoreach reproduce: Jamone et al. 2012, section 6</title>\n<style>\nbody{font-family:'DejaVu Sans',sans-serif;max-width:1400px;margin:1em auto;padding:0 1em;color:#222}\ntable{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:left;font-size:14px}th{background:#eee}\n.fig{overflow-x:auto}.fig svg{max-width:100%;height:auto}section{border-top:1px solid #ccc;margin-top:1.5em}\n.nm{color:#a00}\n</style></head><body>\n");
    h.push_str("<h1>autoreach reproduce</h1>\n<p>Jamone, Natale, Nori, Metta, Sandini: <i>Autonomous online learning of reaching behavior in a humanoid robot</i>, IJHR 2012, section 6, redone on the simulated body <code>james</code>.</p>\n");
    h.push_str("<table>\n");
    let seeds = page
        .seeds
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    for (k, v) in [
        ("version", page.version.to_string()),
        ("experiments", page.experiments.join(", ")),
        ("seeds", seeds),
        (
            "protocol",
            if page.quick {
                "--quick (every trial number scaled by 1/4)".to_string()
            } else {
                "the paper's".to_string()
            },
        ),
        ("agent", agent_text(page.agent_changes)),
        ("wall time", format!("{:.1} s", page.wall_s)),
    ] {
        h.push_str(&format!("<tr><th>{k}</th><td>{}</td></tr>\n", esc(&v)));
    }
    h.push_str("</table>\n<h2>Headline metrics</h2>\n<table><tr><th>key</th><th>value</th></tr>\n");
    for k in page.headline {
        if let Some(v) = page.metrics.get(*k) {
            h.push_str(&format!(
                "<tr><td><code>{}</code></td><td>{}</td></tr>\n",
                esc(k),
                crate::reproduce::fmt_value(*v)
            ));
        }
    }
    for k in page.not_measured {
        h.push_str(&format!(
            "<tr><td><code>{}</code></td><td class=\"nm\">not yet measured</td></tr>\n",
            esc(k)
        ));
    }
    h.push_str("</table>\n");
    for s in page.sections {
        h.push_str(&format!("<section><h2>{}</h2>\n", esc(&s.title)));
        if !s.comparisons.is_empty() {
            let [a, b] = s
                .columns
                .clone()
                .unwrap_or_else(|| ["paper".into(), "autoreach".into()]);
            h.push_str(&format!(
                "<table><tr><th></th><th>{}</th><th>{}</th></tr>\n",
                esc(&a),
                esc(&b)
            ));
            for c in &s.comparisons {
                h.push_str(&format!(
                    "<tr><td>{}</td><td>{}</td><td>{}</td></tr>\n",
                    esc(&c.what),
                    esc(&c.paper),
                    esc(&c.ours)
                ));
            }
            h.push_str("</table>\n");
        }
        h.push_str(&format!(
            "<div class=\"fig\">{}</div>\n<p>{}</p></section>\n",
            inline_svg(&s.svg),
            esc(&s.text)
        ));
    }
    h.push_str(
        "<section><h2>All metrics (metrics.json)</h2>\n<table><tr><th>key</th><th>value</th></tr>\n",
    );
    for (k, v) in page.metrics {
        h.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td></tr>\n",
            esc(k),
            crate::reproduce::fmt_value(*v)
        ));
    }
    h.push_str("</table></section>\n</body></html>\n");
    h
}
