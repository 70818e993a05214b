#pragma once
/// @file
/// Child processes of the benchmarks (peers run as their own processes, so that each run's peak
/// RSS is its own) and the JSON they write.

#include <cstddef>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace vantage::apps {

/// The path of the running executable ("" if unknown).
std::string SelfExe();

/// Resident set size of this process now, bytes (VmRSS), 0 if unknown.
std::size_t CurrentRssBytes();

/// Runs argv with extra environment variables, stdout and stderr into log_path; returns the
/// exit status (128 + signal when killed, 127 when it could not start). fork + exec, not
/// posix_spawn: Linux folds the pre-exec address space's high-water RSS into the child's
/// ru_maxrss, and a vfork child shares (and would report) this process's peak; a forked one
/// starts from this process's current RSS, which a bench keeps small while engines run.
int RunProcess(const std::vector<std::string>& argv,
               const std::map<std::string, std::string>& env,
               const std::string& log_path);

/// The JSON a child wrote at path; null when it is missing or malformed.
nlohmann::json ReadJsonFile(const std::string& path);

}  // namespace vantage::apps
