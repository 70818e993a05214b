# colmap-style helpers: one library per top-level folder, aliased vantage::<name>.

set(VANTAGE_WARNING_FLAGS -Wall -Wextra -Wpedantic)
if(VANTAGE_WERROR)
  list(APPEND VANTAGE_WARNING_FLAGS -Werror)
endif()

# vantage_add_library(NAME datasets SRCS a.cpp ... PUBLIC_LIBS ... PRIVATE_LIBS ...)
function(vantage_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  set(target vantage_${ARG_NAME})
  add_library(${target} ${ARG_SRCS})
  add_library(vantage::${ARG_NAME} ALIAS ${target})
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_features(${target} PUBLIC cxx_std_17)
  target_compile_options(${target} PRIVATE ${VANTAGE_WARNING_FLAGS})
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_LIBS} PRIVATE ${ARG_PRIVATE_LIBS})
endfunction()

# vantage_add_test(NAME datasets_test SRCS ... LIBS ... [LABELS realdata])
function(vantage_add_test)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LIBS;LABELS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_compile_options(${ARG_NAME} PRIVATE ${VANTAGE_WARNING_FLAGS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${ARG_NAME} PRIVATE
    VANTAGE_SHARED_DATASETS="${VANTAGE_SHARED_DATASETS}")
  gtest_discover_tests(${ARG_NAME}
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS "${ARG_LABELS}")
endfunction()
