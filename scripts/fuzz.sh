#!/usr/bin/env bash
# Fuzzes the readers of untrusted files with libFuzzer (fuzz/, docs/FUZZING.md). Not run by CI.
#
#   scripts/fuzz.sh                     build the fuzzers if needed, run every target for FUZZ_SECONDS each
#   scripts/fuzz.sh ply detections      only these targets (names as in fuzz/<name>_fuzzer.cc)
#   scripts/fuzz.sh --list              the targets
#   scripts/fuzz.sh --repro ply FILE... run one target on saved inputs (a crash artifact, a regression input)
#
# Environment (defaults in brackets):
#   FUZZ_SECONDS [120]    budget per target, seconds of fuzzing (-max_total_time)
#   FUZZ_BUILD_DIR [<repo>/build-fuzz]  the clang build of fuzz/CMakeLists.txt; also holds the working corpora
#                         (corpus/<target>, grown from the seeds of fuzz/corpus/<target>), the crash artifacts
#                         (artifacts/<target>/) and the logs (logs/<target>.log)
#   FUZZ_CXX [clang++-14] FUZZ_JOBS [2] build compiler and parallelism (the build runs under nice -n 5)
#   FUZZ_TIMEOUT [10]     seconds one input may take before it is reported as a hang
#   FUZZ_RSS_MB [2048] FUZZ_MALLOC_MB [512]  memory limits (a single allocation over FUZZ_MALLOC_MB is a finding)
#   FUZZ_ARGS             more libFuzzer flags, e.g. "-jobs=2 -workers=2"
#
# Prints the executions of each target and exits 1 when a target reported a crash, a hang, a sanitizer report or
# a contract violation (fuzz/fuzz_common.h); the input is then in artifacts/<target>/.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${FUZZ_BUILD_DIR:-$root/build-fuzz}"
seconds="${FUZZ_SECONDS:-120}"
cxx="${FUZZ_CXX:-clang++-14}"
jobs="${FUZZ_JOBS:-2}"
timeout_s="${FUZZ_TIMEOUT:-10}"
rss_mb="${FUZZ_RSS_MB:-2048}"
malloc_mb="${FUZZ_MALLOC_MB:-512}"
all_targets=(ply vrml results_csv detections camera template_bank template_bank_header weight_file weight_pickle
             example_json)

dict_of() {
  case "$1" in
    ply) echo "$root/fuzz/dict/ply.dict" ;;
    vrml) echo "$root/fuzz/dict/vrml.dict" ;;
    results_csv) echo "$root/fuzz/dict/results_csv.dict" ;;
    detections | camera | template_bank | template_bank_header | example_json) echo "$root/fuzz/dict/json.dict" ;;
    weight_file | weight_pickle) echo "$root/fuzz/dict/pickle.dict" ;;
  esac
}

build_fuzzers() {
  if ! command -v "$cxx" > /dev/null; then
    echo "fuzz.sh: $cxx not found: apt-get install -y clang-14 libclang-rt-14-dev lld-14" >&2
    exit 2
  fi
  if [[ ! -f "$build/build.ninja" ]]; then
    nice -n 5 cmake -S "$root/fuzz" -B "$build" -G Ninja -DCMAKE_CXX_COMPILER="$cxx" > /dev/null
  fi
  local names=()
  for t in "$@"; do names+=("${t}_fuzzer"); done
  nice -n 5 cmake --build "$build" -j "$jobs" --target "${names[@]}"
}

check_target() {
  local t
  for t in "${all_targets[@]}"; do [[ "$t" == "$1" ]] && return 0; done
  echo "fuzz.sh: unknown target '$1' (targets: ${all_targets[*]})" >&2
  exit 2
}

if [[ "${1:-}" == "--list" ]]; then
  printf '%s\n' "${all_targets[@]}"
  exit 0
fi
if [[ "${1:-}" == "--repro" ]]; then
  [[ $# -ge 3 ]] || { echo "usage: scripts/fuzz.sh --repro TARGET FILE..." >&2; exit 2; }
  target="$2"
  shift 2
  check_target "$target"
  build_fuzzers "$target"
  mkdir -p "$build/tmp/$target"
  TMPDIR="$build/tmp/$target" LSAN_OPTIONS="suppressions=$root/fuzz/lsan.supp" "$build/${target}_fuzzer" -runs=1 "$@"
  exit $?
fi

targets=("$@")
[[ ${#targets[@]} -gt 0 ]] || targets=("${all_targets[@]}")
for t in "${targets[@]}"; do check_target "$t"; done
build_fuzzers "${targets[@]}"

mkdir -p "$build/logs"
summary=()
failed=0
for t in "${targets[@]}"; do
  work="$build/corpus/$t"
  artifacts="$build/artifacts/$t"
  tmp="$build/tmp/$t"
  log="$build/logs/$t.log"
  rm -rf "$tmp"
  mkdir -p "$work" "$artifacts" "$tmp"
  dict="$(dict_of "$t")"
  echo "== $t: ${seconds} s (log: $log)"
  set +e
  # shellcheck disable=SC2086
  TMPDIR="$tmp" LSAN_OPTIONS="suppressions=$root/fuzz/lsan.supp${LSAN_OPTIONS:+:$LSAN_OPTIONS}" \
    nice -n 5 "$build/${t}_fuzzer" "$work" "$root/fuzz/corpus/$t" -dict="$dict" \
    -max_total_time="$seconds" -timeout="$timeout_s" -rss_limit_mb="$rss_mb" -malloc_limit_mb="$malloc_mb" \
    -artifact_prefix="$artifacts/" -print_final_stats=1 ${FUZZ_ARGS:-} > "$log" 2>&1
  rc=$?
  set -e
  rm -rf "$tmp"
  execs="$(grep -h 'stat::number_of_executed_units' "$log" | awk '{s += $2} END {print s + 0}')"
  corpus="$(find "$work" -type f | wc -l)"
  if [[ $rc -eq 0 ]]; then
    status="ok"
  else
    status="FAILED (exit $rc; artifacts in $artifacts)"
    failed=1
    grep -h -m 3 -E '^==[0-9]+==ERROR|gigapose fuzz finding|runtime error|ERROR: libFuzzer' "$log" | sed 's/^/   /' || true
  fi
  line="$(printf '%-22s %12s executions in %5s s, corpus %5s files: %s' "$t" "$execs" "$seconds" "$corpus" "$status")"
  echo "$line"
  summary+=("$line")
done

echo
echo "== fuzz summary (budget ${seconds} s per target)"
printf '%s\n' "${summary[@]}"
exit "$failed"
