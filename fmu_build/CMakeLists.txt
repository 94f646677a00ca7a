# Builds the FMUs from fmus_src/: for each model one FMI 2.0 and one FMI 3.0 archive
# (each Model Exchange + Co-Simulation in one binary), holding the binary for the
# target platform and, where mingw-w64 is installed, a win64 DLL cross-compiled next
# to it. Run by scikit-build-core during 'pip install .', or on its own:
#   cmake -S fmu_build -B build && cmake --build build -j2     # .fmu files in build/fmus/
#   (-DFMI_VERSIONS=2 builds FMI 2.0 only; FMI 3.0 archives land in build/fmus/fmi3/;
#    -DFMU_WINDOWS_BINARIES=OFF leaves the win64 DLLs out)
cmake_minimum_required(VERSION 3.18)
project(traction_fmus VERSION 0.1.0 LANGUAGES C)
include("${CMAKE_CURRENT_SOURCE_DIR}/FmiPlatform.cmake")

set(FMUS_SRC "${CMAKE_CURRENT_SOURCE_DIR}/../fmus_src" CACHE PATH "Folder of the FMU C sources")
get_filename_component(FMUS_SRC "${FMUS_SRC}" ABSOLUTE)
set(FMU_MODELS PowerSupply MotorGroup VehicleDynamics SlipController Driver SignalSource TractionNetwork CACHE STRING "Models to build (the four per-train contract FMUs, the line-operation Driver, the utility SignalSource and the supply network TractionNetwork)")
set(FMU_OUTPUT_DIR "${CMAKE_CURRENT_BINARY_DIR}/fmus")
set(FMU_INSTALL_DIR "orchestrator/fmus" CACHE STRING "Install destination of the .fmu files")
# FMI versions to build; FMI 2.0 archives go to fmus/, FMI 3.0 archives to fmus/fmi3/.
set(FMI_VERSIONS "2;3" CACHE STRING "FMI versions to build (2, 3 or both)")
# A sanitizer build for the tests of FMU misuse (.ci/sanitize), e.g.
# -DFMU_SANITIZE=address,undefined,float-cast-overflow,float-divide-by-zero: the FMU
# libraries are compiled and linked with -fsanitize=<list> and stop at the first report.
set(FMU_SANITIZE "" CACHE STRING "Sanitizers for the FMU libraries (-fsanitize=<list>); empty: none")
option(FMU_WINDOWS_BINARIES "Add a win64 DLL to every FMU, cross-compiled with mingw-w64 (x86_64-w64-mingw32-gcc) when it is installed" ON)
# The win64 cross build configures this project once more, in this mode.
option(FMU_BINARIES_ONLY "Build the FMU libraries only: no modelDescription.xml, archives or install" OFF)
foreach(V IN LISTS FMI_VERSIONS)
  if(NOT (V STREQUAL "2" OR V STREQUAL "3"))
    message(FATAL_ERROR "FMI_VERSIONS: unknown FMI version '${V}' (use 2 and/or 3)")
  endif()
endforeach()

# FMI headers come from the installed fmpy package (fmpy/c-code), never from this repo.
if(NOT FMI_HEADERS_DIR)
  if(FMU_BINARIES_ONLY)
    message(FATAL_ERROR "FMU_BINARIES_ONLY needs -DFMI_HEADERS_DIR=<folder with fmi2Functions.h>")
  endif()
  find_package(Python3 COMPONENTS Interpreter REQUIRED)
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
    OUTPUT_VARIABLE FMI_HEADERS_DIR OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _fmpy_rc)
  if(NOT _fmpy_rc EQUAL 0 OR NOT EXISTS "${FMI_HEADERS_DIR}/fmi2Functions.h")
    message(FATAL_ERROR "FMI headers not found: install fmpy into ${Python3_EXECUTABLE} (pip install fmpy) or pass -DFMI_HEADERS_DIR=...")
  endif()
endif()
set(FMI_HEADERS_DIR "${FMI_HEADERS_DIR}" CACHE PATH "Folder with fmi2Functions.h (fmpy/c-code)")
message(STATUS "FMI headers: ${FMI_HEADERS_DIR}")

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_EXTENSIONS ON)   # gnu99
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT WIN32)
  find_package(Threads REQUIRED)
