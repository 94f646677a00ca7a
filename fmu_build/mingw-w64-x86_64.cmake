# Toolchain of the win64 cross build (mingw-w64, Debian package gcc-mingw-w64-x86-64).
# fmu_build/CMakeLists.txt configures a second build of the FMU libraries with it and
# packs the DLLs next to the host's binaries; MINGW_W64_GCC is the compiler it found.
set(CMAKE_SYSTEM_NAME Windows)
set(CMAKE_SYSTEM_PROCESSOR x86_64)
if(NOT MINGW_W64_GCC)
  set(MINGW_W64_GCC x86_64-w64-mingw32-gcc)
endif()
set(CMAKE_C_COMPILER "${MINGW_W64_GCC}")
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES MINGW_W64_GCC)
