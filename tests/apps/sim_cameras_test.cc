// SPDX-License-Identifier: Apache-2.0
// `mocap sim cameras` as a user runs it: the command serves the simulated rig in a network
// namespace of its own and says how to reach it; Aravis's own tool, started in that namespace
// with the line the command printed, streams from it (the independent client).
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <regex>
#include <string>

#include <gtest/gtest.h>

namespace {

std::string Mocap() {
  return (std::filesystem::read_symlink("/proc/self/exe").parent_path() / "mocap").string();
}

// The network namespace of a process (its inode), "" when it cannot be read.
std::string NetNamespace(const std::string& pid) {
  std::error_code ec;
  const auto target = std::filesystem::read_symlink("/proc/" + pid + "/ns/net", ec);
  return ec ? "" : target.string();
}

TEST(SimCameras, ServesTheRigInItsOwnNamespaceForAravissOwnTools) {
  const std::string command = Mocap() + " sim cameras --count 2 --fps 60 --seconds 8 2>&1";
  FILE* server = popen(command.c_str(), "r");
  ASSERT_NE(server, nullptr) << command;
  // Read the command's lines until it names its namespace.
  std::string output, pid;
  char line[512];
  const std::regex nsenter_re(R"(nsenter --net=/proc/(\d+)/ns/net)");
  while (pid.empty() && fgets(line, sizeof(line), server) != nullptr) {
    output += line;
    std::smatch m;
    const std::string text(line);
    if (std::regex_search(text, m, nsenter_re)) pid = m[1];
  }
  ASSERT_FALSE(pid.empty()) << output;
  EXPECT_NE(output.find("127.0.0.2  serial SIM00"), std::string::npos) << output;
  EXPECT_NE(output.find("127.0.0.3  serial SIM01"), std::string::npos) << output;
  // Safety first: the tool runs only if that namespace is not this one (Aravis may broadcast).
  const std::string theirs = NetNamespace(pid);
  const std::string ours = NetNamespace("self");
  ASSERT_FALSE(theirs.empty());
  ASSERT_NE(theirs, ours) << "the command did not make a namespace of its own";
  const std::string client =
      "nsenter --net=/proc/" + pid +
      "/ns/net arv-camera-test-0.8 -n 127.0.0.2 --duration 2 -a -i 8000 2>&1";
  FILE* tool = popen(client.c_str(), "r");
  ASSERT_NE(tool, nullptr);
  std::string tool_output;
  while (fgets(line, sizeof(line), tool) != nullptr) tool_output += line;
  EXPECT_EQ(pclose(tool), 0) << tool_output;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(tool_output, m, std::regex(R"(n_completed_buffers\s*=\s*(\d+))")))
      << tool_output;
  const int completed = std::stoi(m[1]);
  std::printf("arv-camera-test-0.8 through the command's namespace: %d completed buffers in 2 s\n",
              completed);
  EXPECT_GE(completed, 100);  // 60 Hz for 2 s, less the tool's start.
  EXPECT_NE(tool_output.find("device serial number   = SIM00"), std::string::npos) << tool_output;
  // The command ends by itself (--seconds) and says what it sent.
  while (fgets(line, sizeof(line), server) != nullptr) output += line;
  EXPECT_EQ(pclose(server), 0) << output;
  EXPECT_NE(output.find("frames sent"), std::string::npos) << output;
}

}  // namespace
