#pragma once

// Process start-up settings that must be in place before any library initialises.
//
// libgomp (used by LibTorch) reads OMP_WAIT_POLICY in its load-time constructor, so setenv() inside
// main() is too late (docs/REFERENCE.md §13: active spin-waiting makes every small op cost
// ~6 ms on this VM). EnsureRuntimeEnvironment() therefore sets OMP_WAIT_POLICY=passive and re-executes
// the current binary once when the variable is missing. Every entry point (the gigapose binary, the
// tests' main, the benchmarks) calls it first.
//
// It also keeps glibc malloc from returning large blocks to the kernel after every use (ConfigureAllocator):
// by default each allocation over 128 kB-32 MB is a fresh mmap whose pages the kernel zero-fills on first touch,
// and LibTorch allocates every activation anew, so on this VM page faults took a third of the network time
// (perf, docs/BENCHMARKS.md "Session 5": the coarse estimate 2x faster, results bit-identical).


namespace gigapose {

// Re-execs /proc/self/exe with OMP_WAIT_POLICY=passive if it is unset. Returns normally when the
// environment is already right (or when re-exec fails, after a warning).
// Calls ConfigureAllocator() first.
void EnsureRuntimeEnvironment(int argc, char** argv);

// glibc malloc tuning for large, short-lived buffers: blocks up to 32 MB come from the heap (M_MMAP_THRESHOLD),
// the heap grows in steps of 64 MB (M_TOP_PAD) and keeps up to 1 GB of freed memory at its top (M_TRIM_THRESHOLD)
// instead of unmapping it. Does nothing when the user set any of MALLOC_MMAP_THRESHOLD_, MALLOC_TRIM_THRESHOLD_,
// MALLOC_TOP_PAD_ (glibc's own variables, which then apply) or GIGAPOSE_DEFAULT_MALLOC=1. Returns whether it
// changed the settings.
bool ConfigureAllocator();

}  // namespace gigapose
