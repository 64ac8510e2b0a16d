cmake_minimum_required(VERSION 3.16)
project(wmscene VERSION 0.1.0 LANGUAGES C CXX)

option(WMSCENE_OPENCL "Build the OpenCL feature path (PoCL or any OpenCL 1.2 device)" ON)
option(WMSCENE_TESTS "Build the GoogleTest suite" ON)
option(WMSCENE_BENCH "Build the benchmarks" ON)
option(WMSCENE_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(WMSCENE_NATIVE "Tune for the build machine (-march=native)" ON)
option(WMSCENE_MPI "build-model with MPI: ranks split the features stage (docs/scale.md)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

add_compile_options(-Wall -Wextra)
if(WMSCENE_NATIVE)
  add_compile_options(-march=native)
endif()
if(WMSCENE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

include(cmake/Dependencies.cmake)
include(cmake/EmbedKernels.cmake)
include(cmake/Python.cmake)
if(WMSCENE_BUILD_PYTHON)
  # The module is a shared object that links the static module libraries.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

# ---- the library: one static library per module (src/<module>/), wmscene = all of them ----
# Module dependencies: the modules each one includes (a module may use the modules listed
# after it; what they use comes with them).
set(WMSCENE_MODULE_DEPS
  "util:"
  "ocl:util"
  "features:ocl,util"
  "io:util"
  "index:features,util"
  "percepts:features,index,util"
  "scene:util"
  "wm:util"
  "baselines:wm,util"
  "sim:features,util"
  "model:percepts,features,index,wm,baselines,util"
  "pipeline:model,io,scene,features,index,wm,baselines,percepts,util"
  "eval:pipeline,model,io,util")
# Test and benchmark support, built as wmscene_sim and not part of wmscene: the hallway
# simulator (src/sim/), synthetic window features (percepts/synthetic.hpp) and coarsened
# colour histograms (features/coarsen.hpp; the last two keep their modules' folders and
# namespaces). A tool, benchmark or test that includes one of their headers links wmscene_sim.
set(WMSCENE_SUPPORT_SOURCES
  ${CMAKE_SOURCE_DIR}/src/percepts/synthetic.cpp ${CMAKE_SOURCE_DIR}/src/features/coarsen.cpp)
set(WMSCENE_SUPPORT_INCLUDES "#include \"(sim/|percepts/synthetic\\.hpp|features/coarsen\\.hpp)")
add_library(wmscene INTERFACE)
foreach(entry ${WMSCENE_MODULE_DEPS})
  string(REPLACE ":" ";" parts "${entry}")
  list(GET parts 0 mod)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/${mod}/*.cpp)
  list(REMOVE_ITEM srcs ${WMSCENE_SUPPORT_SOURCES})
  if(mod STREQUAL "sim")
    list(APPEND srcs ${WMSCENE_SUPPORT_SOURCES})
  endif()
  if(NOT WMSCENE_OPENCL)
    list(FILTER srcs EXCLUDE REGEX ".*/src/ocl/.*")
    list(FILTER srcs EXCLUDE REGEX ".*_ocl\\.cpp$")
  endif()
  if(NOT srcs)
    continue()
  endif()
  add_library(wmscene_${mod} STATIC ${srcs})
  target_include_directories(wmscene_${mod} PUBLIC ${CMAKE_SOURCE_DIR}/src)
  target_compile_definitions(wmscene_${mod} PUBLIC WMSCENE_VERSION="${PROJECT_VERSION}")
  target_link_libraries(wmscene_${mod} PUBLIC
    ${OpenCV_LIBS} Eigen3::Eigen hdf5_c nlohmann_json::nlohmann_json spdlog::spdlog Threads::Threads)
  list(LENGTH parts n)
  if(n GREATER 1)
    list(GET parts 1 deps)
    string(REPLACE "," ";" deps "${deps}")
    foreach(d ${deps})
      if(TARGET wmscene_${d})
        target_link_libraries(wmscene_${mod} PUBLIC wmscene_${d})
      endif()
    endforeach()
  endif()
  if(NOT mod STREQUAL "sim")
    target_link_libraries(wmscene INTERFACE wmscene_${mod})
  endif()
endforeach()
# Links wmscene_sim into target when one of sources includes a support header.
function(wmscene_link_support target)
  foreach(src ${ARGN})
    file(STRINGS ${src} uses REGEX "${WMSCENE_SUPPORT_INCLUDES}")
    if(uses)
      target_link_libraries(${target} PRIVATE wmscene_sim)
      return()
    endif()
  endforeach()
endfunction()
if(TARGET wmscene_index)
  target_link_libraries(wmscene_index PUBLIC flann_cpp)
endif()
if(WMSCENE_OPENCL AND TARGET wmscene_ocl)
  wmscene_embed_kernels(wmscene_ocl ${CMAKE_SOURCE_DIR}/kernels)
  target_compile_definitions(wmscene_ocl PUBLIC WMSCENE_HAVE_OPENCL=1 CL_TARGET_OPENCL_VERSION=120)
  target_link_libraries(wmscene_ocl PUBLIC OpenCL::OpenCL)
endif()

# ---- executables (thin front ends) -------------------------------------------------------
function(wmscene_executable name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE wmscene CLI11::CLI11)
  wmscene_link_support(${name} ${source})
endfunction()
wmscene_executable(build-model builder/build_model.cpp)
if(WMSCENE_MPI)
  find_package(MPI REQUIRED COMPONENTS CXX)
  target_link_libraries(build-model PRIVATE MPI::MPI_CXX)
  target_compile_definitions(build-model PRIVATE WMSCENE_HAVE_MPI=1)
endif()
wmscene_executable(runtime runtime/runtime.cpp)
wmscene_executable(evaluate evaluate/evaluate.cpp)
file(GLOB WMSCENE_TOOLS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.cpp)
foreach(src ${WMSCENE_TOOLS})
  get_filename_component(base ${src} NAME_WE)
  string(REPLACE "_" "-" exe ${base})
  wmscene_executable(${exe} ${src})
endforeach()

# ---- the Python module (python/ -> build/python/wmscene*.so; cmake/Python.cmake) ----------
if(WMSCENE_BUILD_PYTHON)
  pybind11_add_module(wmscene_python MODULE NO_EXTRAS python/wmscene.cpp)
  set_target_properties(wmscene_python PROPERTIES OUTPUT_NAME wmscene
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
  target_link_libraries(wmscene_python PRIVATE wmscene CLI11::CLI11)  # CLI11: evaluate()'s keywords (eval/cli_options.hpp)
endif()

if(WMSCENE_BENCH)
  file(GLOB WMSCENE_BENCHES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/bench_*.cpp)
  foreach(src ${WMSCENE_BENCHES})
    get_filename_component(base ${src} NAME_WE)
    string(REPLACE "_" "-" exe ${base})
    wmscene_executable(${exe} ${src})
    if(TARGET benchmark::benchmark)
      target_link_libraries(${exe} PRIVATE benchmark::benchmark)
    endif()
  endforeach()
endif()

if(WMSCENE_TESTS)
  enable_testing()
  include(GoogleTest)
  file(GLOB WMSCENE_TESTS_SRC CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/*_test.cpp)
  # ctest reports a test as skipped when GoogleTest's summary ends with its list of skipped
  # tests and nothing after it: a binary that also failed a test (or leaked, under ASan) prints
  # more and stays failed, since a matching skip expression overrides the exit code.
  set(WMSCENE_GTEST_SKIPPED "\\[  SKIPPED \\] [0-9]+ tests?, listed below:([^[A-Za-z0-9=#:]*\\[  SKIPPED \\] [A-Za-z0-9_/.]+)*[^[A-Za-z0-9=#:]*( *YOU HAVE [0-9]+ DISABLED TESTS?[^[A-Za-z0-9=#:]*)?$")
  foreach(src ${WMSCENE_TESTS_SRC})
    get_filename_component(base ${src} NAME_WE)
    # tests/<module>_*test.cpp links only its module (and what that module uses)
    string(REGEX REPLACE "_.*" "" mod ${base})
    add_executable(${base} ${src})
    if(TARGET wmscene_${mod})
      target_link_libraries(${base} PRIVATE wmscene_${mod})
    else()
      target_link_libraries(${base} PRIVATE wmscene)
    endif()
    wmscene_link_support(${base} ${src})
    target_link_libraries(${base} PRIVATE GTest::gtest GTest::gtest_main)
    target_compile_definitions(${base} PRIVATE
      WMSCENE_SOURCE_DIR="${CMAKE_SOURCE_DIR}" WMSCENE_BINARY_DIR="${CMAKE_BINARY_DIR}")
    # Suites that share an expensive fixture (rendered frames, a built model) run as one
    # ctest test; the others are discovered test by test.
    if(base MATCHES "^(e2e|evaluate|reliability)_test$")
      add_test(NAME ${base} COMMAND ${base})
      set_tests_properties(${base} PROPERTIES ENVIRONMENT "WMSCENE_BIN=${CMAKE_BINARY_DIR}/bin"
        SKIP_REGULAR_EXPRESSION "${WMSCENE_GTEST_SKIPPED}")
    else()
      gtest_discover_tests(${base} DISCOVERY_TIMEOUT 60
        PROPERTIES ENVIRONMENT "WMSCENE_BIN=${CMAKE_BINARY_DIR}/bin" SKIP_REGULAR_EXPRESSION "${WMSCENE_GTEST_SKIPPED}")
    endif()
  endforeach()
  # The MPI build (WMSCENE_MPI): build-model under mpiexec with two ranks.
  if(WMSCENE_MPI)
    add_executable(mpi_build_test tests/mpi/mpi_build_test.cpp)
    target_link_libraries(mpi_build_test PRIVATE wmscene GTest::gtest GTest::gtest_main)
    target_compile_definitions(mpi_build_test PRIVATE WMSCENE_BINARY_DIR="${CMAKE_BINARY_DIR}"
      WMSCENE_MPIEXEC="${MPIEXEC_EXECUTABLE}")
    add_test(NAME mpi_build_test COMMAND mpi_build_test)
    set_tests_properties(mpi_build_test PROPERTIES ENVIRONMENT "WMSCENE_BIN=${CMAKE_BINARY_DIR}/bin"
      SKIP_REGULAR_EXPRESSION "${WMSCENE_GTEST_SKIPPED}")
  endif()
  # The Python tests (tests/python, unittest) with the module built here and the executables
  # of bin/ (their fixtures are made by make-hallway and build-model).
  if(WMSCENE_BUILD_PYTHON)
    add_test(NAME python_test COMMAND ${PYTHON_EXECUTABLE} -m unittest discover -v
      -s ${CMAKE_SOURCE_DIR}/tests/python -p "*_test.py")
    set_tests_properties(python_test PROPERTIES ENVIRONMENT
      "PYTHONPATH=${CMAKE_BINARY_DIR}/python;WMSCENE_BIN=${CMAKE_BINARY_DIR}/bin;WMSCENE_BINARY_DIR=${CMAKE_BINARY_DIR}")
  endif()
endif()

# ---- libFuzzer targets (fuzz/*.cpp -> bin/fuzz-*; clang only; scripts/fuzz) --------------
option(WMSCENE_FUZZ "Build the libFuzzer targets of fuzz/ (needs clang)" OFF)
if(WMSCENE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "WMSCENE_FUZZ needs clang++ (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  # Coverage instrumentation for the library too, so the fuzzers see inside the loaders.
  foreach(entry ${WMSCENE_MODULE_DEPS})
    string(REGEX REPLACE ":.*" "" mod "${entry}")
    if(TARGET wmscene_${mod})
      target_compile_options(wmscene_${mod} PRIVATE -fsanitize=fuzzer-no-link)
    endif()
  endforeach()
  file(GLOB WMSCENE_FUZZERS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/fuzz/*.cpp)
  foreach(src ${WMSCENE_FUZZERS})
    get_filename_component(base ${src} NAME_WE)
    string(REPLACE "_" "-" exe ${base})
    add_executable(${exe} ${src})
    target_include_directories(${exe} PRIVATE ${CMAKE_SOURCE_DIR})
    target_compile_options(${exe} PRIVATE -fsanitize=fuzzer)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(${exe} PRIVATE wmscene)
  endforeach()
endif()
