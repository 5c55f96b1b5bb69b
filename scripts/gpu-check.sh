#!/usr/bin/env bash
# gpu-check.sh: on a machine with a real GPU (NVIDIA) but no Rust toolchain and no network, run
# the prebuilt binaries that scripts/gpu-pack.sh put in PACK_DIR: unpack the Vulkan loader, point
# Vulkan at the NVIDIA driver if no ICD is found, list the adapters, run the GPU tests with
# GRANHCS_REQUIRE_GPU=1, measure dem-gpu's particle-steps/s (N = 1e4, 1e5, 1e6 and batches of
# B x 2096; phi = 0.15, f32), then validate dem-gpu's physics against edmd on the device (Haff
# rate, a2, collision frequency; the ignored test of tests/all/dem_gpu.rs). Everything within 8
# minutes; each step has its own timeout and a failing step does not stop the rest. Writes a
# summary to one file.
#
#   bash scripts/gpu-check.sh [PACK_DIR]          (default .gpu-pack)
#
# Environment:
#   OUT                      summary goes to $OUT/gpu-check-summary.txt (else ./gpu-check-summary.txt)
#   GRANHCS_CHECK_SUMMARY    the summary file, overriding the above
#   GRANHCS_CHECK_QUICK=1    small sizes and few steps (for lavapipe / a CPU-only machine)
#   GRANHCS_CHECK_NS         the N list, e.g. "10000 100000 1000000"
#   GRANHCS_CHECK_BATCHES    the B list for B x 2096, e.g. "64 256"
#   GRANHCS_CHECK_STEPS      timed steps per benchmark (default 2000; 1000 at N·B >= 1e6; quick: 50)
#   GRANHCS_CHECK_BUDGET_S   the whole run's budget in seconds (default 470)
#   GRANHCS_CHECK_SKIP_TESTS=1  no GPU tests
#   GRANHCS_CHECK_VALIDATE   1: the validation against edmd (default in full mode), 0: not (quick)
#   GRANHCS_CHECK_SEEDS      replicas of that validation (default 9, one batch per e)
# See docs/gpu-check.md.
set -euo pipefail

start_s=$SECONDS
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
pack="$(cd "${1:-.gpu-pack}" && pwd)"
budget=${GRANHCS_CHECK_BUDGET_S:-470}
quick=${GRANHCS_CHECK_QUICK:-0}
if [[ -n "${GRANHCS_CHECK_SUMMARY:-}" ]]; then
    summary="$GRANHCS_CHECK_SUMMARY"
elif [[ -n "${OUT:-}" ]]; then
    summary="$OUT/gpu-check-summary.txt"
else
    summary="$PWD/gpu-check-summary.txt"
fi
logs="$(dirname "$summary")/gpu-check-logs"
mkdir -p "$(dirname "$summary")" "$logs"
work="$(mktemp -d "${TMPDIR:-/tmp}/gpu-check.XXXXXX")"

if [[ "$quick" == 1 ]]; then
    ns=${GRANHCS_CHECK_NS:-"10000 100000"}
    batches=${GRANHCS_CHECK_BATCHES:-"4 16"}
else
    ns=${GRANHCS_CHECK_NS:-"10000 100000 1000000"}
    batches=${GRANHCS_CHECK_BATCHES:-"64 256"}
fi

: >"$summary"
failures=0
say() { printf '%s\n' "$*" | tee -a "$summary"; }
# Seconds left of the budget, less a reserve for writing the summary.
left() { echo $((budget - (SECONDS - start_s) - 5)); }
# run_step NAME SECONDS CMD...: run with a timeout no longer than what is left; log to
# $logs/NAME.log; return the command's status (124: timed out) without stopping the script.
run_step() {
    local name=$1 limit=$2 rc=0
    shift 2
    local l
    l=$(left)
    if ((limit > l)); then limit=$l; fi
    if ((limit < 5)); then
        echo "(no time left)" >"$logs/$name.log"
        return 124
    fi
    timeout --kill-after=10 "$limit" "$@" >"$logs/$name.log" 2>&1 || rc=$?
    return "$rc"
}

say "# gpu-check summary"
say "date: $(date -u +%Y-%m-%dT%H:%M:%SZ)"
say "host: $(uname -n) $(uname -m), $(nproc) cores"
say "pack: $pack"
if [[ -f "$pack/MANIFEST" ]]; then say "pack $(grep '^commit:' "$pack/MANIFEST" || true)"; fi
say "mode: $([[ "$quick" == 1 ]] && echo "quick (GRANHCS_CHECK_QUICK=1: small N, few steps)" || echo full)"
if command -v nvidia-smi >/dev/null 2>&1; then
    say "nvidia-smi: $(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null | head -n 1 || echo '?')"
