//! The README's table of the process graph is the graph's own
//! ([`shared_types::graph_table::markdown_table`]): this fails when it is
//! stale, and `TELEOP_BLESS=1 cargo test -p shared-types --test readme_graph`
//! writes the current one in.

use std::path::Path;

const START: &str = "<!-- graph-table: made from shared-types/src/graph.rs, do not edit -->\n";
const END: &str = "<!-- graph-table end -->";

#[test]
fn the_readme_shows_the_graph_as_declared() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md");
    let readme = std::fs::read_to_string(&path).expect("README.md");
    let begin = readme
        .find(START)
        .expect("the README marks the graph table")
        + START.len();
    let end = begin + readme[begin..].find(END).expect("the table's end marker");
    let want = shared_types::graph_table::markdown_table();
    if readme[begin..end] == want {
        return;
    }
    if std::env::var_os("TELEOP_BLESS").is_some() {
        let updated = format!("{}{want}{}", &readme[..begin], &readme[end..]);
        std::fs::write(&path, updated).expect("writing README.md");
        return;
    }
    panic!(
        "README.md's graph table is stale; run TELEOP_BLESS=1 cargo test -p shared-types --test readme_graph. The graph's:\n{want}"
    );
}
