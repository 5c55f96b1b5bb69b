#!/usr/bin/env bash
# gpu-check.sh: on a machine with a real GPU (NVIDIA) but no Rust toolchain, no network and maybe
# no Vulkan loader, run what scripts/gpu-pack.sh put in PACK_DIR, reading nothing of the build
# tree: make Vulkan work (the pack's loader and GL dispatch libraries, the driver's ICD), list the
# adapters and, when no hardware adapter appears, print the loader's diagnostics instead of
# running tests that can only fail; else run the GPU tests with GRANHCS_REQUIRE_GPU=1, print the
# cost model's prediction, measure dem-gpu's particle-steps/s, A/B-time the kernel variants (full
# mode), and validate dem-gpu against edmd on the device (full mode).
#
# Usage: bash PACK_DIR/gpu-check.sh [PACK_DIR]      (default: the folder this script is in)
#
# What comes back (at most 8 files; here 3), in $OUT (else ./gpu-check-out):
#   gpu-check-summary.txt    the summary, also printed to stdout as it is written (so it is in
#                            the last 12 000 characters of the output), failing tests last
#   gpu-check-logs.tar.gz    every step's full log, the pack's MANIFEST
#   gpu-check-bench.json     one object per benchmark figure (with the cost model's prediction)
#
# Modes (GRANHCS_CHECK_MODE): quick (within 3 minutes: tests, N = 1e4, 1e5 and B = 16 × 2096,
# 200 timed steps) or full (within 8 minutes, the default: N = 1e4, 1e5, 1e6 and B = 64, 256,
# the variants' A/B, the validation). Every step runs under its own timeout, capped by what is left
# of the mode's budget; a failing step is recorded and the next one runs.
#
# Environment (all optional):
#   OUT                       where the three files go
#   GRANHCS_CHECK_MODE        quick | full (GRANHCS_CHECK_QUICK=1 is quick, for older callers)
#   GRANHCS_CHECK_BUDGET_S    the whole run's budget in seconds (quick 170, full 470)
#   GRANHCS_CHECK_LOADER      auto | system | private | none: how the pack's libraries are used.
#                             system: dpkg -x into / and ldconfig (the device notes' recipe; root);
#                             private: unpacked under the work folder, first on LD_LIBRARY_PATH;
#                             none: the machine's own. auto: none where ldconfig already knows
#                             libvulkan.so.1, else system as root, else private.
#   GRANHCS_CHECK_ALLOW_SOFTWARE=1  go on when only a software adapter (lavapipe) appears: the
#                             dry run here (scripts/gpu-dry-run.sh); a real check stops there
#   GRANHCS_CHECK_NS, GRANHCS_CHECK_BATCHES, GRANHCS_CHECK_STEPS   sizes and timed steps
#   GRANHCS_CHECK_TESTS       the test filters (default "gpu:: dem_gpu:: gpu_cost::")
#   GRANHCS_CHECK_TESTS_S     the test step's timeout (quick 100 s, full 200 s)
#   GRANHCS_CHECK_SKIP_TESTS=1, GRANHCS_CHECK_VALIDATE=0|1, GRANHCS_CHECK_SEEDS
#   GRANHCS_CHECK_VARIANTS    kernel variants to A/B in full mode (see "A/B of kernel variants")
# See docs/gpu-check.md.
set -uo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac

start_s=$SECONDS
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
pack="$(cd "${1:-$here}" && pwd)"
mode=${GRANHCS_CHECK_MODE:-$([[ "${GRANHCS_CHECK_QUICK:-0}" == 1 ]] && echo quick || echo full)}
case "$mode" in
quick) budget=${GRANHCS_CHECK_BUDGET_S:-170} ;;
full) budget=${GRANHCS_CHECK_BUDGET_S:-470} ;;
*)
    echo "error: GRANHCS_CHECK_MODE must be quick or full, not '$mode'" >&2
    exit 2
    ;;
