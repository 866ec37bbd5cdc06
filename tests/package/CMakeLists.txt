# A consumer of the library (installed, or its build tree): find_package(barcast) and render a scene.
cmake_minimum_required(VERSION 3.25)
project(barcast_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(barcast CONFIG REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE barcast::barcast)