fi

# --- The Vulkan loader: unpack the .deb and put its lib dir first on LD_LIBRARY_PATH. ---------
deb="$(ls "$pack"/deb/libvulkan1_*.deb 2>/dev/null | head -n 1 || true)"
if [[ -n "$deb" ]] && dpkg -x "$deb" "$work/root" 2>"$logs/loader.log"; then
    libdir="$work/root/usr/lib/x86_64-linux-gnu"
    export LD_LIBRARY_PATH="$libdir${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    say "vulkan loader: $(basename "$deb") unpacked, LD_LIBRARY_PATH=$libdir"
else
    say "vulkan loader: no .deb unpacked; relying on the system's libvulkan.so.1"
fi
# The NVIDIA driver's own libraries in containers (the ICD's library_path is a bare soname).
for d in /usr/local/nvidia/lib64 /usr/local/nvidia/lib; do
    if [[ -d "$d" ]]; then export LD_LIBRARY_PATH="${LD_LIBRARY_PATH:+$LD_LIBRARY_PATH:}$d"; fi
done

# --- The ICD: leave an explicit choice alone; else use the NVIDIA one if none is registered. ---
icd_dirs=(/usr/share/vulkan/icd.d /etc/vulkan/icd.d /usr/local/share/vulkan/icd.d)
registered="$(ls "${icd_dirs[@]}" 2>/dev/null | grep '\.json$' | tr '\n' ' ' || true)"
if [[ -n "${VK_DRIVER_FILES:-}${VK_ICD_FILENAMES:-}" ]]; then
    say "vulkan icd: given: ${VK_DRIVER_FILES:-$VK_ICD_FILENAMES}"
elif printf '%s' "$registered" | grep -q nvidia; then
    say "vulkan icd: registered: $registered"
else
    nv=""
    for f in /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json \
        /usr/share/vulkan/icd.d/nvidia_icd.json /etc/vulkan/icd.d/nvidia_icd.json \
        /usr/local/nvidia/icd.d/nvidia_icd.json /usr/share/glvnd/nvidia_icd.json; do
        if [[ -f "$f" ]]; then nv="$f" && break; fi
    done
    if [[ -n "$nv" ]]; then
        export VK_DRIVER_FILES="$nv" VK_ICD_FILENAMES="$nv"
        say "vulkan icd: VK_DRIVER_FILES=$nv (registered: ${registered:-none})"
    else
        say "vulkan icd: no NVIDIA ICD found; registered: ${registered:-none}"
    fi
fi

# --- Tests that read shaders/ through the build's CARGO_MANIFEST_DIR. ------------------------
# The pack carries shaders/; if the build's source path does not exist here, link it to the pack.
manifest_dir="$(sed -n 's/^manifest dir: //p' "$pack/MANIFEST" 2>/dev/null || true)"
if [[ -n "$manifest_dir" && ! -e "$manifest_dir" ]]; then
    if mkdir -p "$(dirname "$manifest_dir")" 2>/dev/null && ln -s "$pack" "$manifest_dir" 2>/dev/null; then
        say "source path: linked $manifest_dir -> $pack (for the tests that read shaders/)"
    else
        say "source path: $manifest_dir missing and not creatable: the naga shader-file tests will fail"
    fi
fi

bin="$pack/bin/granhcs-gpu"
tests="$pack/bin/all"
cd "$repo"

# --- Adapters. ---------------------------------------------------------------------------------
adapter="?"
if run_step adapters 30 "$bin" adapters; then
    adapter="$(sed -n 's/^chosen: #[0-9]* \(.*\): .*/\1/p' "$logs/adapters.log" | head -n 1)"
    say "adapter: ${adapter:-?}"
    sed 's/^/  /' "$logs/adapters.log" >>"$summary"
else
    say "adapter: FAILED (rc $?): $(tail -n 3 "$logs/adapters.log" | tr '\n' ' ')"
    failures=$((failures + 1))
fi

# --- GPU tests, serial, a skip is a failure. ---------------------------------------------------
if [[ "${GRANHCS_CHECK_SKIP_TESTS:-0}" == 1 ]]; then
    say "tests: skipped (GRANHCS_CHECK_SKIP_TESTS=1)"
