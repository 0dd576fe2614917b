# Drivers written by `sintercal export mercurydpm` (see README.md beside this file).
# Put this directory at Drivers/Sintercal of a MercuryDPM source tree and add the line
#     add_subdirectory(Sintercal)
# to Drivers/CMakeLists.txt; then `make SintercalPair SintercalBed` in the build directory.
include_directories(${MercuryDPM_SOURCE_DIR}/Kernel ${MercuryDPM_BINARY_DIR}/Kernel
                    ${CMAKE_CURRENT_SOURCE_DIR})
foreach(DRIVER SintercalPair SintercalBed)
    add_executable(${DRIVER} ${DRIVER}.cpp)
    target_link_libraries(${DRIVER} MercuryBase)
endforeach()
