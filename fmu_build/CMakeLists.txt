# Builds the FMI 2.0 FMUs (Model Exchange + Co-Simulation in one archive) from
# fmus_src/. Run by scikit-build-core during 'pip install .', or on its own:
#   cmake -S fmu_build -B build && cmake --build build -j2     # .fmu files in build/fmus/
cmake_minimum_required(VERSION 3.18)
project(traction_fmus VERSION 0.1.0 LANGUAGES C)

set(FMUS_SRC "${CMAKE_CURRENT_SOURCE_DIR}/../fmus_src" CACHE PATH "Folder of the FMU C sources")
get_filename_component(FMUS_SRC "${FMUS_SRC}" ABSOLUTE)
set(FMU_MODELS PowerSupply MotorGroup VehicleDynamics SlipController CACHE STRING "Models to build")
set(FMU_OUTPUT_DIR "${CMAKE_CURRENT_BINARY_DIR}/fmus")
set(FMU_INSTALL_DIR "orchestrator/fmus" CACHE STRING "Install destination of the .fmu files")

# FMI headers come from the installed fmpy package (fmpy/c-code), never from this repo.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
if(NOT FMI_HEADERS_DIR)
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
set(FMU_WARNINGS -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wno-unused-parameter)

set(FRAMEWORK_DIR "${FMUS_SRC}/framework")
set(FRAMEWORK_SOURCES fmi2.c instance.c solver.c variables.c)
set(FRAMEWORK_HEADERS model.h instance.h)
# Physics shared by more than one model (e.g. the adhesion curve), header-only.
set(COMMON_DIR "${FMUS_SRC}/common")
file(GLOB COMMON_HEADERS "${COMMON_DIR}/*.h")

foreach(M IN LISTS FMU_MODELS)
  set(MDIR "${FMUS_SRC}/${M}")
  # The GUID is a hash of everything that defines the interface and the binary's
  # behaviour, so a modelDescription.xml and a binary from different sources differ.
  set(_hashes "${M}${PROJECT_VERSION}")
  file(GLOB _fw_files "${FRAMEWORK_DIR}/*.c" "${FRAMEWORK_DIR}/*.h")
  list(SORT _fw_files)
  foreach(F IN ITEMS "${MDIR}/variables.h" "${MDIR}/model.c" ${_fw_files} ${COMMON_HEADERS})
    file(MD5 "${F}" _hf)
    string(APPEND _hashes "${_hf}")
  endforeach()
  string(MD5 _h "${_hashes}")
  string(SUBSTRING "${_h}" 0 8 _g1)
  string(SUBSTRING "${_h}" 8 4 _g2)
  string(SUBSTRING "${_h}" 12 4 _g3)
  string(SUBSTRING "${_h}" 16 4 _g4)
  string(SUBSTRING "${_h}" 20 12 _g5)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${MDIR}/variables.h" "${MDIR}/model.c" ${_fw_files} ${COMMON_HEADERS})
  set(GUID "{${_g1}-${_g2}-${_g3}-${_g4}-${_g5}}")

  set(_fw_src "")
  foreach(S IN LISTS FRAMEWORK_SOURCES)
    list(APPEND _fw_src "${FRAMEWORK_DIR}/${S}")
  endforeach()
  string(REPLACE ";" "," _srclist "${FRAMEWORK_SOURCES};model.c")
  set(_defs MODEL_IDENTIFIER=${M} "MODEL_GUID=\"${GUID}\"" "MODEL_VERSION=\"${PROJECT_VERSION}\""
            "MODEL_SOURCE_FILES=\"${_srclist}\"")

  add_library(${M} SHARED ${_fw_src} "${MDIR}/model.c")
  target_include_directories(${M} PRIVATE "${FRAMEWORK_DIR}" "${COMMON_DIR}" "${MDIR}" "${FMI_HEADERS_DIR}")
  target_compile_definitions(${M} PRIVATE ${_defs})
  target_compile_options(${M} PRIVATE ${FMU_WARNINGS})
  target_link_libraries(${M} PRIVATE m)
  set_target_properties(${M} PROPERTIES PREFIX "" C_VISIBILITY_PRESET hidden
                        LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/lib/${M}")
  target_link_options(${M} PRIVATE -Wl,--no-undefined)

  # describe_<M> prints modelDescription.xml from the same variable table.
  add_executable(describe_${M} "${FRAMEWORK_DIR}/describe.c" "${FRAMEWORK_DIR}/variables.c")
  target_include_directories(describe_${M} PRIVATE "${FRAMEWORK_DIR}" "${COMMON_DIR}" "${MDIR}")
  target_compile_definitions(describe_${M} PRIVATE ${_defs})
  target_compile_options(describe_${M} PRIVATE ${FMU_WARNINGS})
  target_link_libraries(describe_${M} PRIVATE m)

  set(STAGE "${CMAKE_CURRENT_BINARY_DIR}/stage/${M}")
  set(FMU "${FMU_OUTPUT_DIR}/${M}.fmu")
  set(_sources "${MDIR}/variables.h" "${MDIR}/model.c" ${COMMON_HEADERS})
  foreach(S IN LISTS FRAMEWORK_HEADERS)
    list(APPEND _sources "${FRAMEWORK_DIR}/${S}")
  endforeach()
  foreach(S IN LISTS FRAMEWORK_SOURCES)
    list(APPEND _sources "${FRAMEWORK_DIR}/${S}")
  endforeach()
  add_custom_command(
    OUTPUT "${FMU}"
    COMMAND ${CMAKE_COMMAND} -E rm -rf "${STAGE}"
    COMMAND ${CMAKE_COMMAND} -E make_directory "${STAGE}/binaries/linux64" "${STAGE}/sources" "${FMU_OUTPUT_DIR}"
    COMMAND describe_${M} > "${STAGE}/modelDescription.xml"
    COMMAND ${CMAKE_COMMAND} -E copy "$<TARGET_FILE:${M}>" "${STAGE}/binaries/linux64/${M}.so"
    COMMAND ${CMAKE_COMMAND} -E copy ${_sources} "${STAGE}/sources/"
    COMMAND ${CMAKE_COMMAND} -E rm -f "${FMU}"
    COMMAND ${CMAKE_COMMAND} -E chdir "${STAGE}" ${CMAKE_COMMAND} -E tar cf "${FMU}" --format=zip
            modelDescription.xml binaries sources
    DEPENDS ${M} describe_${M} ${_sources}
    COMMENT "Packing ${M}.fmu"
    VERBATIM)
  add_custom_target(${M}_fmu ALL DEPENDS "${FMU}")
  install(FILES "${FMU}" DESTINATION "${FMU_INSTALL_DIR}")
endforeach()
