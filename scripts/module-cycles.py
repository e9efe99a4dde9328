#!/usr/bin/env python3
"""Report import cycles among the top-level modules of each crate under crates/.

For every crate root (src/lib.rs and src/main.rs are separate roots), the top-level
modules are the `mod NAME;` / `mod NAME { ... }` items of the root file. A module's code is
its file (src/NAME.rs or src/NAME/mod.rs) and every file below src/NAME/. A module A
depends on B when A's code names B by `crate::B`, by `crate::ITEM` where the root
re-exports ITEM from B (`pub use B::ITEM;`), by `use crate::{B, ...}`, or by a chain of
`super::` that climbs to the crate root and then names B.

Comments, string literals and test-only code (items under `#[cfg(test)]`, and the files of
`#[cfg(test)] mod NAME;`) are left out: a unit test may use any module of its crate without
that being a layering dependency. `--tests` counts them too.

Usage: scripts/module-cycles.py [--tests] [--edges] [CRATE ...]
(CRATE: a directory name under crates/; all crates when none is given). Prints, per crate
root, its modules and dependencies in brief and every cycle found; exits 1 when there is a
cycle, 2 on bad usage.
"""

import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def strip_comments_and_strings(src):
    """`src` with comments, string and char literals replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(src)
    while i < n:
        c = src[i]
        if src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif src.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if src.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif src.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(re.sub(r"[^\n]", " ", src[i:j]))
            i = j
        elif c == "r" and re.match(r'r#*"', src[i:i + 258]) and not re.match(
            r"[A-Za-z0-9_]", src[i - 1:i] if i else " "
        ):
            hashes = re.match(r'r(#*)"', src[i:]).group(1)
            end = src.find('"' + hashes, i + len(hashes) + 2)
            end = n if end < 0 else end + 1 + len(hashes)
            out.append(re.sub(r"[^\n]", " ", src[i:end]))
            i = end
        elif c == '"':
            j = i + 1
            while j < n and src[j] != '"':
                j += 2 if src[j] == "\\" else 1
            out.append(re.sub(r"[^\n]", " ", src[i:j + 1]))
            i = j + 1
        elif c == "'":
            # A char literal ('a', '\n', '\u{..}'), not a lifetime ('a).
            m = re.match(r"'(\\[^']*|[^\\'])'", src[i:i + 12])
            if m:
                out.append(" " * len(m.group(0)))
                i += len(m.group(0))
            else:
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def item_end(src, start):
    """End offset of the item starting at `start`: its `;` or its balanced `{ }` block."""
    depth, j, n = 0, start, len(src)
    while j < n:
        ch = src[j]
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        elif ch == ";" and depth == 0:
            return j + 1
        elif ch == "{" and depth == 0:
            d = 0
            while j < n:
                if src[j] == "{":
                    d += 1
                elif src[j] == "}":
                    d -= 1
                    if d == 0:
                        return j + 1
                j += 1
            return n
        j += 1
    return n


CFG_TEST = re.compile(r"#\s*\[\s*cfg\s*\(\s*test\s*\)\s*\]")
ATTR = re.compile(r"\s*#\s*\[")


def strip_test_items(src):
    """`src` without the items under `#[cfg(test)]`; and the names of `#[cfg(test)] mod X;`."""
    test_mods = []
    while True:
        m = CFG_TEST.search(src)
        if not m:
            return src, test_mods
        j = m.end()
        # Further attributes of the same item.
        while True:
            a = ATTR.match(src, j)
            if not a:
                break
            j = item_end_attr(src, a.end())
        end = item_end(src, j)
        mm = re.match(r"\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+(" + IDENT + r")\s*;", src[j:end])
        if mm:
            test_mods.append(mm.group(1))
        src = src[: m.start()] + re.sub(r"[^\n]", " ", src[m.start():end]) + src[end:]


def item_end_attr(src, j):
    """Offset after the `]` closing an attribute whose `#[` ends just before `j`."""
    depth = 1
    while j < len(src) and depth:
        if src[j] == "[":
            depth += 1
        elif src[j] == "]":
            depth -= 1
        j += 1
    return j


MOD_DECL = re.compile(
    r"(?:^|[;{}\]\s])(?:pub(?:\s*\([^)]*\))?\s+)?mod\s+(" + IDENT + r")\s*(;|\{)"
)


def inline_mods(src):
    """(name, start, end) of each inline `mod NAME { ... }` in `src`."""
    out = []
    for m in MOD_DECL.finditer(src):
        if m.group(2) == "{":
            start = m.end() - 1
            out.append((m.group(1), start, item_end(src, start)))
    return out


def module_path_at(file_path, mods, offset):
    """The module path at `offset` of a file whose own path is `file_path`."""
    inner = [name for name, s, e in sorted(mods, key=lambda t: t[1]) if s <= offset < e]
    return file_path + inner


def read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def files_of(src_dir, name):
    """The files of top-level module `name`: (path, module path within the crate)."""
    out = []
    for own in (os.path.join(src_dir, name + ".rs"), os.path.join(src_dir, name, "mod.rs")):
        if os.path.isfile(own):
            out.append((own, [name]))
    sub = os.path.join(src_dir, name)
    if os.path.isdir(sub):
        for dirpath, _, names in os.walk(sub):
            for fn in sorted(names):
                if not fn.endswith(".rs"):
                    continue
                full = os.path.join(dirpath, fn)
                if fn == "mod.rs" and dirpath == sub:
                    continue
                rel = os.path.relpath(full, src_dir)[: -len(".rs")].split(os.sep)
                if rel[-1] == "mod":
                    rel = rel[:-1]
                out.append((full, rel))
    return out


def root_reexports(root_src, modules):
    """Map of names the root re-exports (`pub use MOD::...`) to the module they come from."""
    names = {}
    for m in re.finditer(r"pub\s+use\s+(?:crate::|self::)?(" + IDENT + r")::", root_src):
        mod = m.group(1)
        if mod not in modules:
            continue
        end = item_end(root_src, m.end())
        body = root_src[m.end():end]
        for ident in re.findall(IDENT, body):
            if ident not in ("as", "self", "super", "crate"):
                names.setdefault(ident, mod)
    return names


def group_heads(src, brace):
    """The first name of each entry of the `{ ... }` use group opening at `brace`."""
    body = src[brace + 1:item_end(src, brace) - 1]
    while True:
        flat = re.sub(r"\{[^{}]*\}", "", body)
        if flat == body:
            break
        body = flat
    heads = []
    for entry in body.split(","):
        w = re.match(r"\s*(" + IDENT + r")", entry)
        if w:
            heads.append(w.group(1))
    return heads


def refs_in(src, file_path, modules, reexports):
    """Top-level modules named by the code `src` of the file whose module path is
    `file_path` (its own module included; the caller drops self-edges)."""
    found = set()
    mods = inline_mods(src)

    def target(first):
        if first in modules:
            return first
        return reexports.get(first)

    # crate::X and use crate::{X, Y::..}
    for m in re.finditer(r"\bcrate\s*::\s*(\{|" + IDENT + r")", src):
        if m.group(1) == "{":
            for w in group_heads(src, m.end() - 1):
                if target(w):
                    found.add(target(w))
        else:
            t = target(m.group(1))
            if t:
                found.add(t)
    # super::super::...::X
    for m in re.finditer(r"\b((?:super\s*::\s*)+)(" + IDENT + r"|\{)", src):
        ups = m.group(1).count("super")
        path = module_path_at(file_path, mods, m.start())
        if ups > len(path):
            continue
        base = path[: len(path) - ups]
        if base:
            found.add(base[0])
            continue
        if m.group(2) == "{":
            for w in group_heads(src, m.end() - 1):
                if target(w):
                    found.add(target(w))
        else:
            t = target(m.group(2))
            if t:
                found.add(t)
    return found


def analyse_root(src_dir, root_file, with_tests):
    """(modules, edges {a: {b: [files]}}) of the crate whose root is `root_file`."""
    raw = strip_comments_and_strings(read(root_file))
    root_src, test_mods = (raw, []) if with_tests else strip_test_items(raw)
    modules = []
    for m in MOD_DECL.finditer(root_src):
        modules.append(m.group(1))
    inline = {name: (s, e) for name, s, e in inline_mods(root_src)}
    reexports = root_reexports(root_src, set(modules))
    edges = {m: {} for m in modules}
    for mod in modules:
        sources = []
        if mod in inline:
            s, e = inline[mod]
            sources.append((root_file, [mod], root_src[s:e]))
        for path, mpath in files_of(src_dir, mod):
            sources.append((path, mpath, None))
        excluded = set()
        for path, mpath, text in sources:
            if any(path.startswith(x) for x in excluded):
                continue
            if text is None:
                text = strip_comments_and_strings(read(path))
                if not with_tests:
                    text, tmods = strip_test_items(text)
                    base = os.path.dirname(path) if os.path.basename(path) == "mod.rs" else path[:-3]
                    for t in tmods:
                        excluded.add(os.path.join(base, t + ".rs"))
                        excluded.add(os.path.join(base, t) + os.sep)
            for t in refs_in(text, mpath, set(modules), reexports):
                if t != mod:
                    edges[mod].setdefault(t, []).append(os.path.relpath(path, ROOT))
    return modules, edges


def cycles(modules, edges):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in modules:
        if v not in index:
            visit(v)
    return out


def one_cycle(comp, edges):
    """A concrete cycle through the first module of the component `comp`."""
    start, members = comp[0], set(comp)
    prev, queue = {start: None}, [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(edges[v]):
            if w not in members:
                continue
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return list(reversed(path)) + [start]
            if w not in prev:
                prev[w] = v
                queue.append(w)
    return comp


def main(argv):
    with_tests = "--tests" in argv
    show_edges = "--edges" in argv
    names = [a for a in argv if not a.startswith("--")]
    bad = [a for a in argv if a.startswith("--") and a not in ("--tests", "--edges")]
    if bad:
        print(f"unknown option {bad[0]}\n{__doc__}", file=sys.stderr)
        return 2
    crates_dir = os.path.join(ROOT, "crates")
    crates = names or sorted(os.listdir(crates_dir))
    found_cycle = False
    for crate in crates:
        src_dir = os.path.join(crates_dir, crate, "src")
        if not os.path.isdir(src_dir):
            print(f"{crate}: no such crate (no {os.path.relpath(src_dir, ROOT)})", file=sys.stderr)
            return 2
        for root in ("lib.rs", "main.rs"):
            root_file = os.path.join(src_dir, root)
            if not os.path.isfile(root_file):
                continue
            label = f"{crate} ({root[:-3]})"
            modules, edges = analyse_root(src_dir, root_file, with_tests)
            n_edges = sum(len(v) for v in edges.values())
            comps = cycles(modules, edges)
            verdict = "no cycle" if not comps else f"{len(comps)} cycle(s)"
            print(f"{label}: {len(modules)} modules, {n_edges} dependencies, {verdict}")
            if show_edges:
                for a in modules:
                    if edges[a]:
                        print(f"  {a} -> {', '.join(sorted(edges[a]))}")
            for comp in comps:
                found_cycle = True
                cyc = one_cycle(comp, edges)
                print(f"  cycle among {{{', '.join(comp)}}}: {' -> '.join(cyc)}")
                for a, b in zip(cyc, cyc[1:]):
                    print(f"    {a} -> {b}: {', '.join(sorted(set(edges[a][b])))}")
    return 1 if found_cycle else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
