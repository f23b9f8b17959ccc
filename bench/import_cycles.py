#!/usr/bin/env python3
"""File-level import graph of a Rust crate: every `use crate::a::b::...` (and `crate::a::b` paths
in code) resolved to the file that defines the longest module prefix; prints the strongly
connected components with more than one file."""
import os, re, sys
root = sys.argv[1]  # the crate's src dir
files = {}
for d, _, fs in os.walk(root):
    for f in fs:
        if f.endswith('.rs'):
            p = os.path.join(d, f)
            rel = os.path.relpath(p, root)[:-3]
            parts = rel.split(os.sep)
            if parts[-1] in ('mod', 'lib', 'main'):
                parts = parts[:-1]
            files[tuple(parts)] = p
def resolve(path):
    # longest prefix that is a module file
    for k in range(len(path), -1, -1):
        if tuple(path[:k]) in files:
            return tuple(path[:k])
    return None
edges = {k: set() for k in files}
pat = re.compile(r'\b(crate|super)((?:::[A-Za-z_][A-Za-z0-9_]*)+)')
for mod, p in files.items():
    text = open(p).read()
    # drop comments
    text = re.sub(r'//[^\n]*', '', text)
    # test modules are not part of the library's graph
    k = text.find('#[cfg(test)]')
    if k >= 0:
        text = text[:k]
    # expand `use crate::a::{b, c::d}` roughly: take the prefix before '{'
    for m in pat.finditer(text):
        base = list(mod) if m.group(1) == 'super' else []
        if m.group(1) == 'super':
            is_modfile = p.endswith('mod.rs') or p.endswith('lib.rs')
            base = list(mod) if is_modfile else list(mod[:-1])
            base = base[:-1] if is_modfile else base
        segs = [s for s in m.group(2).split('::') if s]
        while segs and segs[0] == 'super':
            base = base[:-1]; segs = segs[1:]
        tgt = resolve(base + segs)
        if tgt is not None and tgt != mod and tgt != ():
            edges[mod].add(tgt)
# Tarjan
index = {}; low = {}; st = []; on = set(); sccs = []; i = [0]
sys.setrecursionlimit(10000)
def sc(v):
    index[v] = low[v] = i[0]; i[0] += 1; st.append(v); on.add(v)
    for w in edges[v]:
        if w not in index:
            sc(w); low[v] = min(low[v], low[w])
        elif w in on:
            low[v] = min(low[v], index[w])
    if low[v] == index[v]:
        comp = []
        while True:
            w = st.pop(); on.discard(w); comp.append(w)
            if w == v: break
        if len(comp) > 1:
            sccs.append(comp)
for v in files:
    if v not in index:
        sc(v)
print(f"{root}: {len(files)} files, {sum(len(e) for e in edges.values())} edges, {len(sccs)} cycles")
for c in sccs:
    print("  cycle:", ", ".join("/".join(x) for x in sorted(c)))
