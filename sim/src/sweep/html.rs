//! `DIR/sweep.html`: one self-contained page (inline SVG drawn here, no
//! plotting library, so a headless worker writes it too): the totals, the
//! failing cases with a one-line cause and the command that re-runs each,
//! a histogram of the minimum clearance, and a map of the verdicts over
//! the two main swept parameters.

use std::fmt::Write as _;

use super::case::{CaseResult, Verdict};
use super::summary::SweepJson;

pub const HTML_FILE: &str = "sweep.html";

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const CSS: &str = "body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}\
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em}\
table{border-collapse:collapse;font-size:.9em}td,th{border:1px solid #ccc;padding:.2em .5em;text-align:left}\
th{background:#f0f0f0}.num{text-align:right}code{font-size:.85em}\
.pass{color:#125c12}.fail{color:#a04000}.error{color:#555}.collision{color:#b00000;font-weight:bold}";

/// The page.
pub fn page(s: &SweepJson) -> String {
    let mut h = String::new();
    let name = s.spec["name"].as_str().unwrap_or("sweep");
    let _ = write!(
        h,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>tvapf sweep: {n}</title><style>{CSS}</style></head><body><h1>tvapf sweep: {n}</h1><p>{} of the spec's {} cases · seed {} · tvapf {}</p>",
        s.cases.len(),
        s.spec_cases,
        s.seed,
        esc(&s.version),
        n = esc(name),
    );
    totals(&mut h, s);
    failing(&mut h, s);
    let _ = write!(h, "<h2>Minimum clearance</h2>{}", histogram(&s.cases));
    if let Some(svg) = verdict_map(&s.cases) {
        let _ = write!(h, "<h2>Verdicts over the two main parameters</h2>{svg}");
    }
    let _ = write!(h, "</body></html>");
    h
}

fn totals(h: &mut String, s: &SweepJson) {
    let t = &s.totals;
    let rows: [(&str, usize); 18] = [
        ("cases", t.cases),
        ("pass (safe and comfortable)", t.pass),
        ("safe, not comfortable", t.uncomfortable),
        ("unsafe", t.unsafe_cases),
        ("error (could not run)", t.error),
        ("cases with an ego collision", t.cases_with_ego_collision),
        ("actor–actor contacts", t.actor_contacts),
        ("zone entries (actor in bounds)", t.zone_entries_in_bounds),
        (
            "zone entries (actor out of bounds)",
            t.zone_entries_out_of_bounds,
        ),
        (
            "soundness violations (actor in bounds)",
            t.soundness_violations_in_bounds,
        ),
        (
            "soundness violations (actor out of bounds)",
            t.soundness_violations_out_of_bounds,
        ),
        ("cases with a road departure", t.cases_with_road_departure),
        ("fallbacks verified", t.fallbacks_verified),
        ("fallbacks unverified", t.fallbacks_unverified),
        ("cases with a comfort breach", t.cases_with_limit_breach),
        ("emergency fallbacks", t.emergency_fallbacks),
        ("faults injected", t.faults_injected),
        ("overtakes", t.overtakes),
    ];
    let _ = write!(h, "<h2>Totals</h2><table>");
    for (k, v) in rows {
        let _ = write!(h, "<tr><th>{k}</th><td class=\"num\">{v}</td></tr>");
    }
    let _ = write!(h, "</table>");
}

fn failing(h: &mut String, s: &SweepJson) {
    let bad: Vec<&CaseResult> = s
        .cases
        .iter()
        .filter(|c| c.verdict != Verdict::Pass)
        .collect();
    let _ = write!(h, "<h2>Failing cases ({})</h2>", bad.len());
    if bad.is_empty() {
        return;
    }
    let _ = write!(
        h,
        "<p>Re-run one with its recording and report: <code>tvapf sweep SPEC --case ID --out DIR</code>.</p><table><tr><th>id</th><th>verdict</th><th>cause</th><th>parameters</th></tr>"
    );
    for c in bad {
        let class = if c.ego_collisions > 0 {
            "collision"
        } else {
            match c.verdict {
                Verdict::Error => "error",
                Verdict::Unsafe => "collision",
                _ => "fail",
            }
        };
        let params: Vec<String> = c.params.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        let _ = write!(
            h,
            "<tr><td><code>{}</code></td><td class=\"{class}\">{:?}</td><td>{}</td><td><code>{}</code></td></tr>",
            esc(&c.id),
            c.verdict,
            esc(c.cause.as_deref().unwrap_or("")),
            esc(&params.join("; "))
        );
    }
    let _ = write!(h, "</table>");
}

const W: f64 = 860.0;
const H: f64 = 320.0;
const M: (f64, f64, f64, f64) = (60.0, 20.0, 20.0, 50.0); // left, right, top, bottom

