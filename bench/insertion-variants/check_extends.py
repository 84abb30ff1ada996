#!/usr/bin/env python3
"""Checks that the rows of bench/insertion-variants/ are still the settings they were run with.

Each row (NAME.toml here) is a delta over a frozen base in bases/: `extends = "bases/B.toml"`,
then the keys whose values differ from the base's. This script resolves every row the way the
TOML loader resolves `extends` and compares the result, as parsed TOML, with the row's frozen
copy in git at REV (default HEAD): same keys, same values, same types (1e-5 is a float, 1 an
int). The copies are read with `git show`, so the check works once they are gone from the
working tree; a copy at REV that itself `extends` is resolved from REV's bases.

Usage: bench/insertion-variants/check_extends.py [REV]
Exits 0 when every row matches; otherwise prints each row that differs with its differing
dotted keys and exits 1 (2 when the check could not run: a bad REV, an unreadable file).

`extends` (the loader's semantics, implemented identically here):
- a top-level string, relative to the directory of the file that holds it;
- effective(file) = deep_merge(effective(base), file's table without `extends`): for each key
  of the file, two tables merge recursively, otherwise the file's value replaces the base's
  (arrays are replaced whole); a file cannot delete a key of its base;
- bases may extend bases (chains), no cycles;
- in a base's effective table the relative strings at the dotted keys `env.scenario` and
  `init_from` are rebased onto the extending file:
  new = normpath(join(dirname(extends value), value)), normpath purely lexical.

Also checked: every row names itself (`name` = its file stem, in its own file, never from a
base: the config tests read it) and no base holds a `name`.
"""

import os
import posixpath
import subprocess
import sys
import tomllib

REBASED = ("env.scenario", "init_from")


class CheckError(Exception):
    pass


def git(root, *args):
    r = subprocess.run(["git", "-C", root, *args], capture_output=True)
    if r.returncode != 0:
        raise CheckError(f"git {' '.join(args)}: {r.stderr.decode(errors='replace').strip()}")
    return r.stdout


def working_tree_reader(root):
    def read(path):
        try:
            with open(os.path.join(root, path), "rb") as f:
                return f.read().decode()
        except OSError as e:
            raise CheckError(f"{path}: {e.strerror}")
    return read


def git_reader(root, rev):
    def read(path):
        return git(root, "show", f"{rev}:{path}").decode()
    return read


def rebase(value, extends):
    if isinstance(value, str) and not posixpath.isabs(value):
        return posixpath.normpath(posixpath.join(posixpath.dirname(extends), value))
    return value


def deep_merge(base, over):
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def load(path, read, stack=()):
    """The effective table of `path` (repo-relative, posix) and the chain of bases it extends."""
    if path in stack:
        raise CheckError(f"extends cycle: {' -> '.join(stack + (path,))}")
    try:
        table = tomllib.loads(read(path))
    except tomllib.TOMLDecodeError as e:
        raise CheckError(f"{path}: {e}")
    if "extends" not in table:
        return table, []
    ext = table.pop("extends")
    if not isinstance(ext, str) or posixpath.isabs(ext):
        raise CheckError(f"{path}: extends must be a relative path (a string), not {ext!r}")
    base_path = posixpath.normpath(posixpath.join(posixpath.dirname(path), ext))
    base, chain = load(base_path, read, stack + (path,))
    for dotted in REBASED:
        *parents, last = dotted.split(".")
        t = base
        for p in parents:
            t = t.get(p)
            if not isinstance(t, dict):
                break
        else:
            if last in t:
                t[last] = rebase(t[last], ext)
    return deep_merge(base, table), [base_path] + chain


def typed(v):
    """A value as a comparable key that tells int from float and bool from int."""
    if isinstance(v, dict):
        return ("table", tuple(sorted((k, typed(x)) for k, x in v.items())))
    if isinstance(v, list):
        return ("array", tuple(typed(x) for x in v))
    return (type(v).__name__, repr(v))


