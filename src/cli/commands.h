#pragma once
// Subcommands of the `voom` binary. Each Add*Command registers its options on `app`;
// when that subcommand is chosen on the command line, `action` is set to the function
// that runs it and returns the exit code.
#include <functional>

#include <CLI/CLI.hpp>

namespace voom::cli {

using CommandAction = std::function<int()>;

void AddRunCommand(CLI::App& app, CommandAction& action);
void AddExportCommand(CLI::App& app, CommandAction& action);
void AddRenderCommand(CLI::App& app, CommandAction& action);
void AddEvalCommand(CLI::App& app, CommandAction& action);
void AddSynthCommand(CLI::App& app, CommandAction& action);
void AddCompareCommand(CLI::App& app, CommandAction& action);

// export and compare link PCL, Open3D and OctoMap, about a hundred shared libraries more than
// the other commands need (0.17 s of CPU and up to a second of wall time to load, at every
// start of `voom run`). They are built into a second executable, voom-export, beside `voom`
// (installed in libexec/voom/); `voom export ...` and `voom compare ...` replace the process
// by it with the same arguments, so what a user types, sees and gets back is unchanged.
// Registers the forwarding entry of `name` ("export" or "compare") in `voom`, listed in its --help
// as before.
void AddForwardedCommand(CLI::App& app, CommandAction& action, const char* name, int argc, char** argv);
// Replaces the process by voom-export when argv[1] names one of its commands; returns only
// when it does not (or the exec failed, with the message on stderr and `*exit_code` set).
bool ForwardToExportBinary(int argc, char** argv, int* exit_code);

inline constexpr const char* kExportDescription =
    "Export a map: sparse.pcd/.ply (map points), dense.pcd/.ply (fused keyframe depth), "
    "octomap.bt + octomap_color.ot, ellipsoids.ply/.obj/.mtl (objects), tsdf_mesh.ply (Open3D TSDF)";
inline constexpr const char* kCompareDescription =
    "Compare TEST against REF: point clouds / meshes (.ply ascii or binary, .pcd, .obj) or PNG images.\n"
    "Geometry: accuracy = distances TEST -> REF, completeness = REF -> TEST (mean, median, p90, max),\n"
    "precision / recall / F-score at each tau (Tanks and Temples), Chamfer = mean of the two means,\n"
    "Hausdorff = the larger maximum. Meshes are sampled uniformly by area; distances to a cloud go to\n"
    "its nearest point (FLANN KD-tree, as in PCL), to a mesh to its nearest triangle (Open3D BVH).\n"
    "Images: per pixel the largest channel difference; they match when at least --min-match of the\n"
    "pixels differ by at most --pixel-tolerance.\n"
    "Exit code: 0 = thresholds met (or none given), 2 = a threshold missed, 1 = bad input.";

// The shared main of both executables: parses with the commands `add_commands` registers,
// runs the chosen one, and turns errors into a message and an exit code.
int RunCommandLine(int argc, char** argv, void (*add_commands)(CLI::App&, CommandAction&, int, char**));

}  // namespace voom::cli
