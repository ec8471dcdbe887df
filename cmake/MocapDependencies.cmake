# SPDX-License-Identifier: Apache-2.0
# Finds every third-party dependency; a missing one stops configuration with the
# Debian package that provides it (scripts/setup.sh installs them all).

function(mocap_require_package name debian_package)
  find_package(${name} ${ARGN} QUIET)
  if(NOT ${name}_FOUND)
    message(FATAL_ERROR
      "mocap: dependency '${name}' not found. Install the Debian package "
      "'${debian_package}' (apt-get install ${debian_package}) or run scripts/setup.sh.")
  endif()
endfunction()

function(mocap_require_pkgconfig target module debian_package)
  pkg_check_modules(${target} QUIET IMPORTED_TARGET ${module})
  if(NOT ${target}_FOUND)
    message(FATAL_ERROR
      "mocap: pkg-config module '${module}' not found. Install the Debian package "
      "'${debian_package}' (apt-get install ${debian_package}) or run scripts/setup.sh.")
  endif()
endfunction()

find_package(PkgConfig QUIET)
if(NOT PkgConfig_FOUND)
  message(FATAL_ERROR "mocap: pkg-config not found. Install the Debian package 'pkg-config'.")
endif()

find_package(Threads REQUIRED)
mocap_require_package(Eigen3 libeigen3-dev 3.3 NO_MODULE)
mocap_require_package(tomlplusplus libtomlplusplus-dev)
mocap_require_package(spdlog libspdlog-dev)
mocap_require_package(nlohmann_json nlohmann-json3-dev)
mocap_require_package(CLI11 libcli11-dev)
mocap_require_package(Ceres libceres-dev)
mocap_require_package(OpenCV libopencv-dev COMPONENTS core imgproc imgcodecs calib3d features2d)
mocap_require_pkgconfig(SQLite3 sqlite3 libsqlite3-dev)
if(MOCAP_BUILD_TESTS)
  mocap_require_package(GTest libgtest-dev)
endif()
# GigE Vision / USB3 Vision cameras (the `aravis` backend and firmware_sim's GigE Vision server);
# its .pc file requires libusb-1.0's.
mocap_require_pkgconfig(Aravis aravis-0.8 libaravis-dev)
