#!/usr/bin/env python3
"""Check the repository's links: every relative Markdown link in README.md, docs/, lab/
and python/README.md resolves to a file (and its #anchor to a heading of that Markdown
file). Exit 1 on any broken link.

    python3 lab/scripts/check_links.py            # from anywhere in the checkout
    python3 lab/scripts/check_links.py --paths    # also list repository paths cited in
                                                  # the text of tracked files that do not exist

--paths is a list to read, not a verdict (it does not change the exit code): output
prefixes (`--out lab/trade`) and examples (`runs/a.h5`) are not files. Paths holding
`*`, `<`, `{` or a capitals-only placeholder (DIR, OUT) are skipped.
"""
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
PATH = re.compile(r"(?<![\w./-])((?:docs|lab|scripts|benches|runs|python|src|tests|\.ci)/[\w./+-]*[\w/])")
TOP = ("docs", "lab", "scripts", "benches", "runs", "python", "src", "tests", ".ci")


def slug(heading):
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to '-'."""
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(path):
    with open(path, encoding="utf-8") as f:
        text = f.read()
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    return {slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", text, flags=re.M)}


def tracked():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [p for p in out.stdout.splitlines() if os.path.isfile(os.path.join(ROOT, p))]


def main():
    files = tracked()
    bad = []
    md = [p for p in files if p.endswith(".md")
          and (p == "README.md" or p.startswith(("docs/", "lab/")) or p == "python/README.md")]
    for p in md:
        with open(os.path.join(ROOT, p), encoding="utf-8") as f:
            text = f.read()
        for n, line in enumerate(text.splitlines(), 1):
            for m in LINK.finditer(line):
                t = m.group(1)
                if re.match(r"^[a-z]+:", t):
                    continue
                target, _, anchor = t.partition("#")
                full = os.path.normpath(os.path.join(ROOT, os.path.dirname(p), target)) if target \
                    else os.path.join(ROOT, p)
                if not os.path.exists(full):
                    bad.append(f"{p}:{n}: link {t}: no such file")
                elif anchor and full.endswith(".md") and anchor not in anchors(full):
                    bad.append(f"{p}:{n}: link {t}: no heading #{anchor}")
    broken = len(bad)
    for p in files if "--paths" in sys.argv[1:] else []:
        if p.endswith((".png", ".ipynb", ".csv", ".patch", ".h5", ".lock")) or p.startswith("tests/bad_input/"):
            continue
        try:
            with open(os.path.join(ROOT, p), encoding="utf-8") as f:
                lines = f.read().splitlines()
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(lines, 1):
            for m in PATH.finditer(line):
                q = m.group(1).rstrip(".")
                if any(c in q for c in "*<{") or re.search(r"/[A-Z_]+(/|$|\.)", q):
                    continue
                if not os.path.exists(os.path.join(ROOT, q)):
                    bad.append(f"{p}:{n}: path {q}: no such file or directory (--paths)")
    for b in bad:
        print(b)
    print(f"check_links: {len(md)} Markdown files; {broken} broken links"
          + (f"; {len(bad) - broken} cited paths not found" if "--paths" in sys.argv[1:] else ""),
          file=sys.stderr)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
