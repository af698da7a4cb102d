#!/usr/bin/env python3
"""The module graph of a Rust source tree, from its `use` lines and paths; fails on a circle.

Usage: scripts/modgraph.py [SRC=src]            print modules, edges and circles; exit 1 on one
       scripts/modgraph.py SRC --fns [MIN=60]   non-test functions of MIN lines or more

Comments, string and char literals and `#[cfg(test)]` modules are left out; every `use` tree,
inline `crate::`/`super::`/`self::` path and child-module path is resolved to the deepest module
file it names. A parent and its own children (a facade re-exporting them) are not counted as a
circle: only imports between modules that are not nested in each other are.
"""
import os
import re
import sys
from collections import defaultdict


def lex(s):
    """`s` without comments and literals (newlines kept, so line numbers hold)."""
    out, i, n = [], 0, len(s)
    while i < n:
        if s.startswith('//', i):
            j = s.find('\n', i)
            i = n if j < 0 else j
            continue
        if s.startswith('/*', i):
            j = s.find('*/', i)
            out.append('\n' * s[i:j].count('\n'))
            i = j + 2
            continue
        prev = s[i - 1] if i else ' '
        m = re.match(r'r(#*)"', s[i:i + 6]) if not (prev.isalnum() or prev == '_') else None
        if m:
            j = s.find('"' + m.group(1), i + m.end()) + 1 + len(m.group(1))
            out.append('""' + '\n' * s[i:j].count('\n'))
            i = j
            continue
        if s[i] == '"':
            j = i + 1
            while s[j] != '"':
                j += 2 if s[j] == '\\' else 1
            out.append('""' + '\n' * s[i:j].count('\n'))
            i = j + 1
            continue
        m = re.match(r"'(\\.[^']*|[^'\\])'", s[i:i + 12]) if s[i] == "'" else None
        if m:
            out.append("' '")
            i += m.end()
            continue
        out.append(s[i])
        i += 1
    return ''.join(out)


def block_end(s, j):
    depth = 1
    while depth:
        depth += {'{': 1, '}': -1}.get(s[j], 0)
        j += 1
    return j


def without_tests(s):
    pat = r'#\[cfg\(test\)\]\s*(pub\s+)?mod\s+\w+\s*\{'
    while (m := re.search(pat, s)):
        s = s[:m.start()] + s[block_end(s, m.end()):]
    return s


def expand(tree):
    """A `use` tree as its full paths."""
    m = re.match(r'^([\w:]*?)(?:::)?\{(.*)\}$', tree.strip(), re.S)
    if not m:
        return [re.sub(r'\s+as\s+\w+$', '', tree.strip())]
    parts, depth, cur = [], 0, ''
    for ch in m.group(2):
        depth += {'{': 1, '}': -1}.get(ch, 0)
        if ch == ',' and depth == 0:
            parts.append(cur)
            cur = ''
        else:
            cur += ch
    prefix = m.group(1)
    return [(prefix + '::' + q if prefix else q)
            for p in parts + [cur] if p.strip() for q in expand(p)]


def load(root):
    files = {}
    for dirpath, _, names in os.walk(root):
        for f in names:
            if f.endswith('.rs'):
                rel = tuple(os.path.relpath(os.path.join(dirpath, f), root)[:-3].split(os.sep))
                key = () if rel in (('lib',), ('main',)) else rel
                with open(os.path.join(dirpath, f), encoding='utf-8') as fh:
                    files[key] = lex(fh.read())
    return files


def edges_of(files):
    edges = defaultdict(set)
    for mod, s in files.items():
        s = without_tests(s)
        paths = []
        for m in re.finditer(r'\buse\s+([^;]*);', s, re.S):
            paths += expand(m.group(1))
        paths += re.findall(r'(?<![\w:])((?:crate|super|self|\w+)(?:::\w+)+)', s)
        for p in paths:
            seg = p.split('::')
            if seg[0] == 'crate':
                base, seg = (), seg[1:]
            elif seg[0] == 'super':
                base = mod
                while seg and seg[0] == 'super':
                    base, seg = base[:-1], seg[1:]
            elif seg[0] == 'self':
                base, seg = mod, seg[1:]
            elif mod + (seg[0],) in files:
                base = mod
            else:
                continue
            best, cur = None, base
            for x in seg:
                cur += (x,)
                if cur in files:
                    best = cur
                else:
                    break
            if best is None:
                best = base if base in files else None
            nested = best is not None and (best[:len(mod)] == mod or mod[:len(best)] == best)
            if best is None or best == mod or nested:
                continue
            edges[mod].add(best)
    return edges


def circles(files, edges):
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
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
                out.append(comp)

    sys.setrecursionlimit(10000)
    for v in list(files):
        if v not in index:
            visit(v)
    return out


def name(m):
    return '::'.join(m) or 'crate'


def long_functions(files, minimum):
    for mod, s in files.items():
        t = without_tests(s)
        for m in re.finditer(r'\bfn\s+(\w+)[^;{]*\{', t):
            a = t.count('\n', 0, m.start()) + 1
            b = t.count('\n', 0, block_end(t, m.end())) + 1
            if b - a + 1 >= minimum:
                print(b - a + 1, '/'.join(mod) + '.rs', a, m.group(1))


def main():
    args = sys.argv[1:]
    root = args[0] if args and not args[0].startswith('--') else 'src'
    files = load(root)
    if '--fns' in args:
        rest = args[args.index('--fns') + 1:]
        long_functions(files, int(rest[0]) if rest else 60)
        return 0
    edges = edges_of(files)
    found = circles(files, edges)
    print(f'{len(files)} modules, {sum(map(len, edges.values()))} edges, {len(found)} circles')
    for c in found:
        print('circle:', ', '.join(sorted(map(name, c))))
    return 1 if found else 0


if __name__ == '__main__':
    sys.exit(main())
