cmake_minimum_required(VERSION 3.18)
project(softarm LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(SOFTARM_BUILD_TESTS "Build the C++ unit tests (GoogleTest, ctest)" ON)
option(SOFTARM_BUILD_PYTHON "Build the nanobind extension module" ON)

# ./dev sanitize: the core, its tests and the module under AddressSanitizer and
# UndefinedBehaviorSanitizer; any finding aborts the run (no recovery), so ctest fails on it.
option(SOFTARM_SANITIZE "Build with -fsanitize=address,undefined" OFF)
if(SOFTARM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()
# Warnings are part of the build's contract: the core, bindings and tests compile clean.
set(SOFTARM_WARNINGS -Wall -Wextra)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# Debian's libsundials-dev ships CMake config files for SUNDIALS.
find_package(SUNDIALS REQUIRED)

add_library(softarm_core STATIC
  cpp/src/rod_model.cpp
  cpp/src/workspace.cpp
  cpp/src/actuators.cpp
  cpp/src/warm_start.cpp
  cpp/src/arclength.cpp
  cpp/src/arclength_lanes.cpp
  cpp/src/arclength_staggered.cpp
  cpp/src/shooting.cpp
  cpp/src/multiple_shooting.cpp
  cpp/src/collocation.cpp
  cpp/src/solver_choice.cpp
  cpp/src/auto_solver.cpp
  cpp/src/stepper.cpp
  cpp/src/statics.cpp
  cpp/src/convergence_advice.cpp
  cpp/src/controller.cpp
)
target_include_directories(softarm_core PUBLIC cpp/include)
target_link_libraries(softarm_core PUBLIC Eigen3::Eigen
  SUNDIALS::kinsol_shared SUNDIALS::nvecserial_shared SUNDIALS::sunlinsoldense_shared
  SUNDIALS::sunmatrixdense_shared SUNDIALS::sunlinsolband_shared SUNDIALS::sunmatrixband_shared)
set_target_properties(softarm_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(softarm_core PRIVATE -O3 ${SOFTARM_WARNINGS})
# AVX2 + FMA where the building CPU has them. Measured on this project's machines:
# -march=native (AVX-512) made the arc-length integration 40 % slower than AVX2 on 3-vectors.
set(SOFTARM_CPU_FLAGS "")
option(SOFTARM_AVX2 "Compile the core with -mavx2 -mfma when the building CPU supports them" ON)
if(SOFTARM_AVX2 AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND EXISTS /proc/cpuinfo)
  file(READ /proc/cpuinfo _cpuinfo)
  if(_cpuinfo MATCHES "avx2" AND _cpuinfo MATCHES "fma")
    # PUBLIC: Eigen aligns fixed-size types (e.g. the 24-double State) to 32 bytes with AVX and
    # to 16 without, so the tests and the bindings must see the core's headers with the same flags.
    target_compile_options(softarm_core PUBLIC -mavx2 -mfma)
    set(SOFTARM_CPU_FLAGS "avx2" "fma")
  endif()
  # Optionally the side-by-side integrations of the shooting Jacobian (arclength_lanes.cpp) alone
  # use AVX-512: 8 guesses per pass instead of 4. In isolation a pass of 8 costs 1.3x a pass of 4,
  # but inside a time step it saved only 1.3 us of 28 (the core changes its AVX-512 frequency
  # licence), and a wheel built so would not run on CPUs without AVX-512: off by default.
  # SOFTARM_LANES must be the same in every translation unit, hence PUBLIC.
  option(SOFTARM_AVX512_LANES "8-wide (AVX-512) lanes when the building CPU supports them" OFF)
  if(SOFTARM_AVX512_LANES AND _cpuinfo MATCHES "avx512f" AND _cpuinfo MATCHES "avx512dq"
     AND _cpuinfo MATCHES "avx512vl")
    set_source_files_properties(cpp/src/arclength_lanes.cpp PROPERTIES
      COMPILE_OPTIONS "-mavx512f;-mavx512dq;-mavx512vl;-Wno-psabi")
    target_compile_definitions(softarm_core PUBLIC SOFTARM_LANES=8)
    list(APPEND SOFTARM_CPU_FLAGS "avx512f" "avx512dq" "avx512vl")
  endif()
endif()

if(SOFTARM_BUILD_PYTHON)
  find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_core NB_STATIC cpp/bindings/module.cpp cpp/bindings/controller.cpp)
  target_link_libraries(_core PRIVATE softarm_core)
  target_compile_options(_core PRIVATE ${SOFTARM_WARNINGS})
  install(TARGETS _core LIBRARY DESTINATION softarm)
  # The CPU features the module was compiled for, checked before it is imported (softarm/_native.py):
  # a clear ImportError on an older CPU instead of an illegal-instruction crash.
  list(JOIN SOFTARM_CPU_FLAGS "\", \"" _flags)
  if(_flags)
    set(_flags "\"${_flags}\",")
  endif()
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/_build_info.py"
       "# Written by CMakeLists.txt at build time.\nREQUIRED_CPU_FLAGS = (${_flags})\n")
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/_build_info.py" DESTINATION softarm)
  # Type stubs of the compiled module (needs the module to import, so not under sanitizers).
  if(NOT SOFTARM_SANITIZE AND COMMAND nanobind_add_stub)
    nanobind_add_stub(_core_stub MODULE _core OUTPUT "${CMAKE_CURRENT_BINARY_DIR}/_core.pyi"
                      PYTHON_PATH "${CMAKE_CURRENT_BINARY_DIR}" DEPENDS _core)
    install(FILES "${CMAKE_CURRENT_BINARY_DIR}/_core.pyi" DESTINATION softarm)
  endif()
endif()

if(SOFTARM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_executable(softarm_core_tests cpp/tests/test_core.cpp cpp/tests/test_controller.cpp cpp/tests/test_multiple_shooting.cpp
  cpp/tests/test_collocation.cpp)
  target_sources(softarm_core_tests PRIVATE cpp/tests/test_actuators.cpp)
  target_link_libraries(softarm_core_tests PRIVATE softarm_core GTest::gtest GTest::gtest_main)
  target_compile_options(softarm_core_tests PRIVATE ${SOFTARM_WARNINGS})
  include(GoogleTest)
  gtest_discover_tests(softarm_core_tests)
endif()