else
    rc=0
    run_step tests 240 env GRANHCS_REQUIRE_GPU=1 "$tests" gpu:: dem_gpu:: --test-threads=1 || rc=$?
    result="$(grep '^test result:' "$logs/tests.log" | tail -n 1 || true)"
    passed="$(grep -c '^test .* \.\.\. ok$' "$logs/tests.log" || true)"
    failed="$(grep -c '^test .* \.\.\. FAILED$' "$logs/tests.log" || true)"
    if [[ -n "$result" ]]; then
        say "tests: ${result#test result: } (rc $rc)"
    else
        say "tests: no result line (rc $rc$([[ $rc == 124 ]] && echo ', timed out')): $passed passed, $failed failed before it stopped"
    fi
    grep '^test .* \.\.\. FAILED$' "$logs/tests.log" | sed 's/^/  /' >>"$summary" || true
    if ((rc != 0)); then failures=$((failures + 1)); fi
fi

# --- Benchmark: particle-steps/s. ---------------------------------------------------------------
bench() { # bench N B
    local n=$1 b=$2 steps rc=0 limit
    if [[ -n "${GRANHCS_CHECK_STEPS:-}" ]]; then
        steps=$GRANHCS_CHECK_STEPS
    elif [[ "$quick" == 1 ]]; then
        steps=50
    elif ((n * b >= 1000000)); then
        steps=1000
    else
        steps=2000
    fi
    limit=$(((n * b >= 1000000) ? 150 : 60))
    run_step "bench-N$n-B$b" "$limit" env GRANHCS_REQUIRE_GPU=1 GRANHCS_BENCH_N="$n" \
        GRANHCS_BENCH_REPLICAS="$b" GRANHCS_BENCH_STEPS="$steps" \
        GRANHCS_BENCH_WARMUP=$(((steps + 9) / 10)) "$tests" --ignored --exact \
        gpu_bench::bench_dem_gpu_particle_steps --nocapture --test-threads=1 || rc=$?
    local line
    line="$(grep '^particle_steps_per_s ' "$logs/bench-N$n-B$b.log" | tail -n 1 || true)"
    if [[ -n "$line" ]]; then
        say "$line"
    else
        say "particle_steps_per_s N=$n B=$b value=FAILED (rc $rc$([[ $rc == 124 ]] && echo ', timed out')): $({ grep -m1 -E 'panicked|Error|error' "$logs/bench-N$n-B$b.log" || tail -n 1 "$logs/bench-N$n-B$b.log"; } | cut -c1-200)"
        failures=$((failures + 1))
    fi
}
for n in $ns; do bench "$n" 1; done
for b in $batches; do bench 2096 "$b"; done

# --- Physics on the device: dem-gpu against edmd (after the benchmark, so that its figures are
# never lost to the time this takes). On an H100 the 2 x 9 replicas of 40 cpp take seconds; on
# lavapipe about 15 minutes, hence off in quick mode.
if [[ "${GRANHCS_CHECK_VALIDATE:-$([[ "$quick" == 1 ]] && echo 0 || echo 1)}" == 1 ]]; then
    rc=0
    run_step validate 240 env GRANHCS_REQUIRE_GPU=1 GRANHCS_SEEDS="${GRANHCS_CHECK_SEEDS:-9}" \
        "$tests" --ignored --exact \
        dem_gpu::validate_dem_gpu_against_edmd_haff_rate_a2_and_collision_frequency \
        --nocapture --test-threads=1 || rc=$?
    verdict="$([[ $rc == 0 ]] && echo passed || echo "FAILED (rc $rc$([[ $rc == 124 ]] && echo ', timed out'))")"
    say "validation against edmd (Haff rate and nu/sqrtT within 2%, a2 at e = 0.4 within 0.01): $verdict"
    grep -E '^e = .*(replicas in one batch|standard error)' "$logs/validate.log" | sed 's/^/  /' | tee -a "$summary" || true
    if ((rc != 0)); then failures=$((failures + 1)); fi
else
    say "validation against edmd: skipped (GRANHCS_CHECK_VALIDATE=0; default in quick mode)"
fi

say "failed steps: $failures"
say "elapsed: $((SECONDS - start_s)) s of a $budget s budget; logs in $logs"
rm -rf "$work"
echo "gpu-check: summary in $summary" >&2
# The summary is always written; the status says whether every step succeeded.
((failures == 0))