esac
out="${OUT:-$PWD/gpu-check-out}"
mkdir -p "$out"
summary="$out/gpu-check-summary.txt"
bench_json="$out/gpu-check-bench.json"
work="$(mktemp -d "${TMPDIR:-/tmp}/gpu-check.XXXXXX")"
logs="$work/logs"
mkdir -p "$logs"
# Caches and runtime files of the loader and drivers stay in the work folder (nothing read from,
# or left in, a home directory).
export XDG_CACHE_HOME="$work/cache" XDG_RUNTIME_DIR="$work/run" MESA_SHADER_CACHE_DIR="$work/cache"
mkdir -p "$XDG_CACHE_HOME" "$XDG_RUNTIME_DIR"
chmod 700 "$XDG_RUNTIME_DIR"
cd "$work"

bin="$pack/bin/granhcs-gpu"
tests="$pack/bin/all"
# The tests launch the packed program, read shaders/ and tests/data/ from the pack and write their
# scratch folders here (tests/all/common.rs reads these first).
export GRANHCS_BIN="$bin" GRANHCS_SOURCE_DIR="$pack" GRANHCS_TARGET_TMPDIR="$work/target-tmp"
mkdir -p "$GRANHCS_TARGET_TMPDIR"

if [[ "$mode" == quick ]]; then
    ns=${GRANHCS_CHECK_NS:-"10000 100000"}
    batches=${GRANHCS_CHECK_BATCHES:-"16"}
else
    ns=${GRANHCS_CHECK_NS:-"10000 100000 1000000"}
    batches=${GRANHCS_CHECK_BATCHES:-"64 256"}
fi

: >"$summary"
failures=0
failed_tests=()
# One line to the summary and to stdout.
say() { printf '%s\n' "$*" | tee -a "$summary"; }
# Seconds left of the budget, less a reserve for the summary and the tarball.
left() { echo $((budget - (SECONDS - start_s) - 8)); }
# run_step NAME SECONDS CMD...: run with a timeout no longer than what is left; log to
# $logs/NAME.log; return the command's status (124: timed out) without stopping the script.
run_step() {
    local name=$1 limit=$2 rc=0 l
    shift 2
    l=$(left)
    if ((limit > l)); then limit=$l; fi
    if ((limit < 5)); then
        echo "(no time left in the $budget s budget)" >"$logs/$name.log"
        return 124
    fi
    timeout --kill-after=5 "$limit" "$@" >"$logs/$name.log" 2>&1 || rc=$?
    return "$rc"
}
# finish: the bench JSON's end, the tarball, the failing tests last, the exit status.
bench_records=()
finish() {
    {
        printf '[\n'
        local i
        for i in "${!bench_records[@]}"; do
            printf '  %s%s\n' "${bench_records[$i]}" "$([[ $i -lt $((${#bench_records[@]} - 1)) ]] && echo ,)"
        done
        printf ']\n'
    } >"$bench_json"
    cp "$pack/MANIFEST" "$logs/MANIFEST" 2>/dev/null || true
    tar -czf "$out/gpu-check-logs.tar.gz" -C "$work" logs 2>/dev/null ||
        say "logs: tar failed"
    say "failed steps: $failures"
    say "elapsed: $((SECONDS - start_s)) s of a $budget s budget ($mode mode)"
    say "failing tests: ${#failed_tests[@]}"
    local t
    for t in "${failed_tests[@]}"; do say "  FAILED $t"; done
    rm -rf "$work"
    ((failures == 0))
    exit $?
}

say "# gpu-check summary"
say "date: $(date -u +%Y-%m-%dT%H:%M:%SZ)"
say "host: $(uname -n) $(uname -m), $(nproc) cores, $(ldd --version 2>/dev/null | head -n 1 | sed 's/.* //') glibc"
say "pack: $pack"
if [[ -f "$pack/MANIFEST" ]]; then
    say "pack $(grep '^commit:' "$pack/MANIFEST" || true); $(grep '^glibc needed:' "$pack/MANIFEST" || true)"
