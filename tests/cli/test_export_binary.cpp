// `voom export` and `voom compare` run voom-export (src/cli/commands.h): the same help, output
// and exit codes as through `voom`, `voom --help` still lists them, `voom` itself loads none of
// PCL / Open3D / OctoMap, and a `voom` without its voom-export says what is missing.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "support/test_support.h"

namespace voom {
namespace {

namespace fs = std::filesystem;

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

std::string ExportBinary() { return (fs::path(test::VoomBinary()).parent_path() / "voom-export").string(); }

TEST(ExportBinary, VoomHandsExportAndCompareOverWithTheSameArguments) {
  ASSERT_TRUE(fs::exists(ExportBinary())) << ExportBinary();
  const test::CommandResult help = test::RunVoom("--help");
  EXPECT_EQ(help.exit_code, 0);
  for (const char* name : {"run", "export", "render", "eval", "synth", "compare"}) {
    EXPECT_TRUE(Contains(help.output, std::string("\n  ") + name + " ")) << name << " missing in\n" << help.output;
  }
  for (const char* name : {"export", "compare"}) {
    const test::CommandResult via_voom = test::RunVoom(std::string(name) + " --help");
    const test::CommandResult direct = test::RunCommand("'" + ExportBinary() + "' " + name + " --help");
    EXPECT_EQ(via_voom.exit_code, 0) << via_voom.output;
    EXPECT_EQ(via_voom.output, direct.output);
    EXPECT_TRUE(Contains(via_voom.output, std::string("Usage: voom ") + name)) << via_voom.output;
  }
  // A usage error: voom-export's message and exit code 1.
  const test::CommandResult missing = test::RunVoom("compare");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_TRUE(Contains(missing.output, "REF is required")) << missing.output;
  const test::CommandResult bad = test::RunVoom("export --map /nonexistent/map.voom --out /tmp/x");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_TRUE(Contains(bad.output, "/nonexistent/map.voom")) << bad.output;
}

TEST(ExportBinary, VoomLoadsNoneOfTheExportLibraries) {
  const test::CommandResult libraries = test::RunCommand("ldd '" + test::VoomBinary() + "' 2>&1");
  ASSERT_EQ(libraries.exit_code, 0) << libraries.output;
  for (const char* library : {"libpcl_", "libOpen3D", "liboctomap"}) {
    EXPECT_FALSE(Contains(libraries.output, library)) << library << " is loaded by voom";
  }
  const test::CommandResult export_libraries = test::RunCommand("ldd '" + ExportBinary() + "' 2>&1");
  EXPECT_TRUE(Contains(export_libraries.output, "libOpen3D")) << export_libraries.output;
}

TEST(ExportBinary, WithoutVoomExportTheMessageSaysWhatIsMissing) {
  const std::string dir = test::TempDir("export_binary_alone");
  const std::string alone = dir + "/voom";
  fs::copy_file(test::VoomBinary(), alone);
  const test::CommandResult result = test::RunCommand("'" + alone + "' export --help");
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_TRUE(Contains(result.output, "voom-export")) << result.output;
  // The other commands do not need it.
  EXPECT_EQ(test::RunCommand("'" + alone + "' eval --help >/dev/null").exit_code, 0);
}

}  // namespace
}  // namespace voom