def differences(a, b, prefix=""):
    """Dotted keys where tables a (effective) and b (frozen) differ, with what each holds."""
    out = []
    for k in sorted(set(a) | set(b)):
        key = prefix + k
        if k not in b:
            out.append(f"{key}: {a[k]!r} in the delta, absent from the frozen copy")
        elif k not in a:
            out.append(f"{key}: absent from the delta, {b[k]!r} in the frozen copy")
        elif isinstance(a[k], dict) and isinstance(b[k], dict):
            out += differences(a[k], b[k], key + ".")
        elif typed(a[k]) != typed(b[k]):
            out.append(f"{key}: {a[k]!r} ({type(a[k]).__name__}) in the delta, "
                       f"{b[k]!r} ({type(b[k]).__name__}) in the frozen copy")
    return out


def main(argv):
    if len(argv) > 2 or (len(argv) == 2 and argv[1].startswith("-")):
        print(__doc__.split("\n\n")[2], file=sys.stderr)
        return 2
    rev = argv[1] if len(argv) == 2 else "HEAD"
    here = os.path.dirname(os.path.realpath(__file__))
    root = git(here, "rev-parse", "--show-toplevel").decode().strip()
    rel = os.path.relpath(here, os.path.realpath(root)).replace(os.sep, "/")
    commit = git(root, "rev-parse", "--verify", "--short", f"{rev}^{{commit}}").decode().strip()

    rows = sorted(f[:-5] for f in os.listdir(here)
                  if f.endswith(".toml") and os.path.isfile(os.path.join(here, f)))
    frozen = []
    for line in git(root, "ls-tree", f"{commit}:{rel}").decode().splitlines():
        meta, name = line.split("\t", 1)
        if meta.split()[1] == "blob" and name.endswith(".toml"):
            frozen.append(name[:-5])
    wt, at_rev = working_tree_reader(root), git_reader(root, commit)

    bad = []
    for name in sorted(set(frozen) - set(rows)):
        bad.append((name, [f"at {rev} but not in the working tree"]))
    for name in sorted(set(rows) - set(frozen)):
        bad.append((name, [f"in the working tree but not at {rev}: no frozen copy to compare"]))

    per_base = {}
    bases = set()
    ok = 0
    for name in sorted(set(rows) & set(frozen)):
        path = f"{rel}/{name}.toml"
        problems = []
        effective, chain = load(path, wt)
        expected, _ = load(path, at_rev)
        problems += differences(effective, expected)
        own = tomllib.loads(wt(path))
        if own.get("name") != name:
            problems.append(f"name: the row's own file must hold name = {name!r} "
                            f"(it holds {own.get('name')!r})")
        for b in chain:
            bases.add(b)
            if "name" in tomllib.loads(wt(b)):
                problems.append(f"name: the base {b} holds a name (a row's name is its own)")
        if chain:
            per_base.setdefault(" -> ".join(chain), []).append(name)
        if problems:
            bad.append((name, problems))
        else:
            ok += 1

    for name, problems in bad:
        print(f"DIFFERS {name}.toml")
        for p in problems:
            print(f"    {p}")
    print(f"{ok} of {len(set(rows) | set(frozen))} rows of {rel}/ resolve to their frozen "
          f"copies at {rev} ({commit}); {sum(map(len, per_base.values()))} extend a base "
          f"(count, the base they extend -> what that base extends):")
    for chain, names in sorted(per_base.items()):
        print(f"    {len(names):3d}  {chain.replace(rel + '/', '')}")
    base_dir = os.path.join(here, "bases")
    present = os.listdir(base_dir) if os.path.isdir(base_dir) else []
    for u in sorted({f"{rel}/bases/{f}" for f in present if f.endswith(".toml")} - bases):
        print(f"    note: {u} is extended by no row")
    return 1 if bad else 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv))
    except CheckError as e:
        print(f"check_extends: {e}", file=sys.stderr)
        sys.exit(2)