fi
say "mode: $mode (budget $budget s)"
if command -v nvidia-smi >/dev/null 2>&1; then
    say "nvidia-smi: $(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null | head -n 1 || echo '?')"
fi

# --- The Vulkan loader and the GL dispatch libraries. -------------------------------------------
have_loader() { ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1 '; }
loader=${GRANHCS_CHECK_LOADER:-auto}
if [[ "$loader" == auto ]]; then
    if have_loader; then
        loader=none
    elif [[ "$(id -u)" == 0 ]]; then
        loader=system
    else
        loader=private
    fi
fi
debs=("$pack"/deb/*.deb)
case "$loader" in
system)
    # The device notes' recipe: unpack into / and let ldconfig register the libraries.
    for f in "${debs[@]}"; do dpkg -x "$f" / >>"$logs/loader.log" 2>&1 || say "loader: dpkg -x $f failed"; done
    ldconfig >>"$logs/loader.log" 2>&1
    say "loader: ${#debs[@]} packages of $pack/deb unpacked into / and registered (ldconfig)"
    ;;
private)
    for f in "${debs[@]}"; do dpkg -x "$f" "$work/root" >>"$logs/loader.log" 2>&1 || say "loader: dpkg -x $f failed"; done
    export LD_LIBRARY_PATH="$work/root/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    say "loader: ${#debs[@]} packages of $pack/deb unpacked privately, first on LD_LIBRARY_PATH"
    ;;
none) say "loader: the machine's own ($(ldconfig -p 2>/dev/null | grep -m1 -o '/[^ ]*libvulkan\.so\.1' || echo 'libvulkan.so.1 not in ldconfig'))" ;;
*)
    say "loader: GRANHCS_CHECK_LOADER=$loader is not auto, system, private or none"
    failures=$((failures + 1))
    ;;
esac
# The NVIDIA driver's own libraries in containers (the ICD's library_path is a bare soname).
for d in /usr/local/nvidia/lib64 /usr/local/nvidia/lib; do
    if [[ -d "$d" ]]; then export LD_LIBRARY_PATH="${LD_LIBRARY_PATH:+$LD_LIBRARY_PATH:}$d"; fi
done

# --- The ICD: an explicit choice stays; else the NVIDIA one if none is registered, with the
# fallback manifests of the device notes (Vulkan and EGL vendor files of the mounted driver). ----
icd_dirs=(/usr/share/vulkan/icd.d /etc/vulkan/icd.d /usr/local/share/vulkan/icd.d)
icd_files() { ls "${icd_dirs[@]}" /usr/local/nvidia/share/vulkan/icd.d 2>/dev/null | grep '\.json$' | tr '\n' ' '; }
registered="$(ls "${icd_dirs[@]}" 2>/dev/null | grep '\.json$' | tr '\n' ' ' || true)"
nv_icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
nv_egl=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
if [[ -n "${VK_DRIVER_FILES:-}${VK_ICD_FILENAMES:-}" ]]; then
    say "vulkan icd: given: ${VK_DRIVER_FILES:-$VK_ICD_FILENAMES}"
elif grep -q nvidia <<<"$registered"; then
    say "vulkan icd: registered: $registered"
else
    found=""
    for f in "$nv_icd" /usr/share/vulkan/icd.d/nvidia_icd.json /etc/vulkan/icd.d/nvidia_icd.json \
        /usr/local/nvidia/icd.d/nvidia_icd.json /usr/share/glvnd/nvidia_icd.json; do
        if [[ -f "$f" ]]; then found="$f" && break; fi
    done
    if [[ -n "$found" ]]; then
        export VK_DRIVER_FILES="$found" VK_ICD_FILENAMES="$found"
        [[ -f "$nv_egl" ]] && export __EGL_VENDOR_LIBRARY_FILENAMES="$nv_egl"
        say "vulkan icd: VK_DRIVER_FILES=$found${__EGL_VENDOR_LIBRARY_FILENAMES:+, __EGL_VENDOR_LIBRARY_FILENAMES=$nv_egl} (registered: ${registered:-none})"
    else
        say "vulkan icd: no NVIDIA ICD found; registered: ${registered:-none}"
    fi
fi

# The driver library the ICD names, and whether it loads: libGLX_nvidia links libGLdispatch (the
# pack's libglvnd0) and libX11/libXext, which a bare image may lack; the pack's X libraries are
# then put last on LD_LIBRARY_PATH (after the machine's own).
icd_json="${VK_DRIVER_FILES:-${VK_ICD_FILENAMES:-}}"
[[ -z "$icd_json" ]] && icd_json="$(ls /usr/share/vulkan/icd.d/nvidia_icd.json /etc/vulkan/icd.d/nvidia_icd.json 2>/dev/null | head -n 1)"
driver_lib=""
if [[ -n "$icd_json" && -f "${icd_json%%:*}" ]]; then
    driver_lib="$(sed -n 's/.*"library_path" *: *"\([^"]*\)".*/\1/p' "${icd_json%%:*}" | head -n 1)"
    if [[ -n "$driver_lib" && "$driver_lib" != /* ]]; then
        for d in ${LD_LIBRARY_PATH//:/ } /usr/lib/x86_64-linux-gnu /usr/lib64 /usr/lib; do
            if [[ -e "$d/$driver_lib" ]]; then driver_lib="$d/$driver_lib" && break; fi
        done
        [[ "$driver_lib" != /* ]] && driver_lib="$(ldconfig -p 2>/dev/null | grep -m1 " $driver_lib " | sed 's/.* => //' || true)"
    fi
fi
if [[ -n "$driver_lib" && -e "$driver_lib" ]]; then
    if ldd "$driver_lib" 2>/dev/null | grep -q 'not found'; then
        for f in "$pack"/deb-x/*.deb; do dpkg -x "$f" "$work/xroot" >>"$logs/loader.log" 2>&1; done
        export LD_LIBRARY_PATH="${LD_LIBRARY_PATH:+$LD_LIBRARY_PATH:}$work/xroot/usr/lib/x86_64-linux-gnu"
        say "driver library: $driver_lib lacked $(ldd "$driver_lib" 2>/dev/null | grep -c 'not found') libraries before the pack's X libraries; now: $(ldd "$driver_lib" 2>/dev/null | grep -c 'not found') missing"
    else
        say "driver library: $driver_lib (every dependency found)"
    fi
else
    say "driver library: ${driver_lib:-none named} (not found on this machine)"
fi

# --- Adapters: a hardware adapter, or the loader's diagnostics and a stop. ----------------------
adapter="?"
hardware=0
rc=0
run_step adapters 30 "$bin" adapters || rc=$?
run_step adapters-json 30 "$bin" adapters --format json || true
if ((rc == 0)); then
    adapter="$(sed -n 's/^chosen: #[0-9]* \(.*\): .*/\1/p' "$logs/adapters.log" | head -n 1)"
    say "adapter: ${adapter:-?}"
    head -n 10 "$logs/adapters.log" | cut -c1-200 | sed 's/^/  /' | tee -a "$summary"
    if grep -q '"device_type": "\(discrete\|integrated\|virtual\)' "$logs/adapters-json.log"; then
        hardware=1
    fi
else
    say "adapter: none (granhcs-gpu adapters exit $rc): $(tail -n 2 "$logs/adapters.log" | tr '\n' ' ' | cut -c1-300)"
fi
if ((hardware == 0)) && [[ "${GRANHCS_CHECK_ALLOW_SOFTWARE:-0}" != 1 ]]; then
    failures=$((failures + 1))
    say "no hardware adapter: the tests and benchmarks would only fail or measure a CPU; loader diagnostics follow"
    say "  LD_LIBRARY_PATH=${LD_LIBRARY_PATH:-}"
    say "  VK_DRIVER_FILES=${VK_DRIVER_FILES:-} VK_ICD_FILENAMES=${VK_ICD_FILENAMES:-}"
    say "  ICD files found: $(icd_files)"
    for f in /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json \
        /usr/local/share/vulkan/icd.d/*.json "$nv_icd"; do
        [[ -f "$f" ]] && say "  $f: $(tr -d '\n ' <"$f" | cut -c1-200)"
    done
    say "  libvulkan.so.1: $(ldconfig -p 2>/dev/null | grep -c 'libvulkan\.so\.1 ') in ldconfig; $(ls "$work"/root/usr/lib/x86_64-linux-gnu/libvulkan.so.1 2>/dev/null || echo 'none unpacked privately')"
    if [[ -n "$driver_lib" && -e "$driver_lib" ]]; then
        say "  ldd $driver_lib:"
        ldd "$driver_lib" 2>&1 | head -n 25 | sed 's/^/    /' | tee -a "$summary"
    else
        say "  ldd: no NVIDIA driver library to inspect (${driver_lib:-no NVIDIA ICD names one}); the registered ICDs' libraries:"
        for f in /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json; do
            [[ -f "$f" ]] || continue
            lib="$(sed -n 's/.*"library_path" *: *"\([^"]*\)".*/\1/p' "$f" | head -n 1)"
            say "    $lib: $(ldd "$lib" 2>&1 | grep -c 'not found') missing of $(ldd "$lib" 2>&1 | grep -c '=>') dependencies$(ldd "$lib" 2>&1 | grep 'not found' | sed 's/ *=>.*//' | tr -d '\t' | tr '\n' ' ' | sed 's/^/: /;s/: $//')"
        done
    fi
    say "  /dev/nvidia*: $(ls /dev/nvidia* 2>/dev/null | tr '\n' ' ')"
    say "  /usr/local/nvidia: $(ls /usr/local/nvidia 2>/dev/null | tr '\n' ' ')"
    VK_LOADER_DEBUG=error,warn,info,driver run_step loader-debug 30 "$bin" adapters || true
    say "  VK_LOADER_DEBUG=error,warn,info,driver granhcs-gpu adapters (last 30 lines; all in the logs):"
    tail -n 30 "$logs/loader-debug.log" | cut -c1-240 | sed 's/^/    /' | tee -a "$summary"
    say "tests, benchmarks, validation: not run (no hardware adapter; GRANHCS_CHECK_ALLOW_SOFTWARE=1 runs them on a software one)"
    finish
fi
((hardware == 0)) && say "adapter: software only; going on (GRANHCS_CHECK_ALLOW_SOFTWARE=1): figures measure the CPU"

# --- GPU tests, serial, a skip is a failure. ---------------------------------------------------
if [[ "${GRANHCS_CHECK_SKIP_TESTS:-0}" == 1 ]]; then
    say "tests: skipped (GRANHCS_CHECK_SKIP_TESTS=1)"
else
    rc=0
    # shellcheck disable=SC2086
    run_step tests "${GRANHCS_CHECK_TESTS_S:-$([[ "$mode" == quick ]] && echo 100 || echo 200)}" \
        env GRANHCS_REQUIRE_GPU=1 "$tests" ${GRANHCS_CHECK_TESTS:-gpu:: dem_gpu:: gpu_cost::} \
        --test-threads=1 || rc=$?
    result="$(grep '^test result:' "$logs/tests.log" | tail -n 1 || true)"
    passed="$(grep -c '^test .* \.\.\. ok$' "$logs/tests.log" || true)"
    while IFS= read -r t; do failed_tests+=("$t"); done < <(sed -n 's/^test \(.*\) \.\.\. FAILED$/\1/p' "$logs/tests.log")
    if [[ -n "$result" ]]; then
        say "tests: ${result#test result: } (rc $rc)"
    else
        say "tests: no result line (rc $rc$([[ $rc == 124 ]] && echo ', timed out')): $passed passed, ${#failed_tests[@]} failed before it stopped"
        # The test running when the time ran out.
        last="$(grep '^test ' "$logs/tests.log" | tail -n 1 | sed -n 's/^test \(.*\) \.\.\. *$/\1/p')"
        [[ -n "$last" ]] && failed_tests+=("$last (running when stopped)")
    fi
    if ((rc != 0)); then failures=$((failures + 1)); fi
fi

# --- The cost model: what the figures below should be (src/bench/gpu_cost.rs). -------------------
ns_list="$(tr ' ' ',' <<<"$ns")"
if run_step cost-model 20 "$bin" bench --cost-model --n "$ns_list" --phi 0.15; then
    say "cost model (H100 bandwidth, assumed dispatch cost; a prediction):"
    grep -E '^ +[0-9]+ +[0-9]+ |^goal' "$logs/cost-model.log" | sed 's/^ */  /' | tee -a "$summary"
else
    say "cost model: FAILED: $(tail -n 1 "$logs/cost-model.log")"
    failures=$((failures + 1))
fi
# predicted N B: the cost model's particle-steps/s for N × B, or null.
predicted() {
    awk -v n="$1" -v b="$2" '$1 == n && $2 == b { print $NF; found = 1; exit } END { if (!found) print "null" }' \
        "$logs/cost-model.log" 2>/dev/null || echo null
}

# --- Benchmark: particle-steps/s. ---------------------------------------------------------------
# bench N B [VARIANT]: one figure of the ignored test gpu_bench::bench_dem_gpu_particle_steps; its
# line goes to the summary, its record to the JSON. VARIANT (the A/B below) is passed to the
# program through $variant_env.
variant_env=${GRANHCS_CHECK_VARIANT_ENV:-GRANHCS_GPU_VARIANTS}
bench() {
    local n=$1 b=$2 variant=${3:-default} steps rc=0 limit name
    if [[ -n "${GRANHCS_CHECK_STEPS:-}" ]]; then
        steps=$GRANHCS_CHECK_STEPS
    elif [[ "$mode" == quick ]]; then
        steps=200
    elif ((n * b >= 1000000)); then
        steps=1000
    else
        steps=2000
    fi
    limit=$(((n * b >= 1000000) ? 120 : 60))
    name="bench-N$n-B$b-$variant"
    local extra=()
    [[ "$variant" != default ]] && extra=("$variant_env=$variant")
    run_step "$name" "$limit" env "${extra[@]}" GRANHCS_REQUIRE_GPU=1 GRANHCS_BENCH_N="$n" \
        GRANHCS_BENCH_REPLICAS="$b" GRANHCS_BENCH_STEPS="$steps" \
        GRANHCS_BENCH_WARMUP=$(((steps + 9) / 10)) "$tests" --ignored --exact \
        gpu_bench::bench_dem_gpu_particle_steps --nocapture --test-threads=1 || rc=$?
    local line value
    line="$(grep '^particle_steps_per_s ' "$logs/$name.log" | tail -n 1 || true)"
    value="$(sed -n 's/.* value=\([0-9.e+-]*\).*/\1/p' <<<"$line")"
    if [[ -n "$value" ]]; then
        say "$line variant=$variant predicted=$(predicted "$n" "$b")"
    else
        value=null
        say "particle_steps_per_s N=$n B=$b variant=$variant value=FAILED (rc $rc$([[ $rc == 124 ]] && echo ', timed out')): $({ grep -m1 -E 'panicked|Error|error' "$logs/$name.log" || tail -n 1 "$logs/$name.log"; } | cut -c1-200)"
        failures=$((failures + 1))
    fi
    bench_records+=("{\"engine\": \"dem-gpu\", \"adapter\": \"${adapter//\"/}\", \"n\": $n, \"replicas\": $b, \"steps\": $steps, \"phi\": 0.15, \"precision\": \"f32\", \"variant\": \"$variant\", \"particle_steps_per_s\": $value, \"predicted_particle_steps_per_s\": $(predicted "$n" "$b"), \"rc\": $rc}")
    printf '%s' "$value" >"$work/last-value"
}
for n in $ns; do bench "$n" 1; done
for b in $batches; do bench 2096 "$b"; done

# --- Physics on the device: dem-gpu against edmd (full mode, after the benchmark, so that its
# figures are never lost to the time this takes). On lavapipe one seed takes about a minute. ----
if [[ "${GRANHCS_CHECK_VALIDATE:-$([[ "$mode" == quick ]] && echo 0 || echo 1)}" == 1 ]]; then
    rc=0
    run_step validate 200 env GRANHCS_REQUIRE_GPU=1 GRANHCS_SEEDS="${GRANHCS_CHECK_SEEDS:-9}" \
        "$tests" --ignored --exact \
        dem_gpu::validate_dem_gpu_against_edmd_haff_rate_a2_and_collision_frequency \
        --nocapture --test-threads=1 || rc=$?
    verdict="$([[ $rc == 0 ]] && echo passed || echo "FAILED (rc $rc$([[ $rc == 124 ]] && echo ', timed out'))")"
    say "validation against edmd (Haff rate and nu/sqrtT within 2%, a2 at e = 0.4 within 0.01): $verdict"
    grep -E '^e = .*(replicas in one batch|standard error)' "$logs/validate.log" | sed 's/^/  /' | tee -a "$summary" || true
    if ((rc != 0)); then
        failures=$((failures + 1))
        failed_tests+=("dem_gpu::validate_dem_gpu_against_edmd_haff_rate_a2_and_collision_frequency")
    fi
else
    say "validation against edmd: skipped ($mode mode; GRANHCS_CHECK_VALIDATE=1 runs it)"
fi

# --- A/B of kernel variants (full mode), last: the validation above matters more, and each
# A/B run is cut to the budget that is left. ----------------------------------------------------------
# >>> VARIANTS: each name in GRANHCS_CHECK_VARIANTS (or the default list below: the switches of
# src/dem/gpu/variants.rs, each alone, then `all` of them together) is passed to the program as
# $variant_env=NAME (GRANHCS_CHECK_VARIANT_ENV overrides the variable's name) and timed against
# the default at N = 10^6 and B = 256 x 2096, default and variant alternating (A B A B), so a
# drift of the machine hits both; the summary gives each variant's ratio to the default.
variants=${GRANHCS_CHECK_VARIANTS:-"chunked_submit wide_reduce slot_major per_replica_reduce all"}
# <<< VARIANTS
if [[ "$mode" == full && -n "$variants" ]]; then
    for size in "1000000 1" "2096 256"; do
        read -r n b <<<"$size"
        for v in $variants; do
            bench "$n" "$b" default && a1=$(cat "$work/last-value")
            bench "$n" "$b" "$v" && b1=$(cat "$work/last-value")
            bench "$n" "$b" default && a2=$(cat "$work/last-value")
            bench "$n" "$b" "$v" && b2=$(cat "$work/last-value")
            say "A/B N=$n B=$b $v/default: $(awk -v a1="${a1:-0}" -v a2="${a2:-0}" -v b1="${b1:-0}" -v b2="${b2:-0}" \
                'BEGIN { if (a1 + a2 > 0 && b1 + b2 > 0) printf "%.3f (default %.3e, %.3e; variant %.3e, %.3e)", (b1 + b2) / (a1 + a2), a1, a2, b1, b2; else print "no figure" }')"
        done
    done
elif [[ "$mode" == full ]]; then
    say "A/B of kernel variants: none given (GRANHCS_CHECK_VARIANTS; see the VARIANTS block of gpu-check.sh)"
fi

finish
