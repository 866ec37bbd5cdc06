add_executable(barcast_cli barcast.cpp batch.cpp convert.cpp texture.cpp)
set_target_properties(barcast_cli PROPERTIES OUTPUT_NAME barcast RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
target_link_libraries(barcast_cli PRIVATE barcast::barcast barcast::convert CLI11::CLI11)
install(TARGETS barcast_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
