#pragma once

// Process start-up settings that must be in place before any library initialises.
//
// libgomp (used by LibTorch) reads OMP_WAIT_POLICY in its load-time constructor, so setenv() inside
// main() is too late (docs/REFERENCE.md §13: active spin-waiting makes every small op cost
// ~6 ms on this VM). EnsureRuntimeEnvironment() therefore sets OMP_WAIT_POLICY=passive and re-executes
// the current binary once when the variable is missing. Every entry point (the gigapose binary, the
// tests' main, the benchmarks) calls it first.

namespace gigapose {

// Re-execs /proc/self/exe with OMP_WAIT_POLICY=passive if it is unset. Returns normally when the
// environment is already right (or when re-exec fails, after a warning).
void EnsureRuntimeEnvironment(int argc, char** argv);

}  // namespace gigapose
