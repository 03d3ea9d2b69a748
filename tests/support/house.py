"""The shape of the code, read as text (no build): the file-level import
graph of each crate and the length of each function.

* An import is a `use crate::...`, `super::...` or `self::...` path, resolved
  to the file of the longest module prefix, following a `mod.rs`'s
  `pub use child::X` re-exports to the child that defines X. A module and
  its own submodules may use each other (a `mod.rs` declares its children);
  any other ring of files importing from each other is a circle.
* A function's length is its lines from `fn` to its closing brace.

`python3 tests/support/house.py` prints both; tests/oracle/test_house.py
holds the house to them."""

import glob
import os
import re
import sys

CRATES = ["formats", "prep", "npr", "data", "train", "infer"]


def _module(root, crate, path):
    rel = os.path.relpath(path, os.path.join(root, crate, "src"))[:-3].split(os.sep)
    if rel[-1] in ("lib", "main", "mod"):
        rel = rel[:-1]
    return tuple(rel)


def _strip(src):
    """The source without its test module and comments."""
    i = src.find("#[cfg(test)]\nmod tests")
    if i >= 0:
        src = src[:i]
    return re.sub(r"//[^\n]*", "", src)


def import_graph(root, crate):
    """{module: set of modules it imports from}, over the crate's library files."""
    files = [f for f in glob.glob(os.path.join(root, crate, "src", "**", "*.rs"), recursive=True)
             if os.sep + "bin" + os.sep not in f]
    mods = {_module(root, crate, f): f for f in files}
    reexports = {}
    for m, f in mods.items():
        if f.endswith(("mod.rs", "lib.rs")):
            for mt in re.finditer(r"pub use (\w+)::(?:\{([^}]*)\}|(\w+))", open(f).read()):
                for name in (mt.group(2) or mt.group(3)).split(","):
                    name = name.strip().split(" as ")[-1].strip().split("::")[-1]
                    if name:
                        reexports[(m, name)] = m + (mt.group(1),)

    def resolve(parts):
        for k in range(len(parts), 0, -1):
            t = tuple(parts[:k])
            if t in mods:
                while k < len(parts) and (t, parts[k]) in reexports and reexports[(t, parts[k])] in mods:
                    t = reexports[(t, parts[k])]
                    k += 1
                return t
        return None

    graph = {m: set() for m in mods}
    for m, f in mods.items():
        src = _strip(open(f).read())
        for mt in re.finditer(r"\b(crate|super|self)((?:::\w+)+)(::\{([^;]*?)\})?", src):
            rest = mt.group(2).split("::")[1:]
            if mt.group(1) == "crate":
                parts = rest
            elif mt.group(1) == "super":
                parts = list(m[:-1]) + rest
                while "super" in parts:
                    k = parts.index("super")
                    parts = parts[:max(k - 1, 0)] + parts[k + 1:]
            else:
                parts = list(m) + rest
            candidates = [parts]
            if mt.group(4):
                for item in mt.group(4).split(","):
                    item = item.strip().split(" as ")[0].strip()
                    if item and "{" not in item:
                        candidates.append(parts + item.split("::")[:1])
            for c in candidates:
                t = resolve(c)
                # A module and its own submodules are one unit.
                if t is not None and t != m and t[:len(m)] != m and m[:len(t)] != t:
                    graph[m].add(t)
    return graph


def circles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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
                out.append(sorted("/".join(x) for x in comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def long_functions(folder, limit):
    """(lines, file:line, name) of every function in `folder` longer than `limit` lines."""
    found = []
    for f in sorted(glob.glob(os.path.join(folder, "**", "*.rs"), recursive=True)):
        lines = open(f).read().split("\n")
        for i, line in enumerate(lines):
            m = re.match(r"\s*(pub(\([^)]*\))?\s+)?(async\s+)?(const\s+)?(unsafe\s+)?fn\s+(\w+)", line)
            if not m:
                continue
            depth, parens, started = 0, 0, False
            for j in range(i, len(lines)):
                s = re.sub(r'"(\\.|[^"\\])*"', '""', lines[j])
                s = re.sub(r"'(\\.|[^'\\])'", "''", s).split("//")[0]
                stop = False
                for ch in s:
                    if ch in "([":
                        parens += 1
                    elif ch in ")]":
                        parens -= 1
                    elif ch == ";" and not started and parens == 0:
                        stop = True
                        break
                    elif ch == "{":
                        depth += 1
                        started = True
                    elif ch == "}":
                        depth -= 1
                if stop:
                    break
                if started and depth == 0:
                    if j - i + 1 > limit:
                        found.append((j - i + 1, f"{f}:{i + 1}", m.group(6)))
                    break
    return found


if __name__ == "__main__":
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..")
    for crate in CRATES:
        for c in circles(import_graph(root, crate)):
            print(f"circle in {crate}: {' <-> '.join(c)}")
    for crate in ("train", "infer"):
        for n, where, name in long_functions(os.path.join(root, crate, "src"), 120):
            print(f"{n} lines: {where} {name}")
