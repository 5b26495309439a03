# libFuzzer targets (HGG_FUZZ=ON, clang): one per input format, each linking the IO layer built
# with the fuzzer's coverage instrumentation and AddressSanitizer + UBSan. scripts/fuzz.sh builds
# the seed corpora (make_seeds) and runs them; docs/RELIABILITY.md records the figures.
set(HGG_FUZZ_TARGETS msr msr_screen utkinect_joints utkinect_labels florence generic_manifest
  topology sequence npy split experiment config set model model_payload)
foreach(target IN LISTS HGG_FUZZ_TARGETS)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE hgg)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
add_executable(make_seeds make_seeds.cpp)
target_link_libraries(make_seeds PRIVATE hgg)
# The list scripts/fuzz.sh runs, so that a target added here is never left out.
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/targets.txt "")
foreach(target IN LISTS HGG_FUZZ_TARGETS)
  file(APPEND ${CMAKE_CURRENT_BINARY_DIR}/targets.txt "${target}\n")
endforeach()
