# Fuzzing of every reader and parser (issue: reliability). Two builds use these sources:
#  - VANTAGE_FUZZ=ON (clang only, scripts/fuzz.sh): one libFuzzer binary per target,
#    `fuzz_<name>`, with AddressSanitizer and UndefinedBehaviorSanitizer;
#  - the ordinary build: `fuzz_replay`, every target linked into one driver that CTest (label
#    "fuzz") runs on regressions/<name>/ (crashing inputs found so far) and seeds/<name>/.
option(VANTAGE_FUZZ "Build the libFuzzer targets (clang: -fsanitize=fuzzer,address,undefined)" OFF)

# name -> library the target parses with.
set(vantage_fuzz_dataset_targets
  tum_list tum_trajectory pose_matrix intrinsics_matrix camera_json redwood_log replica_traj
  depth_image color_image middlebury_disparity png_decode)
set(vantage_fuzz_cli_targets cli_config)

if(VANTAGE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "VANTAGE_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
  endif()
  set(vantage_fuzz_san -fsanitize=address,undefined -fno-sanitize-recover=undefined
      -fno-omit-frame-pointer -g)
  # Coverage instrumentation and sanitizers for the code under test; the rest of the tree
  # (fusion, raycast, dibr: linked by the CLI library, never run) stays uninstrumented.
  foreach(lib vantage_datasets vantage_cli)
    target_compile_options(${lib} PRIVATE ${vantage_fuzz_san} -fsanitize=fuzzer-no-link)
    target_link_options(${lib} INTERFACE -fsanitize=address,undefined)
  endforeach()
  # Only linked (the config target never runs a command): build them fast.
  foreach(lib vantage_fusion vantage_raycast vantage_dibr)
    if(TARGET ${lib})
      target_compile_options(${lib} PRIVATE -O0 -g0)
    endif()
  endforeach()
  add_library(vantage_fuzz_support STATIC fuzz_support.cpp)
  target_include_directories(vantage_fuzz_support PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(vantage_fuzz_support PUBLIC vantage::core)
  target_compile_options(vantage_fuzz_support PRIVATE ${vantage_fuzz_san})
  foreach(name ${vantage_fuzz_dataset_targets} ${vantage_fuzz_cli_targets})
    add_executable(fuzz_${name} ${name}_fuzz.cpp)
    target_compile_definitions(fuzz_${name} PRIVATE VANTAGE_FUZZ_LIBFUZZER)
    target_compile_options(fuzz_${name} PRIVATE ${VANTAGE_WARNING_FLAGS} ${vantage_fuzz_san}
                           -fsanitize=fuzzer)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    if(name IN_LIST vantage_fuzz_cli_targets)
      target_link_libraries(fuzz_${name} PRIVATE vantage_cli vantage_fuzz_support)
    else()
      target_link_libraries(fuzz_${name} PRIVATE vantage::datasets vantage_fuzz_support
                            opencv_imgcodecs PkgConfig::libdeflate)
    endif()
  endforeach()
  # Seed corpora: small crops of the shared datasets' images (scripts/fuzz.sh).
  add_executable(fuzz_make_image_seeds make_image_seeds.cpp)
  target_link_libraries(fuzz_make_image_seeds PRIVATE opencv_imgcodecs opencv_core)
  add_custom_target(fuzz_targets)
  foreach(name ${vantage_fuzz_dataset_targets} ${vantage_fuzz_cli_targets})
    add_dependencies(fuzz_targets fuzz_${name})
  endforeach()
  add_dependencies(fuzz_targets fuzz_make_image_seeds)
else()
  set(vantage_fuzz_srcs fuzz_replay.cpp fuzz_support.cpp)
  foreach(name ${vantage_fuzz_dataset_targets} ${vantage_fuzz_cli_targets})
    list(APPEND vantage_fuzz_srcs ${name}_fuzz.cpp)
  endforeach()
  add_executable(fuzz_replay ${vantage_fuzz_srcs})
  target_compile_options(fuzz_replay PRIVATE ${VANTAGE_WARNING_FLAGS})
  target_link_libraries(fuzz_replay PRIVATE vantage::datasets vantage_cli opencv_imgcodecs
                        PkgConfig::libdeflate)
  foreach(name ${vantage_fuzz_dataset_targets} ${vantage_fuzz_cli_targets})
    add_test(NAME fuzz_replay.${name}
             COMMAND fuzz_replay --target ${name} ${CMAKE_CURRENT_SOURCE_DIR}/regressions
                     ${CMAKE_CURRENT_SOURCE_DIR}/seeds)
    set_tests_properties(fuzz_replay.${name} PROPERTIES LABELS fuzz TIMEOUT 300)
  endforeach()
endif()
