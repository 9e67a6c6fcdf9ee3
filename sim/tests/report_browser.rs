//! The report as a reader sees it: `report.html` of the paper scenario and
//! of `blocked_lane`, rendered by headless Chromium (Debian's `chromium`),
//! with a script (`tests/browser/check.js`) that measures every SVG text's
//! box in the page. No text may leave its figure, labels may not overlap,
//! and every figure must draw data.
//!
//! Without Chromium the test says so and passes, except under CI (the
//! `CI` variable set), where `.ci/run` installs it and its absence fails.
//! With `TVAPF_REPORT_SHOTS=DIR` it also saves a screenshot of every
//! figure to `DIR/<scenario>/<figure>.png`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn chromium() -> Option<PathBuf> {
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find_map(|name| {
            let out = Command::new("which").arg(name).output().ok()?;
            out.status
                .success()
                .then(|| PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()))
        })
}

fn headless(chrome: &Path) -> Command {
    let mut c = Command::new(chrome);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        "--allow-file-access-from-files",
    ]);
    c
}

/// `%XX` escapes back to bytes (what the script's encodeURIComponent wrote).
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            out.push(u8::from_str_radix(&s[i + 1..i + 3], 16).expect("hex escape"));
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).expect("UTF-8")
}

/// Every figure's measurements from the rendered page.
fn measure(chrome: &Path, report: &Path) -> serde_json::Value {
    let html = std::fs::read_to_string(report).unwrap();
    let script = include_str!("browser/check.js");
    let page = report.with_file_name("check.html");
    std::fs::write(
        &page,
        html.replace("</body>", &format!("<script>{script}</script></body>")),
    )
    .unwrap();
    let out = headless(chrome)
        .args(["--window-size=1000,1200", "--dump-dom"])
        .arg(format!("file://{}", page.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&out.stdout);
    // The last one: the script's own text names the element too.
    let start = dom
        .rfind("<pre id=\"tvapf-check\">")
        .unwrap_or_else(|| panic!("no check output: {}", String::from_utf8_lossy(&out.stderr)))
        + "<pre id=\"tvapf-check\">".len();
    let end = start + dom[start..].find("</pre>").unwrap();
    serde_json::from_str(&percent_decode(&dom[start..end])).unwrap()
}

/// One screenshot per figure, each figure alone on a page.
fn screenshots(chrome: &Path, report: &Path, dir: &Path) {
    let html = std::fs::read_to_string(report).unwrap();
    let head_end = html.find("<body>").map_or(0, |i| i + "<body>".len());
    std::fs::create_dir_all(dir).unwrap();
    let mut rest = &html[..];
    while let Some(i) = rest.find("<figure id=\"") {
        let id_end = rest[i + 12..].find('"').unwrap() + i + 12;
        let id = &rest[i + 12..id_end];
        let end = rest[i..].find("</figure>").unwrap() + i + "</figure>".len();
        let page = dir.join(format!("{id}.html"));
        std::fs::write(
            &page,
            format!("{}{}</body></html>", &html[..head_end], &rest[i..end]),
        )
        .unwrap();
        let png = dir.join(format!("{id}.png"));
        let size = if id == "fig5c" { "960,1000" } else { "960,700" };
        headless(chrome)
            .arg(format!("--window-size={size}"))
            .arg(format!("--screenshot={}", png.display()))
            .arg(format!("file://{}", page.display()))
            .output()
            .unwrap();
        std::fs::remove_file(page).ok();
        rest = &rest[end..];
    }
}

#[test]
fn the_reports_render_with_no_clipped_or_overlapping_text_and_data_in_every_figure() {
    let Some(chrome) = chromium() else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have chromium (.ci/run installs it)"
        );
        eprintln!("skipped: no chromium on this machine");
        return;
    };
    let tmp = std::env::temp_dir().join(format!("tvapf-browser-{}", std::process::id()));
    std::fs::remove_dir_all(&tmp).ok();
    let mut problems = Vec::new();
    for name in ["paper_overtake", "blocked_lane"] {
        let out = tmp.join(name);
        let o = Command::new(env!("CARGO_BIN_EXE_tvapf"))
            .arg("run")
            .arg(repo().join(format!("scenarios/{name}.toml")))
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            o.status.code().is_some_and(|c| c <= 1),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let report = out.join("report.html");
        let m = measure(&chrome, &report);
        let figures = m["figures"].as_array().unwrap();
        assert!(figures.len() >= 8, "{name}: {} figures", figures.len());
        for f in figures {
            let id = f["id"].as_str().unwrap();
            let list = |k: &str| {
                f[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_str().unwrap().to_string())
                    .collect::<Vec<_>>()
            };
            for c in list("clipped") {
                problems.push(format!("{name} {id}: clipped text {c}"));
            }
            for o in list("overlaps") {
                problems.push(format!("{name} {id}: overlapping text {o}"));
            }
            if f["marks"].as_u64().unwrap() < 5 {
                problems.push(format!("{name} {id}: no data drawn"));
            }
            if f["texts"].as_u64().unwrap() < 3 {
                problems.push(format!("{name} {id}: no axis labels"));
            }
        }
        if let Some(dir) = std::env::var_os("TVAPF_REPORT_SHOTS") {
            screenshots(&chrome, &report, &PathBuf::from(dir).join(name));
        }
    }
    std::fs::remove_dir_all(&tmp).ok();
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