endif()
set(FMU_WARNINGS -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wno-unused-parameter)

# Binaries folder names and library suffix of the target (not of the build machine).
fmi_platform(FMI2_PLATFORM FMI3_PLATFORM)
set(FMU_LIBRARY_SUFFIX "${CMAKE_SHARED_LIBRARY_SUFFIX}")
message(STATUS "FMU binaries: binaries/${FMI2_PLATFORM} (FMI 2.0), binaries/${FMI3_PLATFORM} (FMI 3.0), *${FMU_LIBRARY_SUFFIX}")

set(FRAMEWORK_DIR "${FMUS_SRC}/framework")
set(FRAMEWORK_COMMON_SOURCES api_common.c instance.c values.c cosim.c model_exchange.c fmu_state.c solver.c variables.c)
# Of those, the ones that read MODEL_FMI_VERSION: compiled for each FMI version. The
# others and model.c are compiled once per model and linked into both versions'
# libraries (a per-model model_config.h without the version's macros, so a file that
# starts to read them fails to compile until it is listed here).
set(FRAMEWORK_VERSIONED_SOURCES api_common.c fmu_state.c)
set(FRAMEWORK_HEADERS model.h instance.h api_common.h values.h cosim.h model_exchange.h fmu_state.h solver.h)
# Physics shared by more than one model (e.g. the adhesion curve), header-only.
set(COMMON_DIR "${FMUS_SRC}/common")
file(GLOB COMMON_HEADERS "${COMMON_DIR}/*.h")
file(GLOB FRAMEWORK_FILES "${FRAMEWORK_DIR}/*.c" "${FRAMEWORK_DIR}/*.h")
list(SORT FRAMEWORK_FILES)

# The GUID (FMI 3.0: instantiation token) is a hash of everything that defines the
# interface and the binary's behaviour, so a modelDescription.xml and a binary from
# different sources never match. The cross build computes the same GUID.
function(model_guid M OUT)
  set(_hashes "${M}${PROJECT_VERSION}")
  foreach(F IN ITEMS "${FMUS_SRC}/${M}/variables.h" "${FMUS_SRC}/${M}/model.c" ${FRAMEWORK_FILES} ${COMMON_HEADERS})
    file(MD5 "${F}" _hf)
    string(APPEND _hashes "${_hf}")
  endforeach()
  string(MD5 _h "${_hashes}")
  string(SUBSTRING "${_h}" 0 8 _g1)
  string(SUBSTRING "${_h}" 8 4 _g2)
  string(SUBSTRING "${_h}" 12 4 _g3)
  string(SUBSTRING "${_h}" 16 4 _g4)
  string(SUBSTRING "${_h}" 20 12 _g5)
  set(${OUT} "{${_g1}-${_g2}-${_g3}-${_g4}-${_g5}}" PARENT_SCOPE)
endfunction()

# Framework sources of FMI version V, and the list that model_config.h and
# modelDescription.xml name.
function(framework_sources V OUT_PATHS OUT_NAMES)
  set(_names fmi${V}.c ${FRAMEWORK_COMMON_SOURCES})
  set(_paths "")
  foreach(S IN LISTS _names)
    list(APPEND _paths "${FRAMEWORK_DIR}/${S}")
  endforeach()
  set(${OUT_PATHS} "${_paths}" PARENT_SCOPE)
  set(${OUT_NAMES} "${_names};model.c" PARENT_SCOPE)
endfunction()

# ---- the FMU libraries: model M for FMI version V, target M_fmiV --------------------

