#!/usr/bin/env python3
"""Every configuration key is read by the code.

    python3 tests/static/check_config_keys.py SOURCE_DIR

The keys are the v("Key", member, required) lines of include/voom/core/config.h (the one list
that loading, --set, saving and checking go through). A key's member counts as read when it
appears as `.member` or `->member` in a source file other than the config's own (the
libraries, export/, viewer/, python/), or by name in one of SystemConfig's helper methods
(e.g. CloseDepth(), MaxFramesBetweenKeyframes()); its declaration, its Visit() line and its
validation in SystemConfig::Check() do not count. A key nobody reads fails (exit 1): remove it
or wire it.
"""
import os
import re
import sys

VISIT = re.compile(r'v\("([^"]+)",\s*([\w.]+),\s*(?:true|false)\)')


def strip_comments(text):
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    return re.sub(r"//[^\n]*", "", text)


def without_function(text, signature):
    """`text` without the function starting at `signature` (brace-matched)."""
    start = text.find(signature)
    if start < 0:
        return text
    depth, i = 0, text.index("{", start)
    while i < len(text):
        depth += {"{": 1, "}": -1}.get(text[i], 0)
        if depth == 0:
            return text[:start] + text[i + 1:]
        i += 1
    return text[:start]


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..")
    header_path = os.path.join(root, "include/voom/core/config.h")
    header = strip_comments(open(header_path, encoding="utf-8").read())
    keys = VISIT.findall(header)
    if len(keys) < 40:
        print(f"{header_path}: found only {len(keys)} keys; the Visit() lines changed shape?")
        return 1
    # SystemConfig's own helpers: config.h without its declarations and Visit() lines, and
    # config.cpp without Check() (validation is not a use).
    declaration = re.compile(r"^\s*[\w:<>]+\s+\w+(\s*,\s*\w+\s*=[^,;]+)*\s*=\s*[^;]+;\s*$")
    helpers = "\n".join(line for line in header.splitlines() if "v(\"" not in line and not declaration.match(line))
    config_cpp = strip_comments(open(os.path.join(root, "src/core/config.cpp"), encoding="utf-8").read())
    helpers += without_function(config_cpp, "void SystemConfig::Check() const")
    others = []
    for top in ["include/voom", "src", "export", "viewer", "python"]:
        for folder, _, names in os.walk(os.path.join(root, top)):
            for name in names:
                path = os.path.relpath(os.path.join(folder, name), root)
                if name.endswith((".h", ".cpp")) and path not in ("include/voom/core/config.h", "src/core/config.cpp"):
                    others.append(strip_comments(open(os.path.join(root, path), encoding="utf-8").read()))
    code = "\n".join(others)
    unused = []
    for key, member in keys:
        field = member.split(".")[-1]
        if re.search(r"(\.|->)" + field + r"\b", code) or re.search(r"\b" + re.escape(member) + r"\b", helpers):
            continue
        unused.append(f"{key} ({member}) is validated but never read")
    for line in unused:
        print(line)
    if unused:
        print(f"{len(unused)} of {len(keys)} configuration keys unused: remove them or wire them")
        return 1
    print(f"all {len(keys)} configuration keys are read by the code")
    return 0


if __name__ == "__main__":
    sys.exit(main())
