#!/usr/bin/env python3
"""Module layering of voom: no module depends on a module of its own or a higher layer.

    python3 tests/static/check_layers.py SOURCE_DIR

Reads every #include "..." of the modules' headers and sources (include/voom/, src/, export/,
viewer/, python/, examples/) and the voom_* libraries each module links in CMakeLists.txt, and
fails (exit 1, one line per violation) when a module reaches into a module of a layer not
below its own. Also fails when a library that DESIGN.md keeps behind one module is included
elsewhere (Ceres outside the optimisation files, PCL / OctoMap / Open3D outside export/,
EGL / OpenGL outside viewer/, CLI11 outside the CLI) or by any public header.
tests/, bench/ and fuzz/ may use anything.
"""
import os
import re
import sys

# Layer of each module; a module may use modules of lower layers only (README, "Library: voom::System").
LAYERS = {
    "core": 0,
    "io": 1,
    "features": 2, "objects": 2, "eval": 2,
    "map": 3, "synth": 3,
    "tracking": 4, "export": 4, "viewer": 4,
    "mapping": 5,
    "system": 6,
    "cli": 7, "python": 7, "examples": 7,
}

# Optimisation files, the only ones that may include Ceres.
CERES_FILES = {
    "src/tracking/pose_optimizer.cpp",
    "src/tracking/reprojection_residuals.h",
    "src/mapping/local_ba.cpp",
    "src/objects/refinement.cpp",
}
# Library include prefix -> the module that keeps it.
KEPT_LIBRARIES = {
    "pcl/": "export", "octomap/": "export", "open3d/": "export",
    "EGL/": "viewer", "GL/": "viewer",
    "CLI/": "cli",
}

INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')


def module_of(path):
    """Module a source file belongs to, from its path relative to the source tree."""
    parts = path.split("/")
    if parts[0] == "include":
        return "system" if parts[2] == "system.h" else parts[2]
    if parts[0] == "src":
        return parts[1]
    return parts[0]


def included_module(header):
    """Module of a quoted include: "voom/<module>/..." (public), "<module>/..." (a private
    header under src/), or None for a header of the including module's own folder."""
    parts = header.split("/")
    if parts[0] == "voom":
        return "system" if parts[1] == "system.h" else parts[1]
    if len(parts) > 1 and parts[0] in LAYERS:
        return parts[0]
    return None


def source_files(root):
    for top in ["include/voom", "src", "export", "viewer", "python", "examples"]:
        for folder, _, names in os.walk(os.path.join(root, top)):
            for name in sorted(names):
                if name.endswith((".h", ".hpp", ".cpp")):
                    yield os.path.relpath(os.path.join(folder, name), root)


def check_includes(root, problems, graph):
    for path in source_files(root):
        module = module_of(path)
        if module not in LAYERS:
            problems.append(f"{path}: module '{module}' has no layer in {__file__}")
            continue
        with open(os.path.join(root, path), encoding="utf-8") as f:
            for number, line in enumerate(f, 1):
                m = INCLUDE.match(line)
                if not m:
                    continue
                kind, header = m.groups()
                where = f"{path}:{number}"
                if kind == '"':
                    target = included_module(header)
                    if target is None or target == module:
                        continue
                    graph.setdefault(module, set()).add(target)
                    if target not in LAYERS:
                        problems.append(f"{where}: includes {header} of unknown module '{target}'")
                    elif LAYERS[target] >= LAYERS[module]:
                        problems.append(f"{where}: {module} (layer {LAYERS[module]}) includes {header} of "
                                        f"{target} (layer {LAYERS[target]})")
                    continue
                if header.startswith("ceres/") and (path not in CERES_FILES or path.startswith("include/")):
                    problems.append(f"{where}: includes <{header}> outside the optimisation files")
                for prefix, owner in KEPT_LIBRARIES.items():
                    if header.startswith(prefix) and (module != owner or path.startswith("include/")):
                        problems.append(f"{where}: includes <{header}>, kept inside {owner}/ "
                                        f"({'a public header' if path.startswith('include/') else module})")


def check_links(root, problems, graph):
    """voom_module(name dir deps...) and target_link_libraries(voom_name ...) in CMake files."""
    cmake_files = ["CMakeLists.txt", "export/CMakeLists.txt", "viewer/CMakeLists.txt", "python/CMakeLists.txt"]
    calls = re.compile(r"\b(voom_module|target_link_libraries)\s*\(([^)]*)\)", re.S)
    for name in cmake_files:
        path = os.path.join(root, name)
        if not os.path.exists(path):
            continue
        text = re.sub(r"#[^\n]*", "", open(path, encoding="utf-8").read())
        for call, body in calls.findall(text):
            words = body.split()
            if call == "voom_module":
                module, deps = words[0], words[2:]
            else:
                target = words[0]
                # The two executables (voom, and voom-export that it execs) are the CLI.
                module = {"voom": "cli", "voom-export": "cli", "voom_python": "python"}.get(target, target[len("voom_"):])
                deps = words[1:]
                if not target.startswith("voom") or module not in LAYERS:
                    continue
            for dep in deps:
                if not dep.startswith("voom_"):
                    continue
                used = dep[len("voom_"):]
                if used not in LAYERS:
                    continue
                graph.setdefault(module, set()).add(used)
                if LAYERS[used] >= LAYERS[module]:
                    problems.append(f"{name}: {module} (layer {LAYERS[module]}) links voom_{used} "
                                    f"(layer {LAYERS[used]})")


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..")
    problems, includes, links = [], {}, {}
    check_includes(root, problems, includes)
    check_links(root, problems, links)
    for line in problems:
        print(line)
    if problems:
        print(f"{len(problems)} layering problem(s)")
        return 1
    by_layer = sorted(LAYERS, key=lambda m: (LAYERS[m], m))
    for module in by_layer:
        uses = sorted(includes.get(module, set()) | links.get(module, set()), key=lambda m: (LAYERS[m], m))
        print(f"layer {LAYERS[module]} {module:9s} uses {', '.join(uses) if uses else '-'}")
    print("no module uses one of its own or a higher layer")
    return 0


if __name__ == "__main__":
    sys.exit(main())
