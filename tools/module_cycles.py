#!/usr/bin/env python3
"""Import circles between the top-level modules of each crate.

    python3 tools/module_cycles.py [ROOT]

A crate's top-level modules are its `src/<m>.rs` and `src/<m>/` files; module
`a` imports `b` when a file of `a` names `crate::b`. Prints every strongly
connected group of more than one module (a circle) and exits 1 if there is
one. Standard library only; tests/architecture.sh runs it.
"""

import re
import sys
from pathlib import Path

ROOT = Path(sys.argv[1] if len(sys.argv) > 1 else ".")


def crates():
    for toml in sorted(ROOT.glob("**/Cargo.toml")):
        if "target" in toml.parts or toml.parent == ROOT:
            continue
        src = toml.parent / "src"
        if src.is_dir():
            yield toml.parent, src


def edges(src):
    graph = {}
    for f in src.rglob("*.rs"):
        rel = f.relative_to(src).parts
        if rel[0] in ("bin", "lib.rs", "main.rs") or f.name == "tests.rs" or "tests" in rel[:-1]:
            continue
        module = rel[0][:-3] if rel[0].endswith(".rs") else rel[0]
        text = f.read_text(errors="replace")
        # Tests may reach anywhere.
        text = text.split("#[cfg(test)]", 1)[0]
        text = "\n".join(l for l in text.splitlines() if not l.lstrip().startswith("//"))
        for used in re.findall(r"crate::([a-z_][a-z0-9_]*)", text):
            if used != module:
                graph.setdefault(module, set()).add(used)
        graph.setdefault(module, set())
    return graph


def circles(graph):
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def main():
    found = 0
    for crate, src in crates():
        for group in circles(edges(src)):
            print(f"module_cycles: {crate.relative_to(ROOT)}: {' <-> '.join(group)}")
            found += 1
    sys.exit(1 if found else 0)


if __name__ == "__main__":
    main()
