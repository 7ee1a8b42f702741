# Dependency lookup. Every package here is a Debian 12 package installed by tools/deps.sh.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(absl REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PNG REQUIRED)
find_package(Threads REQUIRED)
find_package(SQLite3 REQUIRED)
# libpqxx 6.4 (libpqxx-dev, pulls in libpq-dev): the PostgreSQL job store (services/job/core).
# Without it the store is not built and `inkcell-jobd --store postgresql://...` says so.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(PQXX QUIET IMPORTED_TARGET libpqxx libpq)
endif()
if(PQXX_FOUND)
  message(STATUS "inkcell: libpqxx ${PQXX_libpqxx_VERSION} found; the PostgreSQL job store is built")
else()
  message(STATUS "inkcell: libpqxx not found (libpqxx-dev); the job service has no PostgreSQL "
                 "store (bash tools/deps.sh installs it)")
endif()
# cpp-httplib 0.11 (libcpp-httplib-dev, a compiled library with OpenSSL): the metrics endpoint of
# every daemon (common/metrics) and the operator page (services/hmi).
if(NOT PkgConfig_FOUND)
  message(FATAL_ERROR "inkcell: pkg-config not found (bash tools/deps.sh installs it)")
endif()
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# gRPC 1.51 + protobuf 3.21 (libgrpc++-dev, protobuf-compiler-grpc): the services and their API.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
# OpenSSL's libcrypto 3.0 (libssl-dev): SHA-256 in common/sha256.cc; gRPC loads it already.
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)
# liblzf 3.6 (liblzf-dev): the LZF blocks of PCL's binary_compressed PCD (common/cloud_io_lzf.cc).
find_package(liblzf CONFIG QUIET)
if(NOT TARGET liblzf::liblzf)
  message(FATAL_ERROR "inkcell: liblzf not found; install the Debian package liblzf-dev "
                      "(bash tools/deps.sh installs every dependency)")
endif()
# The inspection stage (services/inspection/core) and its benchmark; OpenCV 4.6 (libopencv-dev).
# imgcodecs only for the test that compares our image decoders with OpenCV's: the product reads
# and writes images through libpng, libjpeg-turbo and libtiff directly (image_codecs.h).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs video features2d calib3d dnn)
find_package(JPEG REQUIRED)
find_package(TIFF REQUIRED)

if(INKCELL_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()

if(INKCELL_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
  # PCL is used only by the baseline benchmark (stock PCL steps vs ours). Its config drags in VTK,
  # whose targets reference MPI::MPI_C, so MPI must be looked up first.
  find_package(MPI QUIET COMPONENTS C)
  find_package(PCL 1.12 QUIET COMPONENTS common filters segmentation sample_consensus kdtree search)
  if(PCL_FOUND)
    message(STATUS "inkcell: PCL ${PCL_VERSION} found; the stock-PCL baseline benchmark is built")
  else()
    message(STATUS "inkcell: PCL not found; the scan benchmark runs without the PCL baseline")
  endif()
endif()