/// Axis frame with `ticks` labels on x and y; returns the SVG prefix.
fn frame(x: (f64, f64), y: (f64, f64), xlabel: &str, ylabel: &str) -> String {
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" font-family=\"sans-serif\" font-size=\"12\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#888\"/>",
        M.0,
        M.2,
        W - M.0 - M.1,
        H - M.2 - M.3
    );
    for k in 0..=4 {
        let f = k as f64 / 4.0;
        let (px, py) = (M.0 + f * (W - M.0 - M.1), H - M.3 - f * (H - M.2 - M.3));
        let _ = write!(
            s,
            "<text x=\"{px:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            H - M.3 + 16.0,
            tick(x.0 + f * (x.1 - x.0)),
            M.0 - 6.0,
            py + 4.0,
            tick(y.0 + f * (y.1 - y.0))
        );
    }
    let _ = write!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text><text x=\"14\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 14 {:.1})\">{}</text>",
        M.0 + 0.5 * (W - M.0 - M.1),
        H - 12.0,
        esc(xlabel),
        M.2 + 0.5 * (H - M.2 - M.3),
        M.2 + 0.5 * (H - M.2 - M.3),
        esc(ylabel)
    );
    s
}

fn tick(v: f64) -> String {
    let r = if v.abs() < 1e-9 { 0.0 } else { v };
    if r.abs() >= 100.0 {
        format!("{r:.0}")
    } else {
        format!("{r:.2}")
    }
}

fn px(v: f64, (lo, hi): (f64, f64)) -> f64 {
    M.0 + (v - lo) / (hi - lo).max(1e-12) * (W - M.0 - M.1)
}

fn py(v: f64, (lo, hi): (f64, f64)) -> f64 {
    H - M.3 - (v - lo) / (hi - lo).max(1e-12) * (H - M.2 - M.3)
}

/// Histogram of the minimum clearance to any actor, 0.25 m bins up to
/// 10 m (beyond in the last bin); contacts (≤ 1 cm) in red.
fn histogram(cases: &[CaseResult]) -> String {
    let bin = 0.25;
    let n = 40;
    let mut counts = vec![0usize; n];
    for c in cases.iter().filter_map(|c| c.min_clearance_m) {
        counts[((c / bin) as usize).min(n - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let (xr, yr) = ((0.0, bin * n as f64), (0.0, top));
    let mut s = frame(
        xr,
        yr,
        "minimum clearance to any actor [m] (last bin: 10 m and more)",
        "cases",
    );
    for (k, &c) in counts.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let (x0, x1) = (px(k as f64 * bin, xr), px((k + 1) as f64 * bin, xr));
        let y = py(c as f64, yr);
        let colour = if k == 0 { "#c0392b" } else { "#2e86c1" };
        let _ = write!(
            s,
            "<rect x=\"{x0:.1}\" y=\"{y:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{colour}\"><title>{:.2}–{:.2} m: {c}</title></rect>",
            (x1 - x0 - 1.0).max(1.0),
            H - M.3 - y,
            k as f64 * bin,
            (k + 1) as f64 * bin
        );
    }
    s + "</svg>"
}

/// The first two parameters with numeric values in every case.
fn main_parameters(cases: &[CaseResult]) -> Option<(String, String)> {
    let first = cases.first()?;
    let numeric: Vec<String> = first
        .params
        .keys()
        .filter(|k| {
            cases
                .iter()
                .all(|c| c.params.get(*k).and_then(|v| v.as_f64()).is_some())
        })
        .cloned()
        .collect();
    match numeric.as_slice() {
        [a, b, ..] => Some((a.clone(), b.clone())),
        _ => None,
    }
}

/// Each case a dot at its two main parameters, coloured by verdict.
fn verdict_map(cases: &[CaseResult]) -> Option<String> {
    let (kx, ky) = main_parameters(cases)?;
    let val = |c: &CaseResult, k: &str| c.params[k].as_f64().unwrap_or(f64::NAN);
    let range = |k: &str| {
        let (lo, hi) = cases
            .iter()
            .map(|c| val(c, k))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let pad = ((hi - lo) * 0.05).max(0.5);
        (lo - pad, hi + pad)
    };
    let (xr, yr) = (range(&kx), range(&ky));
    let mut s = frame(xr, yr, &kx, &ky);
    for c in cases {
        let (colour, what) = if c.ego_collisions > 0 {
            ("#c0392b", "collision")
        } else {
            match c.verdict {
                Verdict::Pass => ("#27ae60", "pass"),
                Verdict::Uncomfortable => ("#e6b422", "safe, uncomfortable"),
                Verdict::Unsafe => ("#e67e22", "unsafe"),
                Verdict::Error => ("#7f8c8d", "error"),
            }
        };
        let _ = write!(
            s,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{colour}\" fill-opacity=\"0.7\"><title>{}: {what}</title></circle>",
            px(val(c, &kx), xr),
            py(val(c, &ky), yr),
            esc(&c.id)
        );
    }
    let legend = [
        ("#27ae60", "pass"),
        ("#e67e22", "fail"),
        ("#c0392b", "ego collision"),
        ("#7f8c8d", "error"),
    ];
    for (k, (colour, label)) in legend.iter().enumerate() {
        let x = M.0 + 10.0 + 140.0 * k as f64;
        let _ = write!(
            s,
            "<circle cx=\"{x:.1}\" cy=\"{:.1}\" r=\"5\" fill=\"{colour}\"/><text x=\"{:.1}\" y=\"{:.1}\">{label}</text>",
            M.2 + 12.0,
            x + 9.0,
            M.2 + 16.0
        );
    }
    Some(s + "</svg>")
}
