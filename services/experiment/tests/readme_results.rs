//! The documentation quotes the measuring stick's output, not numbers
//! typed by hand: every `docs/results/<task>/eval.json` has its table of
//! the agents' spread verbatim in the README or a page of `docs/`, and
//! every percentage of a headline block (`<!-- headline: PATH -->` ..
//! `<!-- /headline -->`) in them is a mean success of the JSON it names.

use std::path::{Path, PathBuf};

use teleop_experiment::agents::{self, SpreadRow};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The README and the pages of `docs/`, one after the other.
fn documentation() -> String {
    let mut text = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let mut pages: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .expect("docs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    pages.sort();
    for page in pages {
        text.push_str(
            &std::fs::read_to_string(&page).unwrap_or_else(|e| panic!("{}: {e}", page.display())),
        );
    }
    text
}

fn spread_of(path: &Path) -> Vec<SpreadRow> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let json: serde_json::Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_value(json["spread"].clone())
        .unwrap_or_else(|e| panic!("{}: its spread: {e}", path.display()))
}

/// The `NN%` figures of `text`.
fn percentages(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, _) in text.match_indices('%') {
        let digits: String = text[..i]
            .chars()
            .rev()
            .take_while(char::is_ascii_digit)
            .collect();
        if !digits.is_empty() {
            out.push(format!("{}%", digits.chars().rev().collect::<String>()));
        }
    }
    out
}

#[test]
fn every_results_table_and_headline_in_the_readme_is_its_json() {
    let readme = documentation();
    let results = root().join("docs/results");
    let mut tables = 0;
    for entry in std::fs::read_dir(&results).expect("docs/results") {
        let eval = entry.expect("entry").path().join("eval.json");
        if !eval.is_file() {
            continue;
        }
        let table = agents::to_markdown(&spread_of(&eval));
        assert!(
            readme.contains(&table),
            "neither README.md nor docs/*.md quotes {} as it is; its table:\n{table}",
            eval.display()
        );
        tables += 1;
    }
    assert!(tables > 0, "no results under {}", results.display());

    let mut headlines = 0;
    for block in readme.split("<!-- headline: ").skip(1) {
        let (path, rest) = block.split_once(" -->").expect("a headline's marker ends");
        let (text, _) = rest
            .split_once("<!-- /headline -->")
            .expect("a headline block is closed");
        let means: Vec<String> = spread_of(&root().join(path))
            .iter()
            .map(|r| format!("{:.0}%", 100.0 * r.mean_success))
            .collect();
        let quoted = percentages(text);
        assert!(!quoted.is_empty(), "the headline of {path} quotes nothing");
        for q in quoted {
            assert!(
                means.contains(&q),
                "the headline quotes {q}, which is no mean success of {path} ({means:?})"
            );
        }
        headlines += 1;
    }
    assert!(headlines > 0, "the documentation has no headline block");
}

#[test]
fn percentages_are_read_as_written() {
    assert_eq!(
        percentages("from 25% to 80% (20-65% band), 100%"),
        ["25%", "80%", "65%", "100%"]
    );
}

/// `docs/results/scoreboard.md` (issue 32's targets over every test-seed
/// measurement) is what `deploy/scoreboard.py` makes of today's JSON, so a
/// new or re-run measurement cannot leave it stale.
#[test]
fn the_scoreboard_is_made_from_the_committed_results() {
    let out = std::process::Command::new("python3")
        .arg(root().join("deploy/scoreboard.py"))
        .arg(root().join("docs/results"))
        .output()
        .expect("python3 runs deploy/scoreboard.py");
    assert!(
        out.status.success(),
        "deploy/scoreboard.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let made = String::from_utf8(out.stdout).expect("utf-8");
    let committed = std::fs::read_to_string(root().join("docs/results/scoreboard.md"))
        .expect("docs/results/scoreboard.md");
    assert!(
        made == committed,
        "docs/results/scoreboard.md is stale: run `python3 deploy/scoreboard.py > docs/results/scoreboard.md`"
    );
}
