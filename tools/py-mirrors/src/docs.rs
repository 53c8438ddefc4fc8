//! Rust doc comments turned into Python docstrings and comments: rustdoc
//! links become plain code spans, layout tables are dropped (the mirrors
//! are the layout), lines are wrapped.

/// `docs` as prose: rustdoc links unwrapped, the layout table and its
/// "Size N, alignment M." line dropped; paragraphs separated by one blank
/// line.
pub fn prose(docs: &str) -> Vec<String> {
    let mut paragraphs = Vec::new();
    let mut current: Vec<&str> = Vec::new();
    let flush = |current: &mut Vec<&str>, paragraphs: &mut Vec<String>| {
        if !current.is_empty() {
            paragraphs.push(unlink(&current.join(" ")));
            current.clear();
        }
    };
    for line in docs.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('|') {
            flush(&mut current, &mut paragraphs);
        } else if !(line.starts_with("Size ") && line.contains("alignment")) {
            current.push(line);
        }
    }
    flush(&mut current, &mut paragraphs);
    paragraphs
}

/// `[`crate::X::y`]` -> `` `X.y` ``; `[`X`](path)` -> `` `X` ``.
pub fn unlink(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find("[`") {
        let Some(len) = rest[start + 2..].find("`]") else {
            break;
        };
        out.push_str(&rest[..start]);
        let path = &rest[start + 2..start + 2 + len];
        let mut path = path;
        for prefix in ["crate::", "Self::", "super::", "shared_types::"] {
            path = path.strip_prefix(prefix).unwrap_or(path);
        }
        out.push('`');
        out.push_str(&path.replace("::", "."));
        out.push('`');
        rest = &rest[start + 2 + len + 2..];
        // A link target after the brackets goes too.
        if rest.starts_with('(')
            && let Some(end) = rest.find(')')
        {
            rest = &rest[end + 1..];
        }
    }
    out.push_str(rest);
    out
}

/// `text` wrapped to lines of at most `width` characters (a longer word
/// stays whole).
pub fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// A Python docstring of `docs` at `indent` spaces, its lines within 79
/// columns (empty when there are no docs).
pub fn docstring(docs: &str, indent: usize) -> String {
    let paragraphs = prose(docs);
    if paragraphs.is_empty() {
        return String::new();
    }
    let pad = " ".repeat(indent);
    // Room for the opening quotes on the first line.
    let width = 79usize.saturating_sub(indent + 3).max(40);
    let lines: Vec<Vec<String>> = paragraphs.iter().map(|p| wrap(&escape(p), width)).collect();
    if let [only] = lines.as_slice()
        && let [line] = only.as_slice()
        && indent + line.len() + 6 <= 79
    {
        return format!("{pad}\"\"\"{line}\"\"\"\n");
    }
    let body = lines
        .iter()
        .map(|p| {
            p.iter()
                .map(|l| format!("{pad}{l}"))
                .collect::<Vec<_>>()
                .join("\n")
        })
        .collect::<Vec<_>>()
        .join("\n\n");
    format!("{pad}\"\"\"{}\n{pad}\"\"\"\n", body.trim_start())
}

/// `docs` as `#` comment lines at `indent` spaces.
pub fn comment(docs: &str, indent: usize) -> String {
    let pad = " ".repeat(indent);
    let text = prose(docs).join(" ");
    wrap(&text, 79usize.saturating_sub(indent + 2).max(40))
        .iter()
        .map(|l| format!("{pad}# {l}\n"))
        .collect()
}

/// Escapes what would end or alter a docstring.
fn escape(text: &str) -> String {
    text.replace('\\', "\\\\").replace("\"\"\"", "\\\"\\\"\\\"")
}

/// `CamelCase` -> `CAMEL_CASE` (Python enum members).
pub fn upper_snake(name: &str) -> String {
    let mut out = String::with_capacity(name.len() + 4);
    let mut previous_lower = false;
    for c in name.chars() {
        if c.is_uppercase() && previous_lower {
            out.push('_');
        }
        previous_lower = c.is_lowercase() || c.is_ascii_digit();
        out.extend(c.to_uppercase());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_become_code_spans() {
        assert_eq!(
            unlink("[`crate::TaskId`] as u32, see [`Observation::HELD_BEFORE`]."),
            "`TaskId` as u32, see `Observation.HELD_BEFORE`."
        );
        assert_eq!(unlink("a [`X`](crate::X) b"), "a `X` b");
        assert_eq!(unlink("no links [here"), "no links [here");
    }

    #[test]
    fn tables_and_the_size_line_are_dropped() {
        let docs = "One clock tick.\n\n| offset | field |\n|---|---|\n| 0 | tick |\n\nSize 96, alignment 8.";
        assert_eq!(prose(docs), ["One clock tick."]);
        assert_eq!(docstring(docs, 4), "    \"\"\"One clock tick.\"\"\"\n");
    }

    #[test]
    fn long_text_wraps_and_names_convert() {
        let lines = wrap("aaa bbb ccc ddd", 7);
        assert_eq!(lines, ["aaa bbb", "ccc ddd"]);
        assert_eq!(upper_snake("FallbackHuman"), "FALLBACK_HUMAN");
        assert_eq!(upper_snake("XrHand"), "XR_HAND");
        assert_eq!(upper_snake("Tick"), "TICK");
        assert_eq!(comment("A b.\nC d.", 4), "    # A b. C d.\n");
    }
}