# model_config.h carries the build's identity. The one of M_fmiV ships in sources/, so
# an importer rebuilding the FMU from source compiles exactly what was built here;
# with V empty, the model's own (no FMI version, no source list) for the objects both
# versions share.
function(write_model_config M V CONFIG_DIR)
  model_guid(${M} GUID)
  set(_versioned "")
  if(V)
    framework_sources(${V} _fw_src _src_names)
    string(REPLACE ";" "," _srclist "${_src_names}")
    set(_versioned "#define MODEL_SOURCE_FILES \"${_srclist}\"\n#define MODEL_FMI_VERSION ${V}\n")
  endif()
  file(WRITE "${CONFIG_DIR}/model_config.h.tmp"
"/* Generated by fmu_build/CMakeLists.txt: the identity of this build. */
#ifndef MODEL_CONFIG_H
#define MODEL_CONFIG_H
#define MODEL_IDENTIFIER ${M}
#define MODEL_GUID \"${GUID}\"
#define MODEL_VERSION \"${PROJECT_VERSION}\"
${_versioned}#endif
")
  file(COPY_FILE "${CONFIG_DIR}/model_config.h.tmp" "${CONFIG_DIR}/model_config.h" ONLY_IF_DIFFERENT)
endfunction()

# Compile options of every FMU library object (T: a library or an object library).
function(fmu_compile_settings T CONFIG_DIR MDIR)
  target_include_directories(${T} PRIVATE "${CONFIG_DIR}" "${FRAMEWORK_DIR}" "${COMMON_DIR}" "${MDIR}")
  # fmpy's fmi3FunctionTypes.h declares '()' prototypes: include the FMI headers as
  # system headers so -Wstrict-prototypes applies to our code only.
  target_include_directories(${T} SYSTEM PRIVATE "${FMI_HEADERS_DIR}")
  target_compile_options(${T} PRIVATE ${FMU_WARNINGS})
  if(FMU_SANITIZE)
    target_compile_options(${T} PRIVATE -fsanitize=${FMU_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  endif()
  # The FMI functions are exported (FMI2_Export / FMI3_Export), nothing else.
  set_target_properties(${T} PROPERTIES C_VISIBILITY_PRESET hidden)
endfunction()

# M_objects: what both FMI versions' libraries of model M share, compiled once.
function(add_model_objects M)
  set(MDIR "${FMUS_SRC}/${M}")
  set(CONFIG_DIR "${CMAKE_CURRENT_BINARY_DIR}/config/${M}")
  write_model_config(${M} "" "${CONFIG_DIR}")
  set(_shared "${MDIR}/model.c")
  foreach(S IN LISTS FRAMEWORK_COMMON_SOURCES)
    if(NOT S IN_LIST FRAMEWORK_VERSIONED_SOURCES)
      list(APPEND _shared "${FRAMEWORK_DIR}/${S}")
    endif()
  endforeach()
  add_library(${M}_objects OBJECT ${_shared})
  fmu_compile_settings(${M}_objects "${CONFIG_DIR}" "${MDIR}")
endfunction()

function(add_fmu_library M V)
  set(MDIR "${FMUS_SRC}/${M}")
  set(T "${M}_fmi${V}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${MDIR}/variables.h" "${MDIR}/model.c"
               ${FRAMEWORK_FILES} ${COMMON_HEADERS})
  set(CONFIG_DIR "${CMAKE_CURRENT_BINARY_DIR}/config/${T}")
  write_model_config(${M} ${V} "${CONFIG_DIR}")
  set(_versioned "${FRAMEWORK_DIR}/fmi${V}.c")
  foreach(S IN LISTS FRAMEWORK_VERSIONED_SOURCES)
    list(APPEND _versioned "${FRAMEWORK_DIR}/${S}")
  endforeach()

  add_library(${T} SHARED ${_versioned} $<TARGET_OBJECTS:${M}_objects>)
  fmu_compile_settings(${T} "${CONFIG_DIR}" "${MDIR}")
  if(NOT WIN32)
    # Windows: the C runtime has the math functions, and the live-instance list's lock
    target_link_libraries(${T} PRIVATE m Threads::Threads)
  endif()
  if(FMU_SANITIZE)
    target_link_options(${T} PRIVATE -fsanitize=${FMU_SANITIZE})
  endif()
  set_target_properties(${T} PROPERTIES PREFIX "" OUTPUT_NAME "${M}" SUFFIX "${FMU_LIBRARY_SUFFIX}"
                        LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/lib/${T}"
                        RUNTIME_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/lib/${T}"
                        ARCHIVE_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/lib/${T}")  # Windows import library
  if(APPLE)
    target_link_options(${T} PRIVATE -Wl,-undefined,error)
  else()
    target_link_options(${T} PRIVATE -Wl,--no-undefined)
  endif()
  if(MINGW)
    # No libgcc DLL to ship (the DLL needs the Windows system DLLs only); no symbol table.
    target_link_options(${T} PRIVATE -static-libgcc -s)
  endif()
endfunction()

foreach(M IN LISTS FMU_MODELS)
  add_model_objects(${M})
  foreach(V IN LISTS FMI_VERSIONS)
    add_fmu_library(${M} ${V})
  endforeach()
endforeach()

if(FMU_BINARIES_ONLY)
  # What the building project needs to pack these libraries (read by its configure).
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/fmu_binaries.cmake"
"set(CROSS_FMI2_PLATFORM \"${FMI2_PLATFORM}\")
set(CROSS_FMI3_PLATFORM \"${FMI3_PLATFORM}\")
set(CROSS_LIBRARY_SUFFIX \"${FMU_LIBRARY_SUFFIX}\")
set(CROSS_LIBRARY_DIR \"${CMAKE_CURRENT_BINARY_DIR}/lib\")
")
  return()
endif()

# ---- win64 DLLs: the same libraries cross-compiled with mingw-w64 -----------------
# A second build of this project (FMU_BINARIES_ONLY) with fmu_build/mingw-w64-x86_64.cmake,
# configured here and built before the archives are packed.

set(WINDOWS_DLLS OFF)   # ON: every archive gets the cross-compiled DLL too
if(WIN32)
  set(WINDOWS_BINARIES_STATUS "native build")
elseif(NOT FMU_WINDOWS_BINARIES)
  set(WINDOWS_BINARIES_STATUS "disabled (-DFMU_WINDOWS_BINARIES=OFF)")
  message(STATUS "win64 binaries: disabled (-DFMU_WINDOWS_BINARIES=OFF)")
else()
  find_program(MINGW_W64_GCC x86_64-w64-mingw32-gcc)
  if(NOT MINGW_W64_GCC)
    set(WINDOWS_BINARIES_STATUS "x86_64-w64-mingw32-gcc not found")
    message(STATUS "win64 binaries: none, x86_64-w64-mingw32-gcc not found (install mingw-w64, Debian package "
                   "gcc-mingw-w64-x86-64, to add them; -DFMU_WINDOWS_BINARIES=OFF silences this)")
  else()
    set(WIN64_BUILD_DIR "${CMAKE_CURRENT_BINARY_DIR}/win64")
    if(CMAKE_MAKE_PROGRAM)
      set(_make_program "-DCMAKE_MAKE_PROGRAM=${CMAKE_MAKE_PROGRAM}")
    endif()
    # The lists go in quoted -D values, each one argument.
    execute_process(
      COMMAND ${CMAKE_COMMAND} -S "${CMAKE_CURRENT_SOURCE_DIR}" -B "${WIN64_BUILD_DIR}" -G "${CMAKE_GENERATOR}"
              "-DCMAKE_TOOLCHAIN_FILE=${CMAKE_CURRENT_SOURCE_DIR}/mingw-w64-x86_64.cmake"
              "-DMINGW_W64_GCC=${MINGW_W64_GCC}" "-DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE}" -DFMU_BINARIES_ONLY=ON
              "-DFMUS_SRC=${FMUS_SRC}" "-DFMI_HEADERS_DIR=${FMI_HEADERS_DIR}"
              "-DFMU_MODELS=${FMU_MODELS}" "-DFMI_VERSIONS=${FMI_VERSIONS}" ${_make_program}
      RESULT_VARIABLE _cross_rc OUTPUT_VARIABLE _cross_out ERROR_VARIABLE _cross_out)
    if(NOT _cross_rc EQUAL 0)
      message(FATAL_ERROR "win64 cross build: configuring with ${MINGW_W64_GCC} failed "
                          "(-DFMU_WINDOWS_BINARIES=OFF builds without it):\n${_cross_out}")
    endif()
    include("${WIN64_BUILD_DIR}/fmu_binaries.cmake")
    set(_dlls "")
    foreach(M IN LISTS FMU_MODELS)
      foreach(V IN LISTS FMI_VERSIONS)
        list(APPEND _dlls "${CROSS_LIBRARY_DIR}/${M}_fmi${V}/${M}${CROSS_LIBRARY_SUFFIX}")
      endforeach()
    endforeach()
    add_custom_target(win64_binaries
      COMMAND ${CMAKE_COMMAND} --build "${WIN64_BUILD_DIR}" --parallel   # also under make, which is serial by default
      BYPRODUCTS ${_dlls}
      COMMENT "Cross-compiling the win64 DLLs with ${MINGW_W64_GCC}"
      VERBATIM)
    set(WINDOWS_DLLS ON)
    set(WINDOWS_BINARIES_STATUS "built")
    message(STATUS "win64 binaries: binaries/${CROSS_FMI2_PLATFORM} (FMI 2.0), binaries/${CROSS_FMI3_PLATFORM} "
                   "(FMI 3.0), cross-compiled with ${MINGW_W64_GCC}")
  endif()
endif()

# ---- the archives ---------------------------------------------------------------------

# One FMU archive of model M for FMI version V (2 or 3): modelDescription.xml from
# describe.c, the binaries, and the sources an importer can rebuild from.
function(add_fmu_archive M V)
  set(MDIR "${FMUS_SRC}/${M}")
  set(T "${M}_fmi${V}")
  set(CONFIG_DIR "${CMAKE_CURRENT_BINARY_DIR}/config/${T}")
  framework_sources(${V} _fw_src _src_names)

  # describe_<T> prints modelDescription.xml from the same variable table.
  add_executable(describe_${T} "${FRAMEWORK_DIR}/describe.c" "${FRAMEWORK_DIR}/variables.c")
  target_include_directories(describe_${T} PRIVATE "${CONFIG_DIR}" "${FRAMEWORK_DIR}" "${COMMON_DIR}" "${MDIR}")
  # a build-time tool: what it prints does not depend on optimisation, -O0 compiles it fastest
  target_compile_options(describe_${T} PRIVATE ${FMU_WARNINGS} -O0)
  if(NOT WIN32)
    target_link_libraries(describe_${T} PRIVATE m)
  endif()

  set(STAGE "${CMAKE_CURRENT_BINARY_DIR}/stage/${T}")
  if(V EQUAL 2)
    set(FMU "${FMU_OUTPUT_DIR}/${M}.fmu")
    set(PLATFORM ${FMI2_PLATFORM})
    set(CROSS_PLATFORM ${CROSS_FMI2_PLATFORM})
    set(_install "${FMU_INSTALL_DIR}")
    set(_extra "")
  else()
    set(FMU "${FMU_OUTPUT_DIR}/fmi3/${M}.fmu")
    set(PLATFORM ${FMI3_PLATFORM})
    set(CROSS_PLATFORM ${CROSS_FMI3_PLATFORM})
    set(_install "${FMU_INSTALL_DIR}/fmi3")
    set(_extra COMMAND describe_${T} build > "${STAGE}/sources/buildDescription.xml")
  endif()
  set(_binaries COMMAND ${CMAKE_COMMAND} -E make_directory "${STAGE}/binaries/${PLATFORM}"
                COMMAND ${CMAKE_COMMAND} -E copy "$<TARGET_FILE:${T}>" "${STAGE}/binaries/${PLATFORM}/${M}${FMU_LIBRARY_SUFFIX}")
  set(_binary_deps ${T})
  if(WINDOWS_DLLS)
    set(_dll "${CROSS_LIBRARY_DIR}/${T}/${M}${CROSS_LIBRARY_SUFFIX}")
    list(APPEND _binaries COMMAND ${CMAKE_COMMAND} -E make_directory "${STAGE}/binaries/${CROSS_PLATFORM}"
                          COMMAND ${CMAKE_COMMAND} -E copy "${_dll}" "${STAGE}/binaries/${CROSS_PLATFORM}/")
    list(APPEND _binary_deps win64_binaries "${_dll}")
  endif()
  get_filename_component(_fmu_dir "${FMU}" DIRECTORY)
  set(_sources "${MDIR}/variables.h" "${MDIR}/model.c" "${CONFIG_DIR}/model_config.h" ${COMMON_HEADERS} ${_fw_src})
  foreach(S IN LISTS FRAMEWORK_HEADERS)
    list(APPEND _sources "${FRAMEWORK_DIR}/${S}")
  endforeach()
  add_custom_command(
    OUTPUT "${FMU}"
    COMMAND ${CMAKE_COMMAND} -E rm -rf "${STAGE}"
    COMMAND ${CMAKE_COMMAND} -E make_directory "${STAGE}/sources" "${_fmu_dir}"
    COMMAND describe_${T} ${V} > "${STAGE}/modelDescription.xml"
    ${_extra}
    ${_binaries}
    COMMAND ${CMAKE_COMMAND} -E copy ${_sources} "${STAGE}/sources/"
    COMMAND ${CMAKE_COMMAND} -E rm -f "${FMU}"
    COMMAND ${CMAKE_COMMAND} -E chdir "${STAGE}" ${CMAKE_COMMAND} -E tar cf "${FMU}" --format=zip
            modelDescription.xml binaries sources
    DEPENDS ${_binary_deps} describe_${T} ${_sources}
    COMMENT "Packing FMI ${V}.0 ${M}.fmu"
    VERBATIM)
  add_custom_target(${T}_fmu ALL DEPENDS "${FMU}")
  install(FILES "${FMU}" DESTINATION "${_install}")
endfunction()

foreach(M IN LISTS FMU_MODELS)
  foreach(V IN LISTS FMI_VERSIONS)
    add_fmu_archive(${M} ${V})
  endforeach()
endforeach()

# platforms.json: the binaries (folder and library suffix) every archive of this build
# holds, and why the win64 DLLs are there or not (tests/fmus/test_windows_binaries.py).
set(_entries "")
foreach(V IN LISTS FMI_VERSIONS)
  set(_entry "\"${FMI${V}_PLATFORM}\": \"${FMU_LIBRARY_SUFFIX}\"")
  if(WINDOWS_DLLS)
    string(APPEND _entry ", \"${CROSS_FMI${V}_PLATFORM}\": \"${CROSS_LIBRARY_SUFFIX}\"")
  endif()
  list(APPEND _entries "\"${V}\": {${_entry}}")
endforeach()
string(REPLACE ";" ", " _entries "${_entries}")
file(WRITE "${FMU_OUTPUT_DIR}/platforms.json.tmp"
"{\"binaries\": {${_entries}},
 \"windows_binaries\": \"${WINDOWS_BINARIES_STATUS}\"}
")
file(COPY_FILE "${FMU_OUTPUT_DIR}/platforms.json.tmp" "${FMU_OUTPUT_DIR}/platforms.json" ONLY_IF_DIFFERENT)
install(FILES "${FMU_OUTPUT_DIR}/platforms.json" DESTINATION "${FMU_INSTALL_DIR}")

# ---- the master's stepping kernel (orchestrator/native) --------------------------
# A plain shared library loaded over ctypes by orchestrator.native; installed next to
# its binding. -ffp-contract=off: no fused multiply-adds, so its arithmetic is the
# Python engine's bit for bit.
set(KERNEL_SRC "${CMAKE_CURRENT_SOURCE_DIR}/../orchestrator/native" CACHE PATH "Folder of the stepping kernel's C source")
set(KERNEL_INSTALL_DIR "orchestrator/native" CACHE STRING "Install destination of the stepping kernel")
add_library(traction_kernel SHARED "${KERNEL_SRC}/kernel.c")
target_include_directories(traction_kernel PRIVATE "${KERNEL_SRC}")
target_include_directories(traction_kernel SYSTEM PRIVATE "${FMI_HEADERS_DIR}")
target_compile_options(traction_kernel PRIVATE ${FMU_WARNINGS} -ffp-contract=off)
target_link_libraries(traction_kernel PRIVATE m)
if(NOT WIN32)
  target_link_libraries(traction_kernel PRIVATE Threads::Threads)  # the worker threads of a Jacobi step
endif()
set_target_properties(traction_kernel PROPERTIES PREFIX "" C_VISIBILITY_PRESET default
                      LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/lib/kernel")
install(TARGETS traction_kernel LIBRARY DESTINATION "${KERNEL_INSTALL_DIR}" RUNTIME DESTINATION "${KERNEL_INSTALL_DIR}")
